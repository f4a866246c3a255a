# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
`recover IN.mcap [-o OUT.mcap]`: rewrite a truncated MCAP file as a complete, indexed one.

Reads the input as a stream of records (the `mcap` package's record classes, not its reader:
the reader needs a summary or a footer, which a file cut by a SIGKILL or a power loss lacks) and
stops at the last complete record; chunks whose CRC or compression is broken are skipped. The
output is written by `writer.BoundedMcapWriter`, with a fresh `rosbag2` metadata record. No
rclpy.
"""
import argparse
import struct
import sys
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .rosbag2 import (bag_metadata, dump_yaml, parse_offered_qos_profiles, TopicSummary,
                      write_metadata_yaml)
from .writer import BoundedMcapWriter, COMPRESSIONS, DEFAULT_CHUNK_SIZE

MAGIC = b'\x89MCAP0\r\n'


class RecoveryError(Exception):
    """The input cannot be recovered at all (not an MCAP file, nothing readable)."""


@dataclass
class RecoveryReport:
    """What recover() found and wrote."""

    input: Path
    output: Path
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    bytes_used: int = 0
    bytes_total: int = 0
    complete: bool = False
    topics: dict = field(default_factory=dict)
    metadata_yaml: Path = None


def _iter_records(stream, report):
    """(opcode, body) of every complete record after the magic; stops at a cut or the footer."""
    head = stream.read(len(MAGIC))
    if head != MAGIC:
        raise RecoveryError(f'{report.input} is not an MCAP file (bad magic)')
    report.bytes_used = len(MAGIC)
    while True:
        prefix = stream.read(9)
        if len(prefix) < 9:
            return
        opcode, length = struct.unpack('<BQ', prefix)
        if length > report.bytes_total:
            return
        body = stream.read(length)
        if len(body) < length:
            return
        report.bytes_used += 9 + length
        yield opcode, body
        if opcode == Opcode.FOOTER:
            report.complete = True
            return


def _parse(opcode, body):
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    reader = {
        Opcode.HEADER: Header, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
        Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata, Opcode.ATTACHMENT: Attachment,
    }.get(opcode)
    return reader.read(stream) if reader else None


def recover(in_path, out_path=None, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
            write_bag_metadata=True):
    """
    Rewrite the readable part of a (possibly truncated) MCAP file as a complete, indexed one.

    Reads the input as a stream and stops at the last complete record; chunks whose CRC or
    compression is broken are skipped. Never touches the input, never overwrites out_path.
    The output gets a fresh `rosbag2` metadata record; with write_bag_metadata, a
    metadata.yaml naming the output is also written next to it unless one exists there.
    """
    in_path = Path(in_path)
    out_path = Path(out_path) if out_path else in_path.with_name(
        in_path.name.removesuffix('.mcap') + '.recovered.mcap')
    if out_path.resolve() == in_path.resolve():
        raise RecoveryError('output must differ from input')
    if out_path.exists():
        raise FileExistsError(f'{out_path} exists; not overwriting it')
    report = RecoveryReport(input=in_path, output=out_path, bytes_total=in_path.stat().st_size)
    with open(in_path, 'rb') as stream:
        records = _iter_records(stream, report)
        first = next(records, None)
        if first is None or first[0] != Opcode.HEADER:
            raise RecoveryError(f'{in_path} has no complete MCAP header')
        header = _parse(*first)
        writer = BoundedMcapWriter(out_path, compression, chunk_size, max_unflushed_s=3600.0,
                                   profile=header.profile, library=header.library)
        try:
            _copy_records(records, writer, report)
            _finish_recovered(writer, report, write_bag_metadata)
        except BaseException:
            writer.abort()
            raise
    return report


def _copy_records(records, writer, report):
    schemas, channels = {}, {}   # old id -> new id
    schema_records, channel_records = {}, {}
    summaries = report.topics

    def on_schema(schema):
        if schema.id not in schemas:
            schema_records[schema.id] = schema
            schemas[schema.id] = writer.add_schema(schema.name, schema.encoding, schema.data)

    def on_channel(channel):
        if channel.id in channels or (channel.schema_id and channel.schema_id not in schemas):
            return
        channels[channel.id] = writer.add_channel(channel.topic, channel.message_encoding,
                                                  schemas.get(channel.schema_id, 0),
                                                  channel.metadata)
        channel_records[channel.id] = channel
        schema = schema_records.get(channel.schema_id)
        summaries.setdefault(channel.topic, TopicSummary(
            channel.topic, schema.name if schema else '',
            parse_offered_qos_profiles(channel.metadata.get('offered_qos_profiles', '')),
            channel.metadata.get('topic_type_hash', '')))

    def on_message(message):
        new_id = channels.get(message.channel_id)
        if new_id is None:
            return
        writer.add_message(new_id, message.log_time, message.publish_time, message.data,
                           sequence=message.sequence)
        summaries[channel_records[message.channel_id].topic].message_count += 1
        report.messages += 1

    handlers = {Schema: on_schema, Channel: on_channel, Message: on_message}
    for opcode, body in records:
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            break
        try:
            record = _parse(opcode, body)
        except (McapError, ValueError, struct.error, UnicodeDecodeError):
            continue
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception:  # any broken chunk (CRC, codec, framing) is skipped
                report.bad_chunks += 1
                continue
            report.chunks += 1
            for item in inner:
                handler = handlers.get(type(item))
                if handler:
                    handler(item)
        elif isinstance(record, Metadata):
            if record.name != 'rosbag2':   # regenerated below from what was recovered
                writer.add_metadata(record.name, record.metadata)
        elif isinstance(record, Attachment):
            writer.add_attachment(record.log_time, record.create_time, record.name,
                                  record.media_type, record.data)
        elif type(record) in handlers:
            handlers[type(record)](record)


def _finish_recovered(writer, report, write_bag_metadata):
    metadata = bag_metadata(report.output.name, list(report.topics.values()),
                            writer.message_count, writer.message_start_time,
                            writer.message_end_time)
    writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
    writer.finish()
    if write_bag_metadata and not (report.output.parent / 'metadata.yaml').exists():
        write_metadata_yaml(report.output.parent, metadata)
        report.metadata_yaml = report.output.parent / 'metadata.yaml'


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
    parser.add_argument('--compression', choices=COMPRESSIONS, default='zstd',
                        help='chunk compression of the output (default: zstd)')
    parser.add_argument('--no-metadata-yaml', action='store_true',
                        help='do not write metadata.yaml next to the output (by default one is '
                             'written if that directory has none, making it a rosbag2 bag)')
    return parser


def main(argv=None):
    """Run the recovery; 0 on success, 1 if the input cannot be recovered."""
    args = build_parser().parse_args(argv)
    try:
        report = recover(args.input, args.output, compression=args.compression,
                         write_bag_metadata=not args.no_metadata_yaml)
    except (RecoveryError, OSError) as err:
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
