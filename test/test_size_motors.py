# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
size_motors (issue 21, point 3): a duty cycle's motor figures by hand, exit codes, bad input.

Synthetic run files are written with the package's own bag writer (recording.rosbag2 over
recording.writer) under the names run_file.robot_topics gives, with samples chosen here at
10 Hz, so that every figure is computed by hand below (plain Python, sample by sample): two
files make one cycle with a gap between them, outside samples (a pre-roll before the first run,
a tail after the last) that must not count, gears, efficiencies both ways, a rotor inertia from
the motors file and one the model carries. The real recording is the demo's paper run
(conftest.demo_run_dir: controller_node, recorder_node and plan_trajectory processes), read
back here with mcap and rclpy, not through run_file.
"""
import csv
import json
import math

import pytest
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from chains import paper_urdf, planar_chain, REPO
from primary_controller.recording import rosbag2
from primary_controller.review import run_file, size_motors
from primary_controller.ros.messages import stamp_ns, time_msg

T0 = 1_000 * 10**9             # ns: the first run's start in the synthetic files
PERIOD = 10**8                 # ns: 10 Hz
JOINTS = ('joint1', 'joint2')
PAPER_MOTORS = REPO / 'config' / 'motors_paper_2dof.yaml'


def stamp(t):
    """Return the header stamp in ns of t s after T0, on the 10 Hz grid."""
    return T0 + round(t * 10) * PERIOD


def write_run(tmp_path, name, samples, runs, motor_inertias=(0.0, 0.0), no_ddq=(),
              urdf=None, tip='payload'):
    """
    Write a bag of the robot's topics; return its .mcap path.

    samples: [(t s, q, dq, ddq, Q)] each of 2 joints; runs: [(t_start, t_end)] s, one plan each
    (poses on the grid); the samples at times in no_ddq get no ~/dynamics message.
    """
    topics = run_file.robot_topics('/')
    bag = rosbag2.Ros2BagWriter(tmp_path, name, fsync=False)
    types = {run_file.DESCRIPTION: 'std_msgs/msg/String',
             run_file.MODEL_PARAMETERS: 'std_msgs/msg/String',
             run_file.PLAN: 'nav_msgs/msg/Path',
             run_file.JOINT_STATES: 'sensor_msgs/msg/JointState',
             run_file.DYNAMICS: 'trajectory_msgs/msg/JointTrajectory'}
    for key, type_name in types.items():
        bag.add_topic(topics[key], type_name, [rosbag2.qos_profile()])
    n = len(samples[0][1])
    names = list(JOINTS) if n == 2 else [f'joint{j + 1}' for j in range(n)]
    params = {'base_link': 'base_link', 'tip_link': tip, 'joint_names': names,
              'motor_inertias': list(motor_inertias), 'gravity': [0.0, 0.0, 0.0],
              'rate_hz': 10.0}
    first = stamp(min(s[0] for s in samples))
    bag.write(topics[run_file.DESCRIPTION], first, first,
              serialize_message(String(data=urdf or paper_urdf())))
    bag.write(topics[run_file.MODEL_PARAMETERS], first, first,
              serialize_message(String(data=json.dumps(params))))
    for t_start, t_end in runs:
        plan = PathMsg()
        plan.header.frame_id = 'base_link'
        plan.header.stamp = time_msg(stamp(t_start))
        for k in range(round((t_end - t_start) * 10) + 1):
            pose = PoseStamped()
            pose.header.stamp = time_msg(stamp(t_start) + k * PERIOD)
            pose.pose.position.x, pose.pose.orientation.w = 0.5, 1.0
            plan.poses.append(pose)
        bag.write(topics[run_file.PLAN], first, first, serialize_message(plan))
    for t, q, dq, ddq, Q in samples:
        ns = stamp(t)
        js = JointState(name=names, position=list(q), velocity=list(dq), effort=list(Q))
        js.header.stamp = time_msg(ns)
        bag.write(topics[run_file.JOINT_STATES], ns, ns, serialize_message(js))
        if t not in no_ddq:
            dyn = JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(
                positions=list(q), velocities=list(dq), accelerations=list(ddq),
                effort=list(Q))])
            dyn.header.stamp = time_msg(ns)
            bag.write(topics[run_file.DYNAMICS], ns, ns, serialize_message(dyn))
    path, _ = bag.close()
    return path


def rest(t, q, Q):
    """Return a sample at rest: the held pose q, q' = q'' = 0 and the holding torque Q."""
    return (t, q, (0.0, 0.0), (0.0, 0.0), Q)


