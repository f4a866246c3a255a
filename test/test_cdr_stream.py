# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Pre-serialized messages (cdr_stream) decode to exactly the messages rclpy would build."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from primary_controller.ros.cdr_stream import FixedLayout, PathLayout


def joint_state(values, times):
    msg = JointState(name=['a', 'bb', 'ccc'], position=values[:3], velocity=values[3:6],
                     effort=values[6:9])
    msg.header.stamp = Time(sec=times[0][0], nanosec=times[0][1])
    msg.header.frame_id = 'x'
    return msg


def test_fixed_layout_round_trips_bit_for_bit():
    layout = FixedLayout(joint_state, 9, 1)
    rng = np.random.default_rng(3)
    values = rng.normal(size=(50, 9)) * 10.0 ** rng.integers(-300, 300, size=(50, 9))
    values[0, 0] = -0.0
    stamps = 1_797_000_000 * 10 ** 9 + rng.integers(0, 10 ** 12, size=50)
    rows = layout.encode(values, stamps[:, None])
    for k in (0, 17, 49):
        msg = deserialize_message(rows[k].tobytes(), JointState)
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamps[k]
        got = np.array([msg.position, msg.velocity, msg.effort]).ravel()
        assert got.tobytes() == values[k].tobytes()   # bit for bit, -0.0 included
        assert list(msg.name) == ['a', 'bb', 'ccc'] and msg.header.frame_id == 'x'
    layout.set_times(rows, stamps + 5)
    msg = deserialize_message(rows[3].tobytes(), JointState)
    assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamps[3] + 5


@pytest.mark.parametrize('frame', ['base_link', 'b', 'world_frame_with_long_name'])
@pytest.mark.parametrize('n', [1, 2, 3, 1151])
def test_path_layout_decodes_to_the_same_path(frame, n):
    layout = PathLayout(frame)
    rng = np.random.default_rng(n)
    x = rng.normal(size=(n, 3))
    quat = rng.normal(size=(n, 4))
    stamps = 10 ** 18 + np.arange(n, dtype=np.int64) * 1_000_000 + 7
    msg = deserialize_message(layout.encode(x, quat, stamps, stamps[0]), Path)
    assert len(msg.poses) == n and msg.header.frame_id == frame
    assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamps[0]
    for k in {0, n // 2, n - 1}:
        p = msg.poses[k]
        assert p.header.frame_id == frame
        assert p.header.stamp.sec * 10 ** 9 + p.header.stamp.nanosec == stamps[k]
        assert [p.pose.position.x, p.pose.position.y, p.pose.position.z] == x[k].tolist()
        o = p.pose.orientation
        assert [o.x, o.y, o.z, o.w] == quat[k].tolist()


def wire_bytes(messages):
    """Return what a plain rclpy publisher sends for each (topic type, message): raw, over DDS."""
    import os
    import time
    import rclpy
    import rclpy.executors
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('wire_probe', context=context)
    got = {}
    # Topics of this process's own: another suite in the same DDS domain (a ROS_DOMAIN_ID
    # collision) publishing its own messages on /wire_probe_<i> would otherwise be the reference.
    prefix = f'/wire_probe_{os.getpid()}_{time.monotonic_ns() % 10 ** 9}'
    try:
        pubs = []
        for i, message in enumerate(messages):
            topic = f'{prefix}_{i}'
            kind = type(message)
            node.create_subscription(kind, topic, lambda raw, i=i: got.setdefault(i, raw), 10,
                                     raw=True)
            pubs.append(node.create_publisher(kind, topic, 10))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20.0
        while len(got) < len(messages) and time.monotonic() < deadline:
            for i, (pub, message) in enumerate(zip(pubs, messages)):
                if i not in got:
                    pub.publish(message)
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert len(got) == len(messages), 'no answer over DDS'
    return [got[i] for i in range(len(messages))]


def test_every_stream_row_is_what_an_rclpy_publisher_sends():
    """
    joint_states, dynamics (and their hold rows) and planned_path, for 1, 2, 6, 7 and 12 joints.

    Byte for byte what a plain rclpy publisher of the decoded message puts on the wire: the exact
    length (rclpy's serialize_message of a JointTrajectory is 64 bytes longer) and zeroed padding.
    """
    from types import SimpleNamespace
    from trajectory_msgs.msg import JointTrajectory
    from primary_controller.ros.stream_rows import sample_layouts
    rng = np.random.default_rng(5)
    ours, messages = [], []
    for n in (1, 2, 6, 7, 12):
        model = SimpleNamespace(n=n, joint_names=tuple(f'joint_{k}' for k in range(n)),
                                base_link='base')
        joint_layout, dyn_layout = sample_layouts(model)
        stamps = 1_797_000_000 * 10 ** 9 + rng.integers(0, 10 ** 12, size=(2, 2))
        for layout, kind, width in ((joint_layout, JointState, 3 * n),
                                    (dyn_layout, JointTrajectory, 8 * n)):
            rows = layout.encode(rng.normal(size=(2, width)),
                                 stamps[:, :len(layout.time_offsets)])
            for row in rows:
                ours.append(row.tobytes())
                messages.append(deserialize_message(ours[-1], kind))
    path = PathLayout('base').encode(rng.normal(size=(5, 3)), rng.normal(size=(5, 4)),
                                     10 ** 18 + np.arange(5) * 10 ** 6, 10 ** 18)
    ours.append(path)
    messages.append(deserialize_message(path, Path))
    for k, (mine, wire) in enumerate(zip(ours, wire_bytes(messages))):
        assert mine == wire, (k, type(messages[k]).__name__, len(mine), len(wire))


def test_a_plans_g_rows_and_the_fixed_last_commands_decode_to_their_efforts():
    """
    With the effort topic, plan_rows carries the G rows after the topics' rows.

    Each decodes to G(q) of its sample in command_joints order (here reversed), in the effort
    layout; stop_row: zeros, NaN, None for 'hold' and 'none' and without the effort topic.
    """
    import math
    from std_msgs.msg import Float64MultiArray
    from chains import paper_model
    from primary_controller.core.planner import plan_line, tip_pose
    from primary_controller.ros.stream_rows import StreamRows
    model = paper_model().with_extras(gravity=np.array([0.0, -9.81, 0.0]))
    q0 = np.array([0.0, math.pi / 2])
    start = tip_pose(model, q0)[0]
    plan = plan_line(model, q0, start, start + [0.0, 0.1, 0.0], 0.5)
    rows = StreamRows(model, 1e6, [1, 0])
    out = rows.plan_rows(plan, rows.offsets_ns(len(plan.t)), shared=False)
    assert len(out) == 4 and out[3].shape == out[2].shape
    assert rows.bytes_per_sample() == sum(r.shape[1] for r in out)
    for k in (0, 100, len(plan.t) - 1):
        g = deserialize_message(out[3][k].tobytes(), Float64MultiArray).data
        assert list(g) == plan.terms.gravity[k, [1, 0]].tolist() and any(g)
    zero = deserialize_message(rows.stop_row('zero'), Float64MultiArray)
    nan = deserialize_message(rows.stop_row('nan'), Float64MultiArray)
    assert list(zero.data) == [0.0, 0.0] and all(math.isnan(v) for v in nan.data)
    assert len(nan.data) == 2 and not nan.layout.dim
    assert rows.stop_row('hold') is None and rows.stop_row('none') is None
    assert StreamRows(model, 1e6).stop_row('zero') is None       # no effort topic
    assert len(StreamRows(model, 1e6).plan_rows(plan, rows.offsets_ns(len(plan.t)),
                                                shared=False)) == 2
    with pytest.raises(ValueError, match="stop_command 'brake': one of hold, zero, nan, none"):
        rows.stop_row('brake')


def _plain(value):
    """Return a message of any reader (rclpy, rosbags, mcap_ros2) as nested lists and dicts."""
    import dataclasses
    if hasattr(value, 'get_fields_and_field_types'):          # rclpy
        return {k: _plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value):                        # rosbags
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != '__msgtype__' and not f.name.isupper()}   # not the constants
    if isinstance(value, bytes):    # a ROS `byte` field: rclpy gives bytes, the others an int
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') or hasattr(value, 'typecode'):
        items = value.tolist() if hasattr(value, 'tolist') else list(value)
        return [_plain(v) for v in items]
    if hasattr(value, '__slots__') or hasattr(value, '__dict__'):   # mcap_ros2
        names = getattr(value, '__slots__', None) or vars(value)
        return {k.lstrip('_'): _plain(getattr(value, k)) for k in names if not k.isupper()}
    return value


