# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Tracking in the review (issue 14, item 2): a recorded run with the plant, judged by compare_run.

Real processes on localhost DDS: `controller_node`, `plant_node` and `recorder_node` (its
default topics take the plant's `plant/*`), the paper request by `plan_trajectory`. compare_run
reads the run file alone: the tracking table, its JSON and figure, and `--tracking-bound 0.05`
(issue 14's bound for the paper case) passes. Then the plant is restarted with the payload's
mass doubled (the plant's model differs from the controller's) and the paper's line is planned
again: the same check must fail on that run, so it can fail.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from ros_harness import accepted_t_end_ns, Harness, start_logged, stop_logged, wait_past
from sensor_msgs.msg import JointState
from test_recorder_support import Recorder

from chains import paper_urdf
from primary_controller.recording.cdr import header_stamp_ns
from primary_controller.review import compare_run
from primary_controller.review.run_file import JOINT_STATES

BIN = Path(sys.executable).parent
BOUND_MM = 0.05


def _plan(start, goal):
    call = subprocess.run([str(BIN / 'plan_trajectory'), '--start', *start, '--goal', *goal,
                           '--duration', '1.15', '--timeout', '30'], env=dict(os.environ),
                          capture_output=True, text=True, timeout=60)
    assert call.returncode == 0, call.stdout + call.stderr
    assert call.stdout.startswith('accepted: 1151 samples'), call.stdout
    return call.stdout


def _wait_for_log(path, text, timeout):
    deadline = time.monotonic() + timeout
    while text not in path.read_text(encoding='utf-8'):
        assert time.monotonic() < deadline, f'no {text!r} in {path}'
        time.sleep(0.1)


def _wait_for_the_plant(timeout=60.0, behind_s=0.05):
    """
    Wait until the plant's newest sample is within behind_s of the stream's newest stamp.

    A plant that started on a loaded machine can run seconds behind the stream (its MuJoCo
    steps queued): a fresh-clone run's plant was 5 s behind when the recorder closed the run,
    and had not yet reached the plan's first sample.
    """
    harness = Harness()
    newest = {}
    try:
        node = harness.add(rclpy.create_node('plant_lag_probe', context=harness.context),
                           events=True)
        for topic in (JOINT_STATES, '/plant/joint_states'):
            node.create_subscription(
                JointState, topic, lambda data, topic=topic: newest.__setitem__(
                    topic, header_stamp_ns(data)), 100, raw=True)
        deadline = time.monotonic() + timeout
        while not (len(newest) == 2 and newest['/plant/joint_states'] >=
                   newest[JOINT_STATES] - behind_s * 1e9):
            assert time.monotonic() < deadline, f'the plant stays behind the stream: {newest}'
            time.sleep(0.05)
    finally:
        harness.close()


def _run_files(runs_dir):
    return sorted(str(d / f'{d.name}_0.mcap') for d in runs_dir.iterdir() if d.is_dir())


def _record_two_runs(tmp_path, heavy):
    """
    Return the run files (same plant, heavier plant) of the paper line, each by its recorder.

    A first motion, recorded by no one, leaves a latched plan: a recorder that receives it
    ('already over; not a new run') shows that the controller's planned_path writer has matched
    the recorder's reader, which its 'subscribed to' line does not. (Once the run's plan reached
    the recorder 3.0 s after it was published, after t_end, and no run was made: late_plan_s
    now makes that one a run.) Then the way back with the same plant, and the line again with
    the heavier one (URDF heavy); a recorder each, started once its plant publishes (a
    recorder that is already running may match a new publisher late).
    """
    # The plan goes out 2 s before its first sample (start_delay; 0.1 s by default): the plants
    # reset to it (sync_on_plan) only when it arrives first; under load it once did not with
    # 0.1 s, and once not with 1 s (the plant 1.3 s behind: a fresh-clone run).
    controller = start_logged(tmp_path, 'controller', 'controller_node', '--ros-args', '-p',
                              'start_delay:=2.0')
    codes, runs = {}, []
    try:
        answer = _plan(['0.5', '0.3'], ['0.5', '0.5'])
        wait_past(accepted_t_end_ns(answer), 30.0, 'the first motion never ended')
        for name, args, start, goal in (
                ('plant', (), ['0.5', '0.5'], ['0.5', '0.3']),
                ('heavy_plant', ('--ros-args', '-p', f'robot_description_file:={heavy}'),
                 ['0.5', '0.3'], ['0.5', '0.5'])):
            _record_one(tmp_path, name, args, start, goal, codes, runs)
    finally:
        codes['controller'] = stop_logged(*controller)
    logs = '\n'.join((tmp_path / f'{n}.log').read_text()
                     for n in ('controller', 'plant', 'heavy_plant'))
    assert set(codes.values()) == {0}, (codes, logs, runs)
    for name in ('plant', 'heavy_plant'):     # sync_on_plan: the plan's first stamp was read
        assert 'plan start at ' in (tmp_path / f'{name}.log').read_text(), logs
    (same,), (heavier,) = _run_files(tmp_path / 'plant'), _run_files(tmp_path / 'heavy_plant')
    return same, heavier


def _record_one(tmp_path, name, args, start, goal, codes, runs):
    """Start plant_node `name` (args) and a recorder, plan start -> goal, stop both (codes)."""
    plant = start_logged(tmp_path, name, 'plant_node', *args)
    recorder = None
    try:
        _wait_for_log(tmp_path / f'{name}.log', 'plant: paper_2dof', 60.0)
        recorder = Recorder(tmp_path / name, 'run_tail_s:=1.0')
        for topic in (JOINT_STATES, '/plant/joint_states', '/plant/tip_pose'):
            recorder.wait_for_line(f'subscribed to {topic} ', timeout=60)
        recorder.wait_for_line('already over; not a new run', timeout=60)
        time.sleep(1.0)   # the stream writers' side of their matching (loaded machine)
        _wait_for_the_plant()
        _plan(start, goal)
        recorder.wait_for_line('closed run file', timeout=30)
    finally:
        codes[name] = stop_logged(*plant)
        if recorder is not None:
            codes[f'recorder of {name}'] = recorder.stop()
            runs.append(recorder.output)


@pytest.mark.slow
@pytest.mark.alone             # make test: after the parallel part (plants starved beside it)
@pytest.mark.timeout(300)      # its two plants, and the wait for the other worker's heavy test
def test_compare_run_reports_the_tracking_and_fails_on_a_heavier_plant(
        tmp_path, capsys, cores_to_itself):
    heavy = tmp_path / 'heavy_payload.urdf'
    text = paper_urdf()
    assert text.count('<mass value="0.5"/>') == 1
    heavy.write_text(text.replace('<mass value="0.5"/>', '<mass value="1.0"/>'))
    same, heavier = _record_two_runs(tmp_path, heavy)
    capsys.readouterr()
    report_file, plots = tmp_path / 'same.json', tmp_path / 'figures'
    assert compare_run.main([same, '--tracking-bound', str(BOUND_MM), '--json',
                             str(report_file), '--plots', str(plots)]) == 0
    printed = capsys.readouterr().out
    assert 'tracking by the plant (/plant/joint_states, /plant/tip_pose):' in printed
    assert 'plant samples at 1151 of 1151 planned stamps (0 missing)' in printed
    assert 'PASS: max error within' in printed, printed
    assert (plots / 'tracking.png').stat().st_size > 10_000
    tracked = json.loads(report_file.read_text())['tracking']
    assert tracked['matched_samples'] == tracked['planned_samples'] == 1151
    assert 0.0 < tracked['max_line_deviation_m'] <= BOUND_MM * 1e-3, tracked
    assert tracked['final_position_error_m'] <= BOUND_MM * 1e-3, tracked
    assert set(tracked['max_joint_error']) == {'joint1', 'joint2'}

    heavy_file = tmp_path / 'heavier.json'
    assert compare_run.main([heavier, '--tracking-bound', str(BOUND_MM), '--json',
                             str(heavy_file)]) == 1
    printed = capsys.readouterr().out
    # The deviation itself is beyond the bound (not only samples the plant missed).
    assert json.loads(heavy_file.read_text())['tracking']['max_line_deviation_m'] > \
        BOUND_MM * 1e-3, printed
    assert 'FAIL: plant tip deviation' in printed and f'> {BOUND_MM:g} mm' in printed, printed
    # Without a bound the tracking is reported, not judged.
    assert compare_run.main([heavier]) == 0
    assert 'max tip deviation from the planned line' in capsys.readouterr().out