POSE_A, POSE_B = (0.1, 1.2), (0.4, 0.9)
HOLD_A, HOLD_B = (0.3, -0.2), (0.5, -0.2)      # the payload changed during the dwell
# File A: a pre-roll sample (outside the cycle, huge torque), the run 0 .. 0.5 s, a tail at
# rest. File B: pre-roll at rest at the same pose (other holding torque), the run 2.0 .. 2.4 s
# (pose B at its end) and a tail sample after the cycle (huge torque again).
RUN_A = [rest(-0.1, POSE_A, (9.0, 9.0)),
         rest(0.0, POSE_A, HOLD_A),
         (0.1, POSE_A, (0.5, -0.4), (5.0, -4.0), (1.0, -0.6)),
         (0.2, POSE_A, (1.0, -0.8), (2.0, -1.0), (0.8, 0.3)),
         (0.3, POSE_A, (1.2, -0.5), (-2.0, 3.0), (-0.6, 0.5)),
         (0.4, POSE_A, (0.6, -0.2), (-6.0, 3.0), (-1.1, -0.1)),
         rest(0.5, POSE_A, HOLD_A), rest(0.6, POSE_A, HOLD_A), rest(0.7, POSE_A, HOLD_A)]
RUN_B = [rest(1.8, POSE_A, HOLD_B), rest(1.9, POSE_A, HOLD_B), rest(2.0, POSE_A, HOLD_B),
         (2.1, POSE_A, (-0.7, 0.9), (-7.0, 9.0), (-0.9, 1.2)),
         (2.2, POSE_A, (-1.3, 1.1), (-1.0, 2.0), (0.7, -0.4)),
         (2.3, POSE_A, (-0.6, 0.4), (6.0, -7.0), (0.4, 0.2)),
         rest(2.4, POSE_B, HOLD_B), rest(2.5, POSE_B, (9.0, 9.0))]
# joint1: gear 2, efficiency 0.8, rotor 0.01 kg m^2 from the motors file (the model has none);
# joint2: gear 3, efficiency 0.9, the model carries I_m2 = 0.09 kg m^2 (J = 0.09 / 9 = 0.01).
MOTOR_INERTIAS = (0.0, 0.09)
DRIVES = {'joint1': dict(gear_ratio=2.0, efficiency=0.8, rotor_inertia=0.01, rated_torque=1.0,
                         peak_torque=3.0, max_speed=5.0),
          'joint2': dict(gear_ratio=3.0, efficiency=0.9, rated_torque=1.0, peak_torque=3.0,
                         max_speed=5.0)}


def motors_file(tmp_path, drives=None, name='motors.yaml'):
    """Write a motors.yaml of drives (default DRIVES); return its path."""
    path = tmp_path / name
    path.write_text(json.dumps(drives or DRIVES))       # JSON is YAML
    return path


@pytest.fixture
def cycle_files(tmp_path):
    """Return the two synthetic files of the cycle (B given first: the order is found)."""
    a = write_run(tmp_path, 'a', RUN_A, [(0.0, 0.5)], MOTOR_INERTIAS)
    b = write_run(tmp_path, 'b', RUN_B, [(2.0, 2.4)], MOTOR_INERTIAS, no_ddq=(2.2,))
    return b, a


def hand_tau(Q, dq, ddq, N, eta, J, I_m):
    """Motor torque by hand: the load Q - I_m q'' through the gear, then the rotor N J q''."""
    load = Q - I_m * ddq
    through = load / (N * eta) if load * dq >= 0 else load * eta / N
    return through + N * J * ddq


