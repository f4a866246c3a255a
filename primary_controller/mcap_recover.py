"""`recover IN.mcap [-o OUT.mcap]`: rewrite a truncated MCAP file as a complete, indexed one."""
import argparse
import sys

from primary_controller import mcap_ros2


def build_parser():
    """Command-line interface of `recover`."""
    parser = argparse.ArgumentParser(
        prog='recover',
        description='Rewrite the readable part of a truncated MCAP file (recorder killed, power '
                    'lost) as a complete file with chunk indexes, summary and a rosbag2 '
                    'metadata record. The input is never modified.')
    parser.add_argument('input', help='the MCAP file to recover')
    parser.add_argument('-o', '--output',
                        help='output file (default: IN with .recovered.mcap); never overwritten')
    parser.add_argument('--compression', choices=mcap_ros2.COMPRESSIONS, default='zstd',
                        help='chunk compression of the output (default: zstd)')
    parser.add_argument('--no-metadata-yaml', action='store_true',
                        help='do not write metadata.yaml next to the output (by default one is '
                             'written if that directory has none, making it a rosbag2 bag)')
    return parser


def main(argv=None):
    """Run the recovery; 0 on success, 1 if the input cannot be recovered."""
    args = build_parser().parse_args(argv)
    try:
        report = mcap_ros2.recover(args.input, args.output, compression=args.compression,
                                   write_bag_metadata=not args.no_metadata_yaml)
    except (mcap_ros2.RecoveryError, OSError) as err:
        print(f'recover: {err}', file=sys.stderr)
        return 1
    state = 'complete file' if report.complete else (
        f'cut after byte {report.bytes_used} of {report.bytes_total}')
    print(f'recovered {report.messages} messages in {report.chunks} chunks from {report.input} '
          f'({state}) into {report.output}')
    if report.bad_chunks:
        print(f'skipped {report.bad_chunks} damaged chunks')
    for topic in report.topics.values():
        print(f'  {topic.name} [{topic.type}]: {topic.message_count}')
    if report.metadata_yaml:
        print(f'wrote {report.metadata_yaml}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
