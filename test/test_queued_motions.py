# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Queued motions through the controller_node process: the stream at the seams, the bound, the CLI.

One controller_node process for the module (the installed console script, max_queued_motions:=3,
the paper's arm), read by a listener over DDS: three motions back to back (a seam at an end
stamp, a dwell) stream every grid stamp once, in order, with positions that move as their
velocities say; a fourth is refused naming the bound, an overlapping one and a "start now" are
busy. `plan_trajectory` sends sequences (--then with dwells, --waypoints), stops at the first
rejection, refuses ambiguous command lines in one line. `recorder_node` (per_run, defaults)
records a CLI sequence run back to back: a complete file per motion, compare_run passes each.
"""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_harness import Harness, Listener, start_logged, stop_logged, wait_for
from test_recorder_support import Recorder, without_a_skip

from primary_controller.review import compare_run
from primary_controller.ros.messages import stamp_ns
from primary_controller.ros.plan_client import next_start_ns
from primary_controller.stamps import format_ns

BIN = Path(sys.executable).parent
PERIOD_NS = 1_000_000      # rate_hz 1000 (config/paper_2dof.yaml)
MAX_QUEUED = 3
LOW, HIGH, MID = (0.5, 0.3), (0.5, 0.5), (0.5, 0.4)    # the paper's line; (0.5, 0.3): q0
ACCEPTED = re.compile(r'accepted: (\d+) samples, t_start = (\d+)\.(\d{9}) s, t_end = '
                      r'(\d+)\.(\d{9}) s \(ROS time\)')


@pytest.fixture(scope='module')
def arm(tmp_path_factory):
    """Return a Listener of a controller_node process (max_queued_motions:=3), at q0."""
    logs = tmp_path_factory.mktemp('queued')
    proc, log = start_logged(logs, 'controller_node', 'controller_node', '--ros-args', '-p',
                             f'max_queued_motions:={MAX_QUEUED}')
    harness = Harness()
    try:
        listener = Listener(harness)
        listener.wait_for_stream(timeout=60.0)
        listener.log_path = logs / 'controller_node.log'
        yield listener
    finally:
        harness.close()
        code = stop_logged(proc, log)
    assert code == 0, (logs / 'controller_node.log').read_text()


@pytest.fixture
def idle(arm):
    """Start each test at q0 with nothing queued; after it, wait for its motions to end."""
    wait_for(lambda: arm.reset().success, 30.0, 'the controller stays busy')
    yield arm
    wait_for(lambda: arm.reset().success, 60.0, 'the motions did not end')


def span(response):
    """Return (t_start, t_end) ns of an accepted plan; fail with the reason otherwise."""
    poses = response.plan.poses
    assert poses, 'rejected'
    return stamp_ns(poses[0].header.stamp), stamp_ns(poses[-1].header.stamp)


def rejected(listener, call):
    """Return the reason of a request that call() makes and the controller refuses."""
    before = len(listener.rejection_reasons())
    assert list(call().plan.poses) == []
    return listener.wait_reason(before)


def streamed(listener, first, t_from, t_to, timeout=30.0):
    """Return the joint states from message first on, stamped t_from..t_to, once t_to is out."""
    def newest():
        last = listener.stream.last('joint')
        return -1 if last is None else stamp_ns(last.header.stamp)
    wait_for(lambda: newest() > t_to, timeout, f'the stream did not reach {t_to}')
    return [m for m in listener.joint_states(first)
            if t_from <= stamp_ns(m.header.stamp) <= t_to]


def assert_moves_as_its_velocities_say(msgs):
    """
    Consecutive samples move as their velocities say (the trapezoid rule), no jump anywhere.

    |q[k+1] - q[k] - dt (q'[k] + q'[k+1]) / 2| <= 1e-6 + 0.01 dt (|q'[k]| + |q'[k+1]|) / 2, the
    recorder's position-jump rule (docs/recorder.md): a quintic at 1 kHz meets it by far.
    """
    t = np.array([stamp_ns(m.header.stamp) for m in msgs]) * 1e-9
    q = np.array([m.position for m in msgs])
    dq = np.array([m.velocity for m in msgs])
    dt = np.diff(t)[:, None]
    residual = np.abs(np.diff(q, axis=0) - dt * (dq[1:] + dq[:-1]) / 2)
    bound = 1e-6 + 0.01 * dt * (np.abs(dq[1:]) + np.abs(dq[:-1])) / 2
    worst = np.argmax((residual - bound).max(axis=1))
    assert (residual <= bound).all(), (residual[worst], bound[worst], t[worst])


def test_three_motions_back_to_back_stream_every_stamp_once_the_fourth_is_refused(idle):
    """
    A (start now), B at A's end stamp (a seam), C 0.2 s after B's end: one stream, no seam.

    Then a fourth, at C's end, is refused naming max_queued_motions (3); one that overlaps C,
    and a "start now", are busy until C's end.
    """
    first = idle.count()
    a = span(idle.plan(LOW, HIGH, 0.4))
    b = span(idle.plan(HIGH, LOW, 0.3, start_ns=a[1]))
    c0 = next_start_ns(b[1], 0.2, 1000.0)
    c = span(idle.plan(LOW, MID, 0.25, start_ns=c0))
    assert (b[0], c[0] - b[1]) == (a[1], 200 * PERIOD_NS)
    assert [t1 - t0 for t0, t1 in (a, b, c)] == [400 * PERIOD_NS, 300 * PERIOD_NS,
                                                 250 * PERIOD_NS]
    reason = rejected(idle, lambda: idle.plan(MID, LOW, 0.2, start_ns=c[1]))
    assert reason.startswith(f'too many motions: {MAX_QUEUED} queued or running, the most '
                             f'max_queued_motions ({MAX_QUEUED}) allows; the last ends at '
                             f'{format_ns(c[1])} s'), reason
    busy = (f'busy with another trajectory until {format_ns(c[1])} s (ROS time, its last '
            'sample); a motion that starts at or after it is queued')
    assert rejected(idle, lambda: idle.plan(MID, LOW, 0.2, start_ns=c[1] - 50 * PERIOD_NS)) \
        == busy
    assert rejected(idle, lambda: idle.plan(MID, LOW, 0.2)) == busy

    msgs = streamed(idle, first, a[0] - 50 * PERIOD_NS, c[1] + 50 * PERIOD_NS)
    stamps = [stamp_ns(m.header.stamp) for m in msgs]
    # Every stamp of the grid once, in order: no stamp twice at a seam, none missing.
    assert stamps == list(range(a[0] - 50 * PERIOD_NS, c[1] + 51 * PERIOD_NS, PERIOD_NS))
    assert_moves_as_its_velocities_say(msgs)
    at = {stamp: m for stamp, m in zip(stamps, msgs)}
    for t in (a[0], a[1], b[1], c[0], c[1]):      # each motion starts and ends at rest
        assert at[t].velocity.tolist() == [0.0, 0.0], (t, at[t].velocity)
    assert np.abs(np.array(at[a[1] - 100 * PERIOD_NS].velocity)).max() > 0.1   # A moves
    dwell = [m for t, m in at.items() if b[1] <= t <= c[0]]
    assert len(dwell) == 201
    assert {tuple(m.position) for m in dwell} == {tuple(at[b[1]].position)}   # held still
    np.testing.assert_allclose(at[b[1]].position, at[a[0]].position, atol=1e-9)  # at q0 again


def test_a_queued_start_off_the_previous_goal_says_which_position_is_which(idle):
    """The arm is at LOW, the motion it would queue behind ends at HIGH: both named as such."""
    a = span(idle.plan(LOW, HIGH, 2.0))       # long enough to queue behind on a loaded machine
    reason = rejected(idle, lambda: idle.plan(LOW, MID, 0.2, start_ns=a[1]))
    assert reason.startswith('start (0.5, 0.3, 0) m is not the goal of the motion it is '
                             'queued behind (0.5, 0.5, 0) m (distance 0.2 m > start_tolerance '
                             '0.001 m)'), reason


def run_cli(*args, timeout=60):
    """Run the plan_trajectory console script; return (exit code, stdout lines, stderr)."""
    call = subprocess.run([str(BIN / 'plan_trajectory'), *args], capture_output=True,
                          text=True, env=dict(os.environ), timeout=timeout)
    return call.returncode, call.stdout.splitlines(), call.stderr


def spans_of(lines):
    """Return the (t_start, t_end) ns of the 'accepted:' lines."""
    found = [ACCEPTED.match(line) for line in lines]
    return [(int(m[2]) * 10**9 + int(m[3]), int(m[4]) * 10**9 + int(m[5])) for m in found if m]


def test_the_cli_sends_a_sequence_with_dwells_that_runs_back_to_back(idle):
    first = idle.count()
    code, lines, err = run_cli('--start', *map(str, LOW), '--goal', *map(str, HIGH),
                               '--duration', '0.3', '--then', *map(str, LOW), '--dwell', '0.25',
                               '--duration', '0.3', '--then', *map(str, MID), '--duration',
                               '0.2', '--dwell', '0.0015')
    assert code == 0, (lines, err)
    assert len(lines) == 3 and lines[0].startswith('accepted: 301 samples'), lines
    assert lines[0].endswith("frame 'base_link' (motion 1 of 3)"), lines
    assert lines[1].startswith('accepted: 301 samples') and lines[1].endswith(
        '(motion 2 of 3, after a dwell of 0.25 s)'), lines
    assert lines[2].startswith('accepted: 201 samples') and lines[2].endswith(
        '(motion 3 of 3, after a dwell of 0.002 s (0.0015 s rounded to whole periods of 1000 '
        'Hz))'), lines
    a, b, c = spans_of(lines)
    assert b[0] - a[1] == 250 * PERIOD_NS and c[0] - b[1] == 2 * PERIOD_NS
    msgs = streamed(idle, first, a[0], c[1])
    assert [stamp_ns(m.header.stamp) for m in msgs] == list(range(a[0], c[1] + 1, PERIOD_NS))
    assert_moves_as_its_velocities_say(msgs)


def test_the_cli_takes_waypoints_and_stops_at_the_first_rejection(idle, tmp_path):
    waypoints = tmp_path / 'cycle.yaml'
    waypoints.write_text('- {goal: [0.5, 0.5], duration: 0.3}\n'
                         '- {goal: [0.5, 0.3], duration: 0.3, dwell: 0.1}\n')
    code, lines, err = run_cli('--start', *map(str, LOW), '--waypoints', str(waypoints))
    assert code == 0 and len(lines) == 2, (lines, err)
    a, b = spans_of(lines)
    assert b[0] - a[1] == 100 * PERIOD_NS
    assert lines[1].endswith('(motion 2 of 2, after a dwell of 0.1 s)'), lines
    # Motion 2 is out of reach: 1 accepted (it runs), 2 rejected with the reason, 3 not sent.
    wait_for(lambda: idle.reset().success, 30.0, 'the waypoints did not end')
    code, lines, err = run_cli('--start', *map(str, LOW), '--goal', *map(str, HIGH),
                               '--duration', '0.3', '--then', '0.9', '0.3', '--duration', '1',
                               '--then', *map(str, LOW), '--duration', '0.3')
    assert code == 1, (lines, err)
    assert lines[0].startswith('accepted: 301 samples') and len(lines) == 3, lines
    assert lines[1].startswith('rejected: goal (0.9, 0.3, 0) m is unreachable'), lines
    assert lines[1].endswith('(motion 2 of 3, at the end of motion 1)'), lines
    assert lines[2] == 'not sent: motion 3 of 3 (motion 2 was rejected)'
    # Beyond max_queued_motions: the fourth is refused with the bound. The first motion lasts
    # 3 s so that it still runs when the fourth is sent (with 0.3 s, a loaded run saw it end
    # before, and the fourth was queued behind the other two).
    wait_for(lambda: idle.reset().success, 30.0, 'the motion did not end')
    legs = [HIGH, LOW, HIGH, LOW]
    then = [arg for goal in legs[1:] for arg in ('--then', *map(str, goal), '--duration', '0.3')]
    code, lines, err = run_cli('--start', *map(str, LOW), '--goal', *map(str, HIGH),
                               '--duration', '3', *then)
    assert code == 1 and len(lines) == 4, (lines, err)
    assert lines[3].startswith(f'rejected: too many motions: {MAX_QUEUED} queued or running, '
                               f'the most max_queued_motions ({MAX_QUEUED}) allows'), lines


@pytest.mark.parametrize('args, message', [
    (['--goal', '0.5', '0.5', '--duration', '1'], 'the following arguments are required: '
     '--start'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--dwell', '1'],
     '--dwell 1 before the first --then: a dwell is held before a --then motion; the first '
     'motion starts now'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3'], '--then (motion 2) 0.5 0.3: --duration missing (each --then takes its own '
     '--duration D [--dwell S])'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3', '--duration', '1', '--duration', '2'], '--duration given twice for motion 2'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3', '--duration', '1', '--dwell', '1', '--dwell', '2'], '--dwell given twice for '
     'motion 2'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--duration', '2'],
     '--duration given twice for the first motion'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3', '--duration', '1', '--namespace', '/left'], '--namespace after --then (motion 2): '
     'give --start, --goal and the options of the whole sequence (--namespace, --service, '
     '--frame, --timeout) before the first --then'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then',
      '--duration', '1'], '--then (motion 2) takes X Y [Z] first, then --duration D [--dwell S]'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3', '--duration', '1', '0.7'], '--then (motion 2): unrecognized arguments: 0.7'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
      '0.3', '--duration', '1', '--dwell', '-1'], '--then (motion 2) --dwell must be a number '
     'of seconds in [0, 2^31), got -1.0'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then=0.5'],
     'write --then in full, followed by its X Y [Z] with spaces'),
    (['--start', '0.5', '0.3', '--duration', '1'], '--goal missing (or --waypoints FILE)'),
    (['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '0'], '--duration must '
     'be a number of seconds in (0, 2^31), got 0.0'),
    (['--start', '0.5', '--goal', '0.5', '0.5', '--duration', '1'], '--start takes X Y [Z], '
     'got [0.5]'),
])
def test_ambiguous_or_bad_command_lines_are_refused_in_one_line(args, message, capsys):
    """Parsed before rclpy starts (plan_client.main in this process): one line, exit 2."""
    from primary_controller.ros import plan_client
    assert plan_client.main(args) == 2
    out, err = capsys.readouterr()
    assert out == '' and err == f'plan_trajectory: {message}\n'


@pytest.mark.parametrize('text, message', [
    ('{goal: [0.5, 0.5]}', 'expected a non-empty YAML list of {goal: [x, y(, z)], duration: s, '
     "dwell: s}, got {'goal': [0.5, 0.5]}"),
    ('[]', 'expected a non-empty YAML list of {goal: [x, y(, z)], duration: s, dwell: s}, got '
     '[]'),
    ('- {goal: [0.5, 0.5], duration: 1, dwel: 1}', 'waypoints[0].dwel: unknown key (keys: '
     'goal, duration, dwell)'),
    ('- {goal: [0.5, 0.5], duration: 1}\n- {goal: [0.5], duration: 1}',
     'waypoints[1].goal=[0.5]: expected [x, y] or [x, y, z] (m, finite numbers)'),
    ('- {goal: [0.5, 0.5]}', 'waypoints[0].duration missing'),
    ('- {goal: [0.5, 0.5], duration: yes}', 'waypoints[0].duration=True: expected a number of '
     'seconds in (0, 2^31)'),
    ('- {goal: [0.5, 0.5], duration: 1}\n- {goal: [0.5, 0.3], duration: 1, dwell: -0.5}',
     'waypoints[1].dwell=-0.5: expected a number of seconds in [0, 2^31)'),
    ('- {goal: [0.5, 0.5], duration: 1, dwell: 2}', 'waypoints[0].dwell=2: the first motion '
     'starts now (a dwell is held before each later one)'),
    ('- [0.5, 0.5]', 'waypoints[0]=[0.5, 0.5]: expected a mapping {goal: [x, y(, z)], '
     'duration: s, dwell: s}'),
])
def test_bad_waypoint_files_are_refused_naming_the_field(text, message, tmp_path, capsys):
    from primary_controller.ros import plan_client
    path = tmp_path / 'w.yaml'
    path.write_text(text)
    assert plan_client.main(['--start', '0.5', '0.3', '--waypoints', str(path)]) == 2
    assert capsys.readouterr().err == f'plan_trajectory: --waypoints {path}: {message}\n'
    assert plan_client.main(['--start', '0.5', '0.3', '--waypoints', str(path), '--goal', '1',
                             '2']) == 2
    assert capsys.readouterr().err == (f'plan_trajectory: --waypoints {path} gives every motion '
                                       'after --start: no --goal with it\n')


def test_no_service_is_exit_2_in_one_line():
    code, lines, err = run_cli('--namespace', '/nobody', '--timeout', '1', '--start', '0.5',
                               '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--then', '0.5',
                               '0.3', '--duration', '1')
    assert (code, lines) == (2, [])
    assert err == ('plan_trajectory: service /nobody/primary_controller/plan_trajectory not '
                   'available after 1 s\n')


@pytest.mark.slow
def test_recorder_per_run_a_complete_file_per_queued_motion_compare_run_passes(idle, tmp_path,
                                                                               capsys):
    """
    recorder_node (its defaults: per_run, 0.5 s pre-roll and tail) under a CLI sequence.

    Three motions back to back (a seam at an end stamp, then a 0.3 s dwell): each plan arrives
    while the run before it is open. Every run file is complete, and compare_run passes on
    each. (Before: the first two were cut short by the next
    plan, 'incomplete: no sample of the run recorded (a new plan arrived)'.)
    """
    # A first motion, recorded by no one: the recorder's 'already over' for its latched plan
    # shows that the controller's planned_path writer has matched the recorder's reader.
    code, lines, err = run_cli('--start', *map(str, LOW), '--goal', *map(str, MID),
                               '--duration', '0.2')
    assert code == 0, (lines, err)
    wait_for(lambda: idle.reset().success, 30.0, 'the first motion did not end')
    # A stream the machine stalled (the recorder says 'samples skipped after a stall': the trust
    # rules at work, README "Trust the stream") is not what this test is about: once again.
    runs, recorder, lines = without_a_skip(
        lambda attempt: _record_sequence(idle, tmp_path / f'runs{attempt}'),
        lambda recorded: recorded[1].output, 'samples skipped after a stall of')
    assert 'a new plan arrived' not in recorder.output, recorder.output
    files = sorted(runs.glob('run_*/run_*_0.mcap'))
    assert len(files) == 3, recorder.output
    capsys.readouterr()
    for path, (t_start, t_end) in zip(files, spans_of(lines)):
        n = (t_end - t_start) // PERIOD_NS + 1
        assert any(str(path) in line and f'complete: {n} of {n} samples recorded' in line
                   for line in recorder.lines), recorder.output
        assert compare_run.main([str(path)]) == 0
        printed = capsys.readouterr().out
        assert printed.splitlines()[-1].startswith('PASS'), printed
        assert f'{n} of {n} samples recorded, 0 missing, 0 duplicated' in printed, printed


def _record_sequence(idle, runs):
    """Record the three-motion CLI sequence with a recorder_node; (runs, recorder, lines)."""
    recorder = Recorder(runs)
    try:
        for topic in ('joint_states', 'dynamics', 'planned_path', 'model_parameters',
                      'robot_description'):
            recorder.wait_for_line(f'subscribed to /primary_controller/{topic} ', timeout=60)
        recorder.wait_for_line('already over; not a new run', timeout=60)
        time.sleep(1.0)   # the stream writers' side of their matching (a loaded machine)
        code, lines, err = run_cli('--start', *map(str, LOW), '--goal', *map(str, HIGH),
                                   '--duration', '0.4', '--then', *map(str, LOW), '--duration',
                                   '0.4', '--then', *map(str, MID), '--duration', '0.3',
                                   '--dwell', '0.3')
        assert code == 0, (lines, err)
        recorder.wait_for_line('closed run file', count=3, timeout=60)
    finally:
        code = recorder.stop()
    assert code == 0, recorder.output
    wait_for(lambda: idle.reset().success, 30.0, 'the motions did not end')
    return runs, recorder, lines


def set_payload(listener, mass):
    """Set payload.mass on the controller through its parameter service (ros2 param set)."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(listener.node, '/primary_controller')
    assert client.wait_for_services(10.0)
    future = client.set_parameters([Parameter('payload.mass', value=mass)])
    wait_for(future.done, 10.0, 'no answer to set_parameters')
    (result,) = future.result().results
    assert result.successful, result.reason