def hand_points(j):
    """Return [(t, w, tau)] of joint j over the cycle's recorded samples, by hand."""
    N, eta = DRIVES[JOINTS[j]]['gear_ratio'], DRIVES[JOINTS[j]]['efficiency']
    J = (0.01, 0.09 / 9)[j]
    samples = [s for s in RUN_A + RUN_B if 0.0 <= s[0] <= 2.4]
    points = []
    for k, (t, q, dq, ddq, Q) in enumerate(samples):
        a = ddq[j]
        if t == 2.2:     # no ~/dynamics there: q'' by central difference of q'
            a = (samples[k + 1][2][j] - samples[k - 1][2][j]) / 0.2
        points.append((t, N * dq[j], hand_tau(Q[j], dq[j], a, N, eta, J, MOTOR_INERTIAS[j])))
    return points


def hand_rms(points, hold_until=1.7, gap=(0.7, 1.8)):
    """RMS by hand: the trapezoid over each 0.1 s step, the gap held at its start's value."""
    integral = 0.0
    for (t1, _, a), (t2, _, b) in zip(points, points[1:]):
        if (t1, t2) == gap:      # held: a over [0.7, 1.7], then one step to the next sample
            integral += a * a * (hold_until - t1) + 0.5 * (t2 - hold_until) * (a * a + b * b)
        else:
            integral += 0.5 * (t2 - t1) * (a * a + b * b)
    return math.sqrt(integral / 2.4)


def run_json(tmp_path, files, motors, capsys, code=0, extra=()):
    """Run size_motors with --json; check its exit code; return (report, printed lines)."""
    out = tmp_path / 'report.json'
    assert size_motors.main([str(f) for f in files] + ['--motors', str(motors), '--json',
                                                       str(out)] + list(extra)) == code
    printed = capsys.readouterr().out.splitlines()
    return json.loads(out.read_text()), printed


def test_a_cycle_of_two_files_with_a_gap_by_hand(tmp_path, cycle_files, capsys):
    report, printed = run_json(tmp_path, cycle_files, motors_file(tmp_path), capsys)
    assert report['pass'] is True
    assert [f['path'] for f in report['files']] == [str(p) for p in cycle_files[::-1]]
    assert report['cycle_duration_s'] == pytest.approx(2.4, abs=1e-12)
    assert report['samples'] == 15 and report['ddq_recorded_samples'] == 14
    (gap,) = report['gaps_held']
    assert (gap['t_from'], gap['t_to']) == (pytest.approx(0.7), pytest.approx(1.8))
    assert gap['Q'] == list(HOLD_A) and gap['q'] == list(POSE_A)
    joints = {r['joint']: r for r in report['joints']}
    for j, name in enumerate(JOINTS):
        points, row = hand_points(j), joints[name]
        assert row['rms_torque'] == pytest.approx(hand_rms(points), rel=1e-12)
        assert row['peak_torque'] == pytest.approx(max(abs(p[2]) for p in points), rel=1e-12)
        assert row['peak_speed'] == pytest.approx(max(abs(p[1]) for p in points), rel=1e-12)
        assert row['rms_speed'] == pytest.approx(hand_rms([(t, 0, w) for t, w, _ in points]),
                                                 rel=1e-12)
        assert row['peak_power'] == pytest.approx(max(abs(p[1] * p[2]) for p in points),
                                                  rel=1e-12)
        worst = row['worst']['peak torque']
        k = max(range(len(points)), key=lambda i: abs(points[i][2]))
        assert (worst['t'], worst['speed'], worst['torque']) == pytest.approx(points[k])
        rating = DRIVES[name]['rated_torque']
        assert row['margins']['rated_torque'] == pytest.approx(
            1 - row['rms_torque'] / rating, rel=1e-12)
    # The sample outside the cycle (9 N m) did not count, and the rotor inertias were said.
    assert joints['joint1']['peak_torque'] < 4.0 and joints['joint2']['peak_torque'] < 4.0
    assert joints['joint1']['rotor_inertia']['source'] == 'motors.yaml'
    assert joints['joint2']['rotor_inertia']['source'] == 'model'
    text = '\n'.join(printed)
    assert 'held t = 0.7000 .. 1.8000 s (1.1000 s, between ' in text
    assert 'the holding torque changes over the gap' in text
    assert "q'': recorded (~/dynamics) at 14 of 15 samples, differentiated from q'" in text
    assert "joint2: N = 3, eta = 0.9; rotor inertia in the model's motor_inertias (I_m = 0.09" \
           in text and 'not added twice' in text
    assert printed[-1] == 'PASS: every joint within its ratings'


