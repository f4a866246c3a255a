# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A run ~/stop cut, recorded by the real nodes and judged by compare_run (issue 25).

A controller_node and a recorder_node process; a 4 s paper line with a 1 s motion queued
behind it; ~/stop 1.5 s in. The controller announces the stop on ~/stops; the recorder closes
the run as stopped at rest (every sample to the rest, the stop record in the file) and records
no run of the withdrawn motion; compare_run checks the samples to the cut against the plan's
reference and the stop segment against eq. (S1)-(S2) recomputed from the recorded cut state:
"STOPPED at ...", exit 4 (before: the stop's samples against the full line, FAIL). A stop
sample whose torque was altered by 1e-3 N m fails naming it; a stop record whose cut state is
not the recorded cut sample fails too.
"""
import json
import re

import pytest
import yaml
from std_srvs.srv import Trigger
from ros_harness import stamp_ns
from test_compare_run import copy_mcap
from test_compare_run_messages import compare, recorded, span, wait_until_ros_time

START, GOAL = (0.5, 0.3), (0.5, 0.5)
NS = 'stoprec'
STOP_TIME_S = 0.5          # the controller's default stop_time
ANSWER = re.compile(r'stopping from (\d+)\.(\d{9}) s: at rest at (\d+)\.(\d{9}) s')


def doctored(src, dst, torque_at=None, cut_state=False):
    """
    Copy the run file src to dst with one sample's torque or the stop's cut state altered.

    The joint_states sample stamped torque_at gets effort[0] + 1e-3 N m; cut_state: the stop
    record's q_cut[0] moves by 1e-9 rad.
    """
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    def rows_of(messages):
        for schema, channel, message in messages:
            data = message.data
            if channel.topic == f'/{NS}/primary_controller/stops' and cut_state:
                mapping = yaml.safe_load(deserialize_message(data, String).data)
                mapping['q_cut'][0] += 1e-9
                data = serialize_message(String(data=yaml.safe_dump(mapping)))
            if channel.topic == f'/{NS}/primary_controller/joint_states':
                msg = deserialize_message(data, JointState)
                if stamp_ns(msg.header.stamp) == torque_at:
                    msg.effort = [msg.effort[0] + 1e-3] + list(msg.effort[1:])
                    data = serialize_message(msg)
            yield schema, channel, message.log_time, data, message.publish_time, \
                message.sequence
    copy_mcap(src, dst, rows_of)


@pytest.mark.timeout(180)
def test_a_stopped_run_is_recorded_to_rest_and_compare_run_says_stopped(harness, tmp_path):
    recorder, controller = recorded(harness, tmp_path / 'rec', NS, 'run_tail_s:=0.3')
    try:
        recorder.wait_for_line(f'subscribed to /{NS}/primary_controller/stops', timeout=60.0)
        listener = controller.listener
        stop = listener.node.create_client(Trigger, f'/{NS}/primary_controller/stop')
        a = span(listener, START, GOAL, 4.0)
        b = span(listener, GOAL, START, 1.0, start_ns=a[1])          # queued behind it
        wait_until_ros_time(a[0] + 1_500_000_000)
        answer = listener.call(stop, Trigger.Request())
        assert answer.success and '1 queued motion withdrawn' in answer.message, answer.message
        found = ANSWER.search(answer.message)
        cut, rest = (int(found[1]) * 10**9 + int(found[2]), int(found[3]) * 10**9 + int(found[4]))
        recorder.wait_for_line('(to the rest)', timeout=60.0)
    finally:
        code, log = controller.stop()
        assert recorder.stop() == 0, recorder.output
    assert code == 0, log
    assert f'plan with t_start {b[0]} withdrawn by a stop at ' in recorder.output
    (run_file,) = (tmp_path / 'rec').rglob('run_*.mcap')     # none for the withdrawn motion
    custom = yaml.safe_load((run_file.parent / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    if custom['primary_controller.run'] == 'incomplete':   # the loaded machine lost samples
        pytest.skip(f'the run is incomplete: {custom["primary_controller.run_detail"]}')
    assert custom['primary_controller.run'] == 'stopped', custom['primary_controller.run_detail']
    assert custom['primary_controller.stopped_at_ns'] == str(cut)
    expected = (cut - a[0]) // 1_000_000 + round(STOP_TIME_S * 1000) + 1
    assert custom['primary_controller.samples_expected'] == str(expected)
    report = tmp_path / 'report.json'
    code, out, err = compare(run_file, '--json', report)
    assert code == 4, out + [err]        # every sample to the rest is in: the recorder says so
    assert out[-1].startswith(f'STOPPED at {(cut - a[0]) / 1e9:.3f} s (of the planned 4 s;'
                              ' at rest at ') and 'match the model (max error ' in out[-1], out
    assert f'{expected} of {expected} samples recorded, 0 missing' in '\n'.join(out), out
    result = json.loads(report.read_text())
    assert not result['pass'] and result['facts']['stopped_at']['cut_ns'] == cut
    assert result['facts']['stopped_at']['rest_ns'] == rest
    assert result['facts']['stopped_at']['withdrawn'] == [b[0]]
    # The negatives: a stop sample's torque altered, the record's cut state not the sample's.
    k = (cut - a[0]) // 1_000_000 + 100
    bad = tmp_path / 'torque.mcap'
    doctored(run_file, bad, torque_at=a[0] + k * 1_000_000)
    code, out, _ = compare(bad)
    assert code == 1 and out[-1].startswith("FAIL: joint 'joint1': |recorded - reference| = "
                                            '0.001 N m > tolerance 1e-06 at t = '), out
    assert f'(sample {k})' in out[-1], out
    moved = tmp_path / 'cut_state.mcap'
    doctored(run_file, moved, cut_state=True)
    code, out, _ = compare(moved)
    assert code == 1 and "the stop record's q at the cut" in out[-1], out
