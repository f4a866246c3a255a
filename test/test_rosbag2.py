# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The rosbag2-compatible MCAP format code, without ROS communication."""
import hashlib
import struct
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from primary_controller.recording import recover, rosbag2, writer

SEP = '\n' + '=' * 80 + '\nMSG: '


def msg_text(name):
    """Installed .msg text of pkg/Type."""
    package, short = name.split('/')
    return (Path(get_package_share_directory(package)) / 'msg' / f'{short}.msg').read_text()


def sections(schema):
    """(root text, [(name, text), ...]) of a ros2msg schema."""
    root, *rest = schema.split(SEP)
    return root, [tuple(part.split('\n', 1)) for part in rest]


@pytest.mark.parametrize('type_name, deps', [
    ('std_msgs/msg/String', []),
    ('sensor_msgs/msg/JointState', ['std_msgs/Header', 'builtin_interfaces/Time']),
    ('nav_msgs/msg/Path', ['geometry_msgs/PoseStamped', 'geometry_msgs/Pose',
                           'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'std_msgs/Header',
                           'builtin_interfaces/Time']),
    ('diagnostic_msgs/msg/DiagnosticArray', ['diagnostic_msgs/DiagnosticStatus',
                                             'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                                             'builtin_interfaces/Time']),
])
def test_schema_text_is_root_then_each_dependency_once_depth_first(type_name, deps):
    schema = rosbag2.message_definition(type_name)
    root, parts = sections(schema)
    package, _, short = type_name.split('/')
    assert root == msg_text(f'{package}/{short}')
    assert [name for name, _ in parts] == deps
    for name, text in parts:
        assert text == msg_text(name)
    expected = msg_text(f'{package}/{short}') + ''.join(
        SEP + name + '\n' + msg_text(name) for name in deps)
    assert schema == expected


def test_dependency_parsing_follows_rosbag2():
    text = ('# comment Foo/Bar x\nstd_msgs/Header header\nPose[] poses\nuint8 OK=0\n'
            'string<=5 name\nint32[3] fixed\ngeometry_msgs/Point[<=4] points\n')
    assert rosbag2.msg_dependencies(text, 'geometry_msgs') == [
        'geometry_msgs/Point', 'geometry_msgs/Pose', 'std_msgs/Header']


def test_type_hash_comes_from_the_installed_type_description():
    value = rosbag2.type_description_hash('std_msgs/msg/String')
    assert value == ('RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18')
    assert rosbag2.type_description_hash('std_msgs/msg/NoSuchType') == ''


QOS_TEXT = """- history: unknown
  depth: 0
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 0
    nsec: 5
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def test_offered_qos_profiles_in_rosbag2_version_9_yaml():
    profile = rosbag2.qos_profile(3, 0, 1, 1, lifespan_ns=5)
    assert rosbag2.offered_qos_profiles_yaml([profile]) == QOS_TEXT
    assert rosbag2.parse_offered_qos_profiles(QOS_TEXT) == [profile]
    parsed = parse_qos(yaml.safe_load(QOS_TEXT))
    assert parsed[0].durability.name == 'TRANSIENT_LOCAL'
    assert parsed[0].lifespan.nsec == 5
    assert rosbag2.offered_qos_profiles_yaml([]) == '[]'


def test_yaml_scalars_are_quoted_when_needed():
    data = {'a': '', 'b': 'true', 'c': 'x: y', 'd': None, 'e': [], 'f': '/topic_1',
            'g': {'h': [1, {'i': 'j'}]}}
    text = rosbag2.dump_yaml(data)
    assert yaml.safe_load(text) == {**data, 'd': None}
    assert "a: ''" in text and 'd: ~' in text and 'f: /topic_1' in text
    assert '\n  h:\n    - 1\n    - i: j' in text          # yaml-cpp: sequences indented


def write_bag(tmp_path, n=300, chunk_size=2048, name='bag', compression='zstd'):
    bag = rosbag2.Ros2BagWriter(tmp_path, name, compression=compression,
                                chunk_size=chunk_size, fsync=False)
    bag.add_topic('/robot_description', 'std_msgs/msg/String',
                  [rosbag2.qos_profile(3, 0, 1, 1)])
    bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState',
                  [rosbag2.qos_profile(3, 0, 1, 2)])
    bag.write('/robot_description', 1000, 999, serialize_message(String(data='<robot/>')))
    payloads = []
    for k in range(n):
        msg = JointState(name=['a', 'b'], position=[k * 1e-3, 5e-324], velocity=[-0.0, 1.0],
                         effort=[k / 3.0, 2.0])
        msg.header.stamp.sec = k
        data = serialize_message(msg)
        payloads.append(data)
        bag.write('/joint_states', 2000 + k, 1500 + k, data)
    return bag, payloads


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_bag_is_a_complete_rosbag2_mcap_bag(tmp_path, compression):
    bag, payloads = write_bag(tmp_path, compression=compression)
    path, count = bag.close()
    assert count == len(payloads) + 1
    assert path == tmp_path / 'bag' / 'bag_0.mcap'
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        stats = summary.statistics
        assert stats.message_count == count and stats.chunk_count > 3
        assert {c.compression for c in summary.chunk_indexes} == {
            {'none': ''}.get(compression, compression)}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas['sensor_msgs/msg/JointState'].encoding == 'ros2msg'
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels['/joint_states'].message_encoding == 'cdr'
        assert 'durability: transient_local' in \
            channels['/robot_description'].metadata['offered_qos_profiles']
        assert channels['/joint_states'].metadata['topic_type_hash'].startswith('RIHS01_')
        items = list(reader.iter_decoded_messages(topics=['/joint_states'],
                                                  starting_at=2100, ending_before=2110))
        assert [m.log_time for _, _, m, _ in items] == list(range(2100, 2110))  # index lookup
        items = list(reader.iter_decoded_messages(topics=['/joint_states']))
        assert [m.data for _, _, m, _ in items] == payloads
        assert [m.sequence for _, _, m, _ in items] == list(range(1, len(payloads) + 1))
        assert [m.publish_time for _, _, m, _ in items] == [1500 + k for k in range(300)]
        assert struct.pack('<d', items[7][3].position[1]) == struct.pack('<d', 5e-324)
        records = [r for r in reader.iter_metadata() if r.name == 'rosbag2']
    assert len(records) == 1
    embedded = yaml.safe_load(records[0].metadata['serialized_metadata'])
    on_disk = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert on_disk == {'rosbag2_bagfile_information': embedded}
    assert embedded['version'] == 9 and embedded['ros_distro'] == 'jazzy'
    assert embedded['message_count'] == count
    assert embedded['duration']['nanoseconds'] == 2000 + 299 - 1000
    assert embedded['relative_file_paths'] == ['bag_0.mcap']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in embedded['topics_with_message_count']}
    assert counts == {'/robot_description': 1, '/joint_states': 300}
    with AnyReader([tmp_path / 'bag']) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        decoded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                   if c.topic == '/joint_states']
    assert [m.effort[0] for m in decoded] == [k / 3.0 for k in range(300)]


def test_open_chunk_is_written_once_its_oldest_message_reaches_the_bound(tmp_path):
    now = [100.0]
    mcap = writer.BoundedMcapWriter(tmp_path / 'x.mcap', chunk_size=1 << 20, max_unflushed_s=0.5,
                                    fsync=False, clock=lambda: now[0])
    schema = mcap.add_schema('std_msgs/msg/String', 'ros2msg', b'string data')
    channel = mcap.add_channel('/s', 'cdr', schema, {'offered_qos_profiles': ''})
    size = (tmp_path / 'x.mcap').stat().st_size
    mcap.add_message(channel, 1, 1, b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00')
    now[0] += 0.3
    mcap.add_message(channel, 2, 2, b'\x00\x01\x00\x00\x02\x00\x00\x00b\x00')
    assert not mcap.flush_if_due() and (tmp_path / 'x.mcap').stat().st_size == size
    assert mcap.flush_if_due(lead_s=0.25)   # the node's timer asks ahead of its period
    grown = (tmp_path / 'x.mcap').stat().st_size
    assert grown > size
    mcap.add_message(channel, 3, 3, b'\x00\x01\x00\x00\x02\x00\x00\x00c\x00')
    now[0] += 0.49
    assert not mcap.flush_if_due()
    now[0] += 0.01
    mcap.add_message(channel, 4, 4, b'\x00\x01\x00\x00\x02\x00\x00\x00d\x00')  # checks too
    assert (tmp_path / 'x.mcap').stat().st_size > grown
    report = recover.recover(tmp_path / 'x.mcap', tmp_path / 'y.mcap')
    assert report.messages == 4 and report.chunks == 2 and not report.complete
    mcap.abort()


def test_chunk_is_closed_when_it_exceeds_chunk_size(tmp_path):
    mcap = writer.BoundedMcapWriter(tmp_path / 'x.mcap', chunk_size=1024, max_unflushed_s=60,
                                    fsync=False)
    channel = mcap.add_channel('/b', 'cdr', 0, {})
    sizes = []
    for k in range(10):
        mcap.add_message(channel, k, k, bytes(300))
        sizes.append((tmp_path / 'x.mcap').stat().st_size)
    # 4 messages of 322 bytes exceed 1024: the chunk goes to disk at once (flushed, not
    # waiting for the time bound), twice in 10 messages.
    assert len(set(sizes)) == 3
    mcap.finish()
    with open(tmp_path / 'x.mcap', 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.chunk_count == 3


def _batches(seed=7, count=120):
    """Batches of (channel index, log_time, publish_time, data): sizes across chunk bounds."""
    import random
    rng, t, out = random.Random(seed), 10**9, []
    for _ in range(count):
        batch = []
        for _ in range(rng.randrange(0, 30)):
            t += rng.randrange(-2, 4)   # equal and earlier log times too (chunk start / end)
            size = rng.choice([0, 4, 116, 700, 2500])
            batch.append((rng.randrange(3), t, t - rng.randrange(0, 100), rng.randbytes(size)))
        out.append(batch)
    return out


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_batched_messages_are_written_byte_for_byte_as_one_by_one(tmp_path, compression):
    files = {}
    for way in ('batch', 'one_by_one'):
        mcap = writer.BoundedMcapWriter(tmp_path / f'{way}.mcap', compression, chunk_size=4096,
                                        max_unflushed_s=60, profile='ros2', library='test',
                                        fsync=False, clock=lambda: 0.0)
        schema = mcap.add_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channels = [mcap.add_channel(f'/t{k}', 'cdr', schema if k else 0, {'k': str(k)})
                    for k in range(3)]
        for batch in _batches():
            messages = [(channels[c], t, p, d) for c, t, p, d in batch]
            if way == 'one_by_one':
                for message in messages:
                    mcap.add_message(*message)
            else:
                mcap.add_messages(messages)
        counts = dict(mcap.channel_message_counts), mcap.message_count
        mcap.finish()
        files[way] = (tmp_path / f'{way}.mcap').read_bytes(), counts
    assert files['batch'] == files['one_by_one']
    with open(tmp_path / 'batch.mcap', 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        statistics = reader.get_summary().statistics
        messages = list(reader.iter_messages(log_time_order=False))
    total = sum(len(b) for b in _batches())
    assert statistics.message_count == len(messages) == total and statistics.chunk_count > 10
    assert [m.data for _, _, m in messages] == [d for b in _batches() for _, _, _, d in b]


def test_a_chunk_closed_inside_a_batch_leaves_the_rest_under_the_time_bound(tmp_path):
    now = [0.0]
    mcap = writer.BoundedMcapWriter(tmp_path / 'x.mcap', chunk_size=1024, max_unflushed_s=0.5,
                                    fsync=False, clock=lambda: now[0])
    channel = mcap.add_channel('/b', 'cdr', 0, {})
    start = (tmp_path / 'x.mcap').stat().st_size
    mcap.add_messages([(channel, k, k, bytes(300)) for k in range(5)])   # 4 fill a chunk
    size = (tmp_path / 'x.mcap').stat().st_size
    assert size > start    # the full chunk went to disk within the call
    now[0] += 0.49
    assert not mcap.flush_if_due()
    now[0] += 0.01
    assert mcap.flush_if_due() and (tmp_path / 'x.mcap').stat().st_size > size   # the 5th
    mcap.finish()
    with open(tmp_path / 'x.mcap', 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.chunk_count == 2


def test_files_and_bags_are_never_overwritten(tmp_path):
    (tmp_path / 'x.mcap').write_bytes(b'keep')
    with pytest.raises(FileExistsError):
        writer.BoundedMcapWriter(tmp_path / 'x.mcap')
    assert (tmp_path / 'x.mcap').read_bytes() == b'keep'
    first = rosbag2.create_bag_dir(tmp_path, 'run')
    second = rosbag2.create_bag_dir(tmp_path, 'run')
    third = rosbag2.create_bag_dir(tmp_path, 'run')
    assert [first.name, second.name, third.name] == ['run', 'run-1', 'run-2']


def record_ends(path):
    """Offsets just after each top-level record of an MCAP file."""
    data = path.read_bytes()
    ends, pos = [], 8
    while pos + 9 <= len(data):
        length = struct.unpack_from('<Q', data, pos + 1)[0]
        pos += 9 + length
        ends.append(pos)
    return data, ends


def test_recovery_of_a_file_cut_at_any_byte(tmp_path):
    bag, payloads = write_bag(tmp_path, n=200, chunk_size=1500)
    bag.close()
    data, ends = record_ends(bag.path)
    cuts = sorted({c for e in ends for c in (e - 1, e, e + 1) if 0 < c <= len(data)}
                  | set(range(0, len(data), 97)))
    previous = -1
    for cut in cuts:
        src = tmp_path / f'cut_{cut}.mcap'
        src.write_bytes(data[:cut])
        out = tmp_path / f'cut_{cut}.out.mcap'
        if cut < ends[0]:   # inside the magic or the header record: nothing to recover
            with pytest.raises(recover.RecoveryError):
                recover.recover(src, out, write_bag_metadata=False)
            continue
        report = recover.recover(src, out, write_bag_metadata=False)
        assert report.messages >= previous
        previous = report.messages
        with open(out, 'rb') as stream:
            reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
            assert reader.get_summary().statistics.message_count == report.messages
            got = [m.data for _, c, m, _ in reader.iter_decoded_messages()
                   if c.topic == '/joint_states']
        assert got == payloads[:len(got)]
        src.unlink()
        out.unlink()
    assert previous == len(payloads) + 1


def test_recovered_bag_opens_with_rosbags_and_input_is_untouched(tmp_path):
    bag, payloads = write_bag(tmp_path, n=200, chunk_size=1500)
    bag.mcap.flush()
    bag.abort()                       # as after SIGKILL: no summary, no metadata.yaml
    digest = hashlib.sha256(bag.path.read_bytes()).hexdigest()
    assert recover.main([str(bag.path)]) == 0
    out = bag.path.with_name('bag_0.recovered.mcap')
    assert out.exists()
    assert hashlib.sha256(bag.path.read_bytes()).hexdigest() == digest
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()
    with AnyReader([tmp_path / 'bag']) as reader:
        raws = [raw for c, _, raw in reader.messages() if c.topic == '/joint_states']
        qos = {c.topic: c.ext.offered_qos_profiles[0].durability.name
               for c in reader.connections}
    assert raws == payloads
    assert qos == {'/robot_description': 'TRANSIENT_LOCAL', '/joint_states': 'VOLATILE'}
    assert recover.main([str(bag.path)]) == 1              # refuses an existing output
    assert recover.main([str(bag.path), '-o', str(bag.path)]) == 1
    assert recover.main([str(tmp_path / 'bag' / 'metadata.yaml'), '-o',
                         str(tmp_path / 'z.mcap')]) == 1   # not an MCAP file
    assert not (tmp_path / 'z.mcap').exists()


def test_type_without_installed_definition_gets_a_channel_without_schema(tmp_path):
    bag = rosbag2.Ros2BagWriter(tmp_path, 'bag', fsync=False)
    bag.add_topic('/x', 'no_such_pkg/msg/Thing', [rosbag2.qos_profile()])
    bag.write('/x', 1, 1, b'\x00\x01\x00\x00')
    path, count = bag.close()
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        (channel,) = reader.get_summary().channels.values()
        assert channel.schema_id == 0 and not reader.get_summary().schemas
        assert [m.data for _, _, m in reader.iter_messages()] == [b'\x00\x01\x00\x00']