def test_a_pose_changed_over_a_gap_is_warned_about(tmp_path, capsys):
    a = write_run(tmp_path, 'a', RUN_A, [(0.0, 0.5)], MOTOR_INERTIAS)
    moved = [(t, (0.2, 1.2), *rest) if t < 2.05 else (t, q, *rest) for t, q, *rest in RUN_B]
    b = write_run(tmp_path, 'moved', moved, [(2.0, 2.4)], MOTOR_INERTIAS)
    report, printed = run_json(tmp_path, [a, b], motors_file(tmp_path), capsys)
    assert report['notes'][0] == ('warning: over the gap at t = 0.7000 .. 1.8000 s the pose '
                                  'changes (joint1: 0.1 -> 0.2): a motion or a ~/reset that is '
                                  'not in the files')
    assert report['notes'][0] in printed


def test_cycle_holds_the_last_pose_after_the_last_run(tmp_path, cycle_files, capsys):
    motors = motors_file(tmp_path)
    report, printed = run_json(tmp_path, cycle_files, motors, capsys, extra=['--cycle', '3'])
    assert report['cycle_duration_s'] == 3.0 and report['samples'] == 15
    end = report['gaps_held'][-1]
    assert (end['t_from'], end['t_to']) == (pytest.approx(2.4), 3.0)
    assert end['where'] == "after the last run's end, to the end of --cycle"
    assert end['Q'] == list(HOLD_B) and end['q'] == list(POSE_B)
    for j, row in enumerate(report['joints']):
        points = hand_points(j)
        square = hand_rms(points) ** 2 * 2.4 + points[-1][2] ** 2 * 0.6    # held to 3 s
        assert row['rms_torque'] == pytest.approx(math.sqrt(square / 3.0), rel=1e-12)
    assert "to the end of --cycle, the last pose held after the last run's end" in printed[0]
    assert size_motors.main([str(f) for f in cycle_files] + ['--motors', str(motors),
                                                             '--cycle', '2']) == 2
    assert capsys.readouterr().err == ('size_motors: --cycle 2: shorter than the runs (from '
                                       "the first run's start to the last run's end: 2.4 s)\n")


