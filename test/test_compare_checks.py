# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
compare_run on doctored copies of the demo run: holes (a stall, a DDS loss), position jumps.

Also its command line: a rosbag2 bag directory stands for its one file, and output into a pipe
that closes early (`compare_run RUN | head -1`) ends quietly.
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from test_compare_run import copy_mcap

from primary_controller.recording import rosbag2
from primary_controller.review import compare_run
from primary_controller.ros.messages import stamp_ns
from primary_controller.review.run_file import JOINT_STATES

COMPARE_RUN = Path(sys.prefix) / 'bin' / 'compare_run'
PLAN = '/primary_controller/planned_path'


@pytest.fixture(scope='module')
def demo(demo_run_dir):
    """Return the demo's run file (conftest.demo_run_dir: the demo's own code path)."""
    return demo_run_dir[1]


def plan_start(messages):
    """Return t_start (ns) of the file's plan."""
    from nav_msgs.msg import Path as PathMsg
    for _, channel, message in messages:
        if channel.topic == PLAN:
            return stamp_ns(deserialize_message(message.data, PathMsg).poses[0].header.stamp)
    raise AssertionError('no plan')


def sample_index(message, t0):
    """Return the grid index (1 kHz) of a controller joint_states message of the run from t0."""
    return round((stamp_ns(deserialize_message(message.data, JointState).header.stamp) - t0)
                 / 1e6)


def skip_status(first_ns, last_ns, samples, stall_ms):
    """Return the controller's /diagnostics skip status (a DiagnosticArray, serialized)."""
    message = (f'skipped {samples} samples after a stall of {stall_ms} ms (stamps {first_ns} '
               f'to {last_ns})')
    values = {'skipped_samples': samples, 'stall_ms': stall_ms, 'first_skipped_ns': first_ns,
              'last_skipped_ns': last_ns}
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='primary_controller: stream',
                              message=message,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    return serialize_message(DiagnosticArray(status=[status])), message


def stalled_copy(src, dst, first, count, stall_ms, diagnostics=False):
    """
    Copy the demo run with a stall: samples first..first+count-1 never published.

    The sample after the hole comes stall_ms after the one before it, and so do the later
    ones, shifted as much (the stream was silent, then went on). diagnostics: the controller's
    skip status is in the file too (a stall of stall_ms - 1 ms: less the period). Returns the
    status message (or None).
    """
    said = []

    def rows_of(messages):
        t0 = plan_start(messages)
        js = {sample_index(m, t0): m.log_time for _, c, m in messages
              if c.topic == '/primary_controller/joint_states'}
        shift = js[first - 1] + int(stall_ms * 1e6) - js[first + count]
        for schema, channel, message in messages:
            log_time = message.log_time
            if channel.topic == '/primary_controller/joint_states':
                k = sample_index(message, t0)
                if first <= k < first + count:
                    continue
                log_time += shift if k >= first + count else 0
            if channel.topic == '/diagnostics' and diagnostics and not said:
                data, text = skip_status(t0 + first * 10**6, t0 + (first + count - 1) * 10**6,
                                         count, stall_ms - 1)
                said.append(text)
                yield schema, channel, js[first + count] + shift, data, message.publish_time, 0
            yield schema, channel, log_time, message.data, message.publish_time, \
                message.sequence

    copy_mcap(src, dst, rows_of)
    return said[0] if said else None


def moved_copy(src, dst, sample, dq):
    """Copy the demo run with joint1's position of one sample (index, -1: before t_start) moved."""
    def rows_of(messages):
        t0 = plan_start(messages)
        for schema, channel, message in messages:
            data = message.data
            if channel.topic == JOINT_STATES and sample_index(message, t0) == sample:
                msg = deserialize_message(data, JointState)
                msg.position = [msg.position[0] + dq] + list(msg.position[1:])
                data = serialize_message(msg)
            yield schema, channel, message.log_time, data, message.publish_time, \
                message.sequence

    copy_mcap(src, dst, rows_of)