def _difference(a, b, path=''):
    """Return where a and b first differ ('' if nowhere), for the assertion message."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f'{path}.{k}: only in one'
            found = _difference(a[k], b[k], f'{path}.{k}')
            if found:
                return found
        return ''
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f'{path}: {len(a)} != {len(b)} items'
        for i, (x, y) in enumerate(zip(a, b)):
            found = _difference(x, y, f'{path}[{i}]')
            if found:
                return found
        return ''
    return '' if a == b else f'{path}: {a!r} != {b!r}'


def _strip_none(value):
    """Drop what mcap_ros2 adds or omits beyond the fields (None values)."""
    if isinstance(value, dict):
        return {k: _strip_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_strip_none(v) for v in value]
    return value


def test_every_topic_of_a_recorded_run_decodes_alike_with_three_readers(demo_run_dir):
    """rclpy, rosbags and mcap_ros2 read every message of every topic of the demo's bag alike."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from primary_controller.ros.messages import message_class
    _, mcap_file = demo_run_dir
    by_mcap = {}
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            by_mcap.setdefault(channel.topic, []).append(
                (_plain(deserialize_message(message.data, message_class(schema.name))),
                 _plain(decoded)))
    with AnyReader([mcap_file.parent]) as bag:
        by_rosbags = {}
        for connection, _, data in bag.messages():
            by_rosbags.setdefault(connection.topic, []).append(
                _plain(bag.deserialize(data, connection.msgtype)))
    assert set(by_mcap) == set(by_rosbags) and len(by_mcap) >= 6
    for topic, pairs in by_mcap.items():
        assert len(pairs) == len(by_rosbags[topic]), topic
        for (ours, theirs), rosbags_view in zip(pairs, by_rosbags[topic]):
            assert ours == rosbags_view, (topic, _difference(ours, rosbags_view))
            assert _strip_none(theirs) == _strip_none(ours), (
                topic, _difference(_strip_none(ours), _strip_none(theirs)))