def test_the_efficiency_depends_on_who_drives(tmp_path, capsys):
    # One sample driving (Q q' > 0) and one driven back (Q q' < 0), same |Q|: N = 2, eta = 0.5.
    samples = [rest(0.0, POSE_A, (0.0, 0.0)), (0.1, POSE_A, (1.0, -1.0), (0.0, 0.0), (2.0, 2.0)),
               (0.2, POSE_A, (1.0, 1.0), (0.0, 0.0), (-2.0, 2.0)),
               rest(0.3, POSE_A, (0.0, 0.0))]
    path = write_run(tmp_path, 'e', samples, [(0.0, 0.3)])
    drive = dict(gear_ratio=2.0, efficiency=0.5, rated_torque=3.0, peak_torque=3.0,
                 max_speed=5.0)
    report, _ = run_json(tmp_path, [path], motors_file(tmp_path, dict.fromkeys(JOINTS, drive)),
                         capsys, extra=['--csv', str(tmp_path / 'e.csv')])
    with open(tmp_path / 'e.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    # joint1 drives at 0.1 s and is driven back at 0.2 s; joint2 the other way round
    assert [float(r['joint1.tau']) for r in rows] == [0.0, 2.0, -0.5, 0.0]
    assert [float(r['joint2.tau']) for r in rows] == [0.0, 0.5, 2.0, 0.0]
    for row in report['joints']:
        # driving: 2 / (2 * 0.5) = 2 N m; driven back: 2 * 0.5 / 2 = 0.5 N m
        assert row['peak_torque'] == 2.0
        assert row['rms_torque'] == pytest.approx(math.sqrt(
            (0.05 * 4 + 0.05 * (4 + 0.25) + 0.05 * 0.25) / 0.3), rel=1e-12)
        assert row['peak_speed'] == 2.0 and row['peak_power'] == 4.0


def test_exceeded_ratings_fail_naming_joint_and_rating(tmp_path, cycle_files, capsys):
    report, _ = run_json(tmp_path, cycle_files, motors_file(tmp_path), capsys)
    rms2 = {r['joint']: r for r in report['joints']}['joint2']['rms_torque']
    tight = {**DRIVES, 'joint2': {**DRIVES['joint2'], 'rated_torque': rms2 * 0.99}}
    report, printed = run_json(tmp_path, cycle_files, motors_file(tmp_path, tight, 'm.yaml'),
                               capsys, code=1)
    assert report['pass'] is False
    assert printed[-1].startswith(f'FAIL: joint2: RMS torque {rms2:.6g} > rated_torque ')
    rows = {r['joint']: r for r in report['joints']}
    assert rows['joint1']['pass'] is True and rows['joint2']['pass'] is False
    assert -0.02 < rows['joint2']['margins']['rated_torque'] < 0.0


def test_a_point_outside_the_torque_speed_curve_fails(tmp_path, cycle_files, capsys):
    report, _ = run_json(tmp_path, cycle_files, motors_file(tmp_path), capsys)
    worst = {r['joint']: r for r in report['joints']}['joint1']['worst']['peak torque']
    # A curve that allows the peak torque at low speed but not at the peak's speed.
    speed, torque = abs(worst['speed']), abs(worst['torque'])
    curve = [[0.0, 2 * torque], [speed, 0.9 * torque], [5.0, 0.9 * torque]]
    drives = {**DRIVES, 'joint1': {**DRIVES['joint1'], 'torque_speed': curve}}
    report, printed = run_json(tmp_path, cycle_files, motors_file(tmp_path, drives, 'c.yaml'),
                               capsys, code=1)
    row = {r['joint']: r for r in report['joints']}['joint1']
    assert row['margins']['torque_speed'] == pytest.approx(1 - 1 / 0.9, rel=1e-9)
    assert row['worst']['torque_speed']['t'] == pytest.approx(worst['t'])
    assert 'FAIL: joint1: torque ' in printed[-1] and '> torque_speed' in printed[-1]


BAD_MOTORS = [
    ({'joint1': DRIVES['joint1']}, 'joint2: missing'),
    ({**DRIVES, 'joint3': DRIVES['joint1']}, 'joint3: not a joint of the runs (did you mean '),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'gear_ration': 2}},
     'joint1.gear_ration: unknown key (did you mean gear_ratio?)'),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'gear_ratio': 0}},
     'joint1.gear_ratio=0: expected a number > 0'),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'gear_ratio': -3}},
     'joint1.gear_ratio=-3: expected a number > 0'),
    ({**DRIVES, 'joint2': {**DRIVES['joint2'], 'efficiency': 1.2}},
     'joint2.efficiency=1.2: expected a number > 0 and <= 1'),
    ({**DRIVES, 'joint2': {**DRIVES['joint2'], 'efficiency': 0}},
     'joint2.efficiency=0: expected a number > 0 and <= 1'),
    ({**DRIVES, 'joint2': {k: v for k, v in DRIVES['joint2'].items() if k != 'max_speed'}},
     'joint2.max_speed: missing'),
    ({**DRIVES, 'joint2': {**DRIVES['joint2'], 'rated_torque': 'two'}},
     "joint2.rated_torque='two': expected a number"),
    ({**DRIVES, 'joint2': {**DRIVES['joint2'], 'rated_torque': 4.0}},
     'joint2.rated_torque=4: expected at most peak_torque=3'),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'rotor_inertia': -1e-3}},
     'joint1.rotor_inertia=-0.001: expected a number >= 0'),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'torque_speed': [[0, 2], [0, 1]]}},
     'joint1.torque_speed[1] speed=0: expected speeds increasing'),
    ({**DRIVES, 'joint1': {**DRIVES['joint1'], 'torque_speed': [[1, 2, 3]]}},
     'joint1.torque_speed=[[1, 2, 3]]: expected a list of [speed, torque] points'),
    ({**DRIVES, 'joint1': 5}, 'joint1=5: expected a mapping of gear_ratio'),
    ([1, 2], 'expected a mapping of joint names to drives, got list'),
]