def test_a_stall_from_the_data_is_an_incomplete_run_never_a_pass(demo, tmp_path, capsys):
    bad = tmp_path / 'stall.mcap'
    stalled_copy(demo, bad, 400, 249, 351)      # 351 ms from 399 to 649: silent 350 ms more
    report = tmp_path / 'r.json'
    assert compare_run.main([str(bad), '--json', str(report)]) == compare_run.EXIT_INCOMPLETE
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: 249 samples skipped after a stall of 350 ms (samples '
                      '400-648) (from the data)'), out
    assert out[-1].startswith('FAIL: 249 sample(s) missing, first: sample 400'), out
    data = json.loads(report.read_text())
    assert data['pass'] is False and data['complete'] is False
    assert data['incomplete'].startswith('249 samples skipped after a stall of 350 ms')
    assert data['facts']['holes'] == [{'first_sample': 400, 'samples': 249, 'kind': 'skipped',
                                       'stall_ms': 350.0, 'diagnostics': None}]
    assert (data['facts']['samples_skipped'], data['facts']['samples_lost']) == (249, 0)


def test_the_controllers_skip_status_explains_the_stall(demo, tmp_path, capsys):
    bad = tmp_path / 'stall.mcap'
    said = stalled_copy(demo, bad, 400, 249, 350, diagnostics=True)
    assert compare_run.main([str(bad)]) == compare_run.EXIT_INCOMPLETE
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ('incomplete run: 249 samples skipped after a stall of 349 ms (samples '
                     f"400-648) (from the data; the controller's /diagnostics: {said})"), first


def test_a_stall_across_t_start_is_a_hole_not_missing_samples(demo, tmp_path, capsys):
    """
    As seen in a demo run: the stream stalled 332 ms from 95 ms before t_start.

    It skipped samples -94 to 238 (333); the sample before the hole was delivered at the end
    of the stall, 2 ms before the one after it. Not "the first 239 are missing" (exit 1).
    """
    def rows_of(messages):
        t0 = plan_start(messages)
        js = {sample_index(m, t0): m.log_time for _, c, m in messages
              if c.topic == '/primary_controller/joint_states'}
        for schema, channel, message in messages:
            log_time = message.log_time
            if channel.topic == '/primary_controller/joint_states':
                k = sample_index(message, t0)
                if -94 <= k <= 238:
                    continue
                log_time = js[239] - 2_000_000 if k == -95 else log_time
            yield schema, channel, log_time, message.data, message.publish_time, \
                message.sequence

    bad = tmp_path / 'start.mcap'
    copy_mcap(demo, bad, rows_of)
    assert compare_run.main([str(bad)]) == compare_run.EXIT_INCOMPLETE
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: 239 samples skipped after a stall of 333 ms (samples '
                      '0-238) (from the data)'), out


def test_a_hole_with_normal_receive_spacing_is_lost(demo, tmp_path, capsys):
    bad = tmp_path / 'lost.mcap'
    stalled_copy(demo, bad, 300, 10, 11)          # 11 ms from 299 to 310: as stamped
    assert compare_run.main([str(bad)]) == compare_run.EXIT_INCOMPLETE   # was 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ('incomplete run: 10 samples lost (DDS) (samples 300-309) (from the '
                      'data)'), out
    assert out[-1].startswith('FAIL: 10 sample(s) missing, first: sample 300'), out


@pytest.mark.parametrize('sample, joint_line', [
    (-1, 'position jump of joint1 at sample 0 (t = 0.000 s): q 0.01 -> 0 rad in 1 ms, where '
         'its velocities 0 -> 0 rad/s allow a step of 0 rad within 1e-06 rad'),
    (500, 'position jump of joint1 at sample 500 (t = 0.500 s): q '),
])
def test_a_position_jump_fails_naming_joint_sample_and_allowed_step(demo, tmp_path, capsys,
                                                                    sample, joint_line):
    """The sample before t_start (the recorder's pre-roll) counts: the first jump it guards."""
    bad = tmp_path / 'jump.mcap'
    moved_copy(demo, bad, sample, 0.01)
    report = tmp_path / 'r.json'
    assert compare_run.main([str(bad), '--json', str(report)]) == compare_run.EXIT_FAIL  # was 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith(f'FAIL: {joint_line}'), out[-1]
    facts = json.loads(report.read_text())['facts']
    jump = facts['first_position_jump']
    assert (jump['joint'], jump['sample'], jump['unit']) == ('joint1', max(sample, 0), 'rad')
    assert facts['position_jumps'] == (1 if sample < 0 else 2)     # into the sample and out
    if sample > 0:
        assert '(2 samples with a position jump)' in out[-1]
        assert abs(jump['q1'] - jump['q0'] - jump['allowed'] - 0.01) < 1e-4