@pytest.mark.slow
def test_a_payload_change_between_queued_motions_is_each_runs_own_model(idle, tmp_path,
                                                                        capsys):
    """
    The payload set while the first motion runs, the second queued behind it: both files PASS.

    The controller republishes ~/model_parameters at the second request, while the first run's
    file is still open: compare_run takes the parameters in effect at each run's plan (before:
    the file's last ones, and the first run failed by 0.44 N m).
    """
    recorder = Recorder(tmp_path / 'runs')
    try:
        for topic in ('joint_states', 'dynamics', 'planned_path', 'model_parameters',
                      'robot_description'):
            recorder.wait_for_line(f'subscribed to /primary_controller/{topic} ', timeout=60)
        time.sleep(1.0)
        first = idle.plan(LOW, HIGH, 0.6)
        _, t_end = span(first)
        set_payload(idle, 1.0)
        second = idle.plan(HIGH, LOW, 0.6, start_ns=t_end + 300 * PERIOD_NS)
        assert second.plan.poses, idle.rejection_reasons()[-1:]
        recorder.wait_for_line('closed run file', count=2, timeout=60)
    finally:
        set_payload(idle, 0.0)
        code = recorder.stop()
    assert code == 0, recorder.output
    files = sorted((tmp_path / 'runs').glob('run_*/run_*_0.mcap'))
    assert len(files) == 2, recorder.output
    capsys.readouterr()
    for path in files:
        assert compare_run.main([str(path)]) == 0
        printed = capsys.readouterr().out
        assert printed.splitlines()[-1].startswith('PASS'), printed