@pytest.mark.parametrize('drives, said', BAD_MOTORS)
def test_bad_motors_files_are_one_line_naming_the_field(tmp_path, cycle_files, capsys, drives,
                                                        said):
    motors = tmp_path / 'bad.yaml'
    motors.write_text(json.dumps(drives))
    assert size_motors.main([str(f) for f in cycle_files] + ['--motors', str(motors)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err == f'size_motors: {motors}: {said}' + captured.err.split(said, 1)[1]
    assert captured.err.count('\n') == 1 and 'Traceback' not in captured.err


def test_a_binary_motors_file_is_one_line(tmp_path, cycle_files, capsys):
    motors = tmp_path / 'motors.yaml'
    motors.write_bytes(b'\x89PNG\r\n\x1a\n\xff\xfe')
    assert size_motors.main([str(f) for f in cycle_files] + ['--motors', str(motors)]) == 2
    err = capsys.readouterr().err
    assert err == f'size_motors: {motors}: not a text file (a motors.yaml is UTF-8 YAML)\n'


def test_bad_run_files_are_one_line(tmp_path, cycle_files, capsys):
    motors = motors_file(tmp_path)
    text = tmp_path / 'notes.mcap'
    text.write_text('not a bag\n')
    other = planar_chain()
    still = [(t, (0.1, 0.2, 0.3), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3) for t in (0.0, 0.1)]
    three = write_run(tmp_path, 'three', still, [(0.0, 0.1)], (0.0,) * 3, urdf=other.urdf,
                      tip=other.tip_link)
    # A file that stops mid-motion (B without its last samples), one with a hole mid-motion.
    cut = write_run(tmp_path, 'cut', RUN_B[:4], [(2.0, 2.4)], MOTOR_INERTIAS)
    hole = write_run(tmp_path, 'hole', [s for s in RUN_B if s[0] != 2.2], [(2.0, 2.4)],
                     MOTOR_INERTIAS)
    cases = [([tmp_path / 'none.mcap'], f'{tmp_path / "none.mcap"}: cannot read the run file: '
              'No such file or directory'),
             ([text], f"{text}: not an MCAP file (it starts with b'not a ba')"),
             ([cycle_files[1], three], f'{three}: joints joint1, joint2, joint3 differ from '
              f'those of {cycle_files[1]} (joint1, joint2)'),
             ([cut], 'the samples cover t = 0.0000 .. 0.1000 s of the cycle 0 .. 0.4000 s'),
             ([cycle_files[1], hole], 'no sample from t = 2.1000 to 2.3000 s of the cycle '
              f"(in {hole}) while the arm moves (|q'| = 0.9): a run is incomplete")]
    for files, said in cases:
        assert size_motors.main([str(f) for f in files] + ['--motors', str(motors)]) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith(f'size_motors: {said}'), captured.err
        assert captured.err.count('\n') == 1 and captured.out == ''


# ------------------------------------------------------------------------------ a real run


def recorded_samples(mcap_file):
    """Return [(t s, q', q'', Q)] of the recorded paper run's plan window, read with mcap."""
    topics = run_file.robot_topics('/')
    with open(mcap_file, 'rb') as f:
        messages = [(c.topic, m.data) for _, c, m in make_reader(f).iter_messages()]
    (plan,) = [deserialize_message(d, PathMsg) for t, d in messages
               if t == topics[run_file.PLAN]]
    t0, t1 = stamp_ns(plan.poses[0].header.stamp), stamp_ns(plan.poses[-1].header.stamp)
    js = [deserialize_message(d, JointState) for t, d in messages
          if t == topics[run_file.JOINT_STATES]]
    ddq = {stamp_ns(m.header.stamp): m.points[0].accelerations for m in (
        deserialize_message(d, JointTrajectory) for t, d in messages
        if t == topics[run_file.DYNAMICS])}
    assert any(stamp_ns(m.header.stamp) < t0 for m in js)       # the pre-roll: not counted
    window = sorted((m for m in js if t0 <= stamp_ns(m.header.stamp) <= t1),
                    key=lambda m: stamp_ns(m.header.stamp))
    return [((stamp_ns(m.header.stamp) - t0) / 1e9, m.velocity, ddq[stamp_ns(m.header.stamp)],
             m.effort) for m in window]


def test_the_recorded_paper_run_by_hand(demo_run_dir, tmp_path, capsys):
    _, mcap_file = demo_run_dir
    samples = recorded_samples(mcap_file)
    assert len(samples) == 1151
    # The paper's direct drives: tau = Q (I_m q'' out of Q and back on the motor side).
    report, printed = run_json(tmp_path, [mcap_file], PAPER_MOTORS, capsys)
    assert report['pass'] is True and report['samples'] == 1151 and report['gaps_held'] == []
    rows = {r['joint']: r for r in report['joints']}
    for j, name in enumerate(JOINTS):
        Q = [s[3][j] for s in samples]
        square = sum(0.5 * (b[0] - a[0]) * (a[3][j] ** 2 + b[3][j] ** 2)
                     for a, b in zip(samples, samples[1:]))
        assert rows[name]['rms_torque'] == pytest.approx(math.sqrt(square / 1.15), rel=1e-12)
        assert rows[name]['peak_torque'] == pytest.approx(max(map(abs, Q)), rel=1e-12)
        assert rows[name]['peak_speed'] == max(abs(s[1][j]) for s in samples)
        assert rows[name]['rotor_inertia']['source'] == 'model'
    assert printed[-1] == 'PASS: every joint within its ratings'
    # A geared drive with its own rotor inertia (the model's 0.018 kg m^2 out, 2e-4 in).
    geared = dict(gear_ratio=10.0, efficiency=0.7, rotor_inertia=2e-4, rated_torque=0.09,
                  peak_torque=0.5, max_speed=20.0)
    motors = motors_file(tmp_path, dict.fromkeys(JOINTS, geared))
    report, printed = run_json(tmp_path, [mcap_file], motors, capsys, code=1,
                               extra=['--csv', str(tmp_path / 'p.csv'),
                                      '--plots', str(tmp_path / 'figures')])
    row = report['joints'][0]
    tau = [hand_tau(s[3][0], s[1][0], s[2][0], 10.0, 0.7, 2e-4, 1.8e-2) for s in samples]
    assert row['peak_torque'] == pytest.approx(max(map(abs, tau)), rel=1e-12)
    assert row['rotor_inertia']['source'] == 'model and motors.yaml'
    assert 'FAIL: joint1: RMS torque' in printed[-1] and 'joint2' not in printed[-1]
    with open(tmp_path / 'p.csv', newline='') as f:
        table = list(csv.reader(f))
    assert table[0] == ['t', 'joint1.w', 'joint1.tau', 'joint1.P', 'joint2.w', 'joint2.tau',
                        'joint2.P', 'held']
    assert [float(r[2]) for r in table[1:]] == pytest.approx(tau, rel=1e-12)
    for name in ('torque_speed_joint1.png', 'torque_time_joint1.png',
                 'torque_speed_joint2.png', 'torque_time_joint2.png'):
        assert (tmp_path / 'figures' / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