def test_a_bag_directory_stands_for_its_one_file(demo, tmp_path, capsys):
    assert compare_run.main([str(demo.parent)]) == 0        # its metadata.yaml names it
    assert capsys.readouterr().out.splitlines()[-1].startswith('PASS')
    bare = tmp_path / 'bare'
    bare.mkdir()
    shutil.copy(demo, bare / 'a_0.mcap')
    assert compare_run.main([str(bare)]) == 0                # no metadata.yaml: the one .mcap
    capsys.readouterr()
    shutil.copy(demo, bare / 'b_0.mcap')
    assert compare_run.main([str(bare)]) == compare_run.EXIT_UNREADABLE
    assert capsys.readouterr().err.strip() == (
        f'compare_run: {bare}: the bag directory holds 2 files (a_0.mcap, b_0.mcap): name one '
        'of them')
    rosbag2.write_metadata_yaml(bare, rosbag2.bag_metadata('b_0.mcap', [], 0, 0, 0, {}))
    assert compare_run.main([str(bare)]) == 0                # metadata.yaml names b_0.mcap
    capsys.readouterr()
    meta = (bare / 'metadata.yaml').read_text()
    two = meta.replace('relative_file_paths:\n', 'relative_file_paths:\n    - a_0.mcap\n')
    assert two != meta
    (bare / 'metadata.yaml').write_text(two)
    assert compare_run.main([str(bare)]) == compare_run.EXIT_UNREADABLE
    assert capsys.readouterr().err.strip() == (
        f'compare_run: {bare}: its metadata.yaml lists 2 files (a_0.mcap, b_0.mcap): name one '
        'of them')
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert compare_run.main([str(empty)]) == compare_run.EXIT_UNREADABLE
    assert capsys.readouterr().err.strip() == (
        f'compare_run: {empty}: no .mcap file in the bag directory')


@pytest.mark.parametrize('cut', [None, 600])
def test_a_pipe_closed_after_the_first_line_ends_quietly(demo, tmp_path, cut):
    """
    `compare_run RUN | head -1`: the reader leaves after one line; no traceback, the verdict.

    The run cut short says its first line at once; the figures take seconds after it.
    """
    from test_compare_run import doctor
    run = demo
    if cut is not None:
        run = tmp_path / 'cut.mcap'
        doctor(demo, run, cut=cut)
    report = tmp_path / 'r.json'
    proc = subprocess.Popen([str(COMPARE_RUN), str(run), '--plots', str(tmp_path / 'figures'),
                             '--json', str(report)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()
    proc.stdout.close()                  # as head -1 does
    stderr = proc.stderr.read()
    code = proc.wait(timeout=120)
    assert first.startswith('incomplete run:' if cut else 'joint'), first
    assert 'Traceback' not in stderr and 'BrokenPipe' not in stderr and not stderr.strip(), \
        stderr
    assert code == (compare_run.EXIT_INCOMPLETE if cut else compare_run.EXIT_PASS), code
    assert json.loads(report.read_text())['complete'] is (cut is None)   # still written


def test_channels_without_schema_are_read_as_the_bag_metadata_types(demo, tmp_path, capsys):
    """
    A recorder without the .msg files installed (no AMENT_PREFIX_PATH) writes no schemas.

    compare_run took the channel's schema name: 'cannot read the run (AttributeError:
    'NoneType' object has no attribute 'name')'. The bag's metadata.yaml has the types.
    """
    from mcap.reader import make_reader
    from mcap.writer import Writer
    bag = tmp_path / demo.parent.name
    bag.mkdir()
    shutil.copy(demo.parent / 'metadata.yaml', bag / 'metadata.yaml')
    with open(demo, 'rb') as f_in, open(bag / demo.name, 'wb') as f_out:
        writer = Writer(f_out)
        writer.start(profile='ros2', library='test')
        channels = {}
        for _, channel, message in make_reader(f_in).iter_messages():
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, 0, dict(channel.metadata))
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        writer.finish()
    assert compare_run.main([str(bag)]) == compare_run.EXIT_PASS
    assert capsys.readouterr().out.splitlines()[-1].startswith('PASS')
    (bag / 'metadata.yaml').unlink()                 # nothing gives the types: one line
    assert compare_run.main([str(bag)]) == compare_run.EXIT_UNREADABLE
    assert capsys.readouterr().err.strip().endswith('has no schema and the bag metadata gives '
                                                    'no type for it')
