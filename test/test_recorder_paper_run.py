# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A recorded paper run opens with mcap, mcap_ros2 and rosbags, bit for bit the samples.

Made by the demo's code path (real controller_node, recorder_node and plan_trajectory
processes): mcap with CRCs checked, mcap_ros2's decoder and rosbags' AnyReader; its JointStates
are exactly the samples the controller published, bit for bit.
"""
import math

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from chains import paper_model
from primary_controller.core.planner import plan_line
from primary_controller.ros.messages import stamp_ns
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES

N_SAMPLES = round(1.15 * 1000) + 1


def run_window(mcap_file):
    """Return (t_start, t_end) of the plan in the file."""
    from nav_msgs.msg import Path
    with open(mcap_file, 'rb') as f:
        (msg,) = [deserialize_message(m.data, Path) for _, _, m in
                  make_reader(f).iter_messages(topics=['/primary_controller/planned_path'])]
    return stamp_ns(msg.poses[0].header.stamp), stamp_ns(msg.poses[-1].header.stamp)


def test_three_readers_agree_bit_for_bit(demo_run_dir):
    _, mcap_file = demo_run_dir
    t0, t1 = run_window(mcap_file)
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        raw, decoded = [], []
        for schema, channel, message, msg in reader.iter_decoded_messages(
                topics=['/primary_controller/joint_states']):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            raw.append(message.data)
            decoded.append(msg)
    ours = [deserialize_message(r, JointState) for r in raw]
    with AnyReader([mcap_file.parent]) as bag:
        conns = [c for c in bag.connections if c.topic == '/primary_controller/joint_states']
        via_rosbags = [bag.deserialize(data, c.msgtype) for c, _, data in bag.messages(conns)]
    assert len(ours) == len(decoded) == len(via_rosbags)
    for a, b, c in zip(ours, decoded, via_rosbags):
        for field in ('position', 'velocity', 'effort'):
            bits = np.array(getattr(a, field)).tobytes()
            assert np.array(getattr(b, field)).tobytes() == bits
            assert np.array(getattr(c, field)).tobytes() == bits
        assert stamp_ns(a.header.stamp) == stamp_ns(b.header.stamp)
        assert a.header.stamp.sec == c.header.stamp.sec
        assert a.header.stamp.nanosec == c.header.stamp.nanosec
    run = [m for m in ours if t0 <= stamp_ns(m.header.stamp) <= t1]
    # Every sample the controller published for the plan, once, in order, on the grid.
    assert len(run) == N_SAMPLES
    assert [stamp_ns(m.header.stamp) for m in run] == [t0 + k * 1_000_000
                                                       for k in range(N_SAMPLES)]
    # Bit for bit the controller's values: the planner is deterministic, so recompute them.
    plan = plan_line(paper_model(), np.array([0.0, math.pi / 2]), (0.5, 0.3, 0.0),
                     (0.5, 0.5, 0.0), 1.15)
    assert np.array([m.effort for m in run]).tobytes() == plan.terms.Q.tobytes()
    assert np.array([m.position for m in run]).tobytes() == plan.q.tobytes()
    assert np.array([m.velocity for m in run]).tobytes() == plan.dq.tobytes()


def test_run_file_is_self_contained(demo_run_dir):
    _, mcap_file = demo_run_dir
    with open(mcap_file, 'rb') as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    assert {JOINT_STATES, DESCRIPTION, '/primary_controller/planned_path',
            '/primary_controller/model_parameters', '/primary_controller/dynamics',
            '/diagnostics'} <= topics
    names = {s.name for s in summary.schemas.values()}
    assert 'sensor_msgs/msg/JointState' in names and 'nav_msgs/msg/Path' in names
    assert (mcap_file.parent / 'metadata.yaml').is_file()


def test_the_recorder_found_the_run_complete_and_nothing_lost(demo_run_dir):
    """The real controller's run in its BagMetadata custom_data (issue 11, items 2 and 8)."""
    import yaml
    _, mcap_file = demo_run_dir
    meta = yaml.safe_load((mcap_file.parent / 'metadata.yaml').read_text())
    custom = meta['rosbag2_bagfile_information']['custom_data']
    assert custom['primary_controller.run'] == 'complete', custom
    assert custom['primary_controller.samples_expected'] == str(N_SAMPLES)
    assert custom['primary_controller.samples_recorded'] == str(N_SAMPLES)
    assert custom['primary_controller.samples_lost'] == '0'
    assert custom['primary_controller.messages_lost'] == '0'
    assert custom['primary_controller.rate_hz'] == '1000'
