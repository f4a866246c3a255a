# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller node: paper request, stream contract, every rejection reason, reset, start-up.

In-process (rclpy executor in a thread) and as a subprocess of the installed `controller_node`.
"""
import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from chains import paper_model
from ros_harness import Harness, Listener, stamp_ns, start_process

from primary_controller.core import paper_2dof
from primary_controller.ros import controller_node, plan_client
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.core.kinematics import forward_kinematics
from primary_controller.paths import config_file
from primary_controller.core.planner import plan_line

RATE = 1000.0
PERIOD_NS = 1_000_000
START = (0.5, 0.3)
GOAL = (0.5, 0.5)


@pytest.fixture(scope='module')
def paper_harness():
    """Return (node, listener): one in-process paper node for the module's tests."""
    harness = Harness()
    node = harness.add(PrimaryController(context=harness.context))
    listener = Listener(harness)
    listener.wait_for_stream()
    yield node, listener
    harness.close()


@pytest.fixture
def paper_node(paper_harness):
    """
    Return the module's (node, listener), idle and holding START (initial_positions).

    Whatever the test before did (a motion cut short by a failed assert, a reset left out): the
    fixture waits for a scheduled or running motion to end, then resets, so that one failure
    cannot make every later case fail on "start ... is not the current end-effector position".
    """
    node, listener = paper_harness
    deadline = time.monotonic() + 30.0
    while not (answer := listener.reset()).success:
        assert 'busy' in answer.message, answer.message
        assert time.monotonic() < deadline, f'the node is still busy: {answer.message}'
        time.sleep(0.1)
    wait_for_position(listener, START)
    return node, listener


def wait_until_stamp(listener, t_ns, timeout=10.0):
    deadline = time.monotonic() + timeout
    while True:
        msgs = listener.joint_states(max(0, listener.count() - 5))
        if msgs and stamp_ns(msgs[-1].header.stamp) >= t_ns:
            return
        assert time.monotonic() < deadline, 'stream did not reach the expected stamp'
        time.sleep(0.02)


def run_and_collect(listener, start, goal, duration, **kwargs):
    """Send a plan, wait for its end, return (response, JointStates of the run, dynamics)."""
    first = listener.count()
    response = listener.plan(start, goal, duration, **kwargs)
    assert response.plan.poses, f'rejected: {listener.rejection_reasons()[-1:]}'
    t0 = stamp_ns(response.plan.poses[0].header.stamp)
    t1 = stamp_ns(response.plan.poses[-1].header.stamp)
    wait_until_stamp(listener, t1 + 20 * PERIOD_NS)
    js = [m for m in listener.joint_states(first) if t0 <= stamp_ns(m.header.stamp) <= t1]
    dyn = [m for m in listener.dynamics(max(0, first - 50))
           if t0 <= stamp_ns(m.header.stamp) <= t1]
    return response, js, dyn


def assert_continuous_grid(msgs):
    """Consecutive stamps differ by exactly one period: nothing missing, nothing duplicated."""
    stamps = np.array([stamp_ns(m.header.stamp) for m in msgs])
    steps = np.diff(stamps)
    assert steps.size and np.all(steps == PERIOD_NS), \
        f'stream not on a continuous 1 kHz grid: steps {np.unique(steps)[:10]}'


def check_paper_run(response, js, dyn):
    model = paper_model()
    plan = plan_line(model, np.array([0.0, math.pi / 2]), START + (0.0,), GOAL + (0.0,), 1.15)
    n_expected = round(1.15 * RATE) + 1
    assert len(response.plan.poses) == n_expected
    assert len(js) == n_expected, f'{len(js)} JointState samples in the run'
    t0 = stamp_ns(response.plan.poses[0].header.stamp)
    stamps = np.array([stamp_ns(m.header.stamp) for m in js])
    np.testing.assert_array_equal(stamps, t0 + np.arange(n_expected) * PERIOD_NS)
    effort = np.array([m.effort for m in js])
    position = np.array([m.position for m in js])
    np.testing.assert_allclose(effort, plan.terms.Q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(position, plan.q, rtol=0, atol=1e-9)
    # Independent closed form, eq. (20)-(24).
    _, _, _, _, Q_ref = paper_2dof.paper_case(RATE)
    np.testing.assert_allclose(effort, Q_ref, rtol=0, atol=1e-9)
    assert [m.name for m in js[:1]] == [['joint1', 'joint2']]
    # The dynamics topic: same stamps, terms add up to Q, accelerations from the plan.
    assert len(dyn) == n_expected
    ddq = np.array([m.points[0].accelerations for m in dyn])
    np.testing.assert_allclose(ddq, plan.ddq, atol=1e-9)
    terms = np.array([[p.effort for p in m.points[1:]] for m in dyn])
    np.testing.assert_allclose(terms.sum(axis=1), effort, atol=1e-12)
    np.testing.assert_allclose(terms[:, 0], plan.terms.inertial, atol=1e-9)
    np.testing.assert_allclose(terms[:, 1], plan.terms.coriolis, atol=1e-9)
    np.testing.assert_allclose(terms[:, 2], plan.terms.centrifugal, atol=1e-9)
    rel = np.array([stamp_ns(m.points[0].time_from_start) for m in dyn])
    np.testing.assert_array_equal(rel, np.arange(n_expected) * PERIOD_NS)


def test_paper_request_in_process(paper_node):
    node, listener = paper_node
    first = listener.count()
    response, js, dyn = run_and_collect(listener, START, GOAL, 1.15)
    check_paper_run(response, js, dyn)
    # The whole stream, idle before and hold after, stayed on one continuous grid.
    assert_continuous_grid(listener.joint_states(first))
    # After the run the stream holds the goal with zero velocity and the torque G = 0.
    last = listener.joint_states(listener.count() - 1)[0]
    x = forward_kinematics(paper_model(), np.array([last.position]))[0]
    np.testing.assert_allclose(x[:2], GOAL, atol=1e-9)
    assert list(last.velocity) == [0.0, 0.0] and list(last.effort) == [0.0, 0.0]
    assert listener.reset().success
    wait_for_position(listener, START)
    # Across the run, the hold and the reset: one grid, no stamp twice.
    listener.wait_for_stream(n=50)
    assert_continuous_grid(listener.joint_states(first))


def wait_for_position(listener, xy, timeout=5.0):
    """Wait until the streamed configuration puts the end effector at xy (m)."""
    deadline = time.monotonic() + timeout
    while True:
        if current_xy(listener) == pytest.approx(xy, abs=1e-9):
            return
        assert time.monotonic() < deadline, f'end effector not at {xy}: {current_xy(listener)}'
        time.sleep(0.01)


def test_paper_request_subprocess():
    # In a namespace of its own, so that it never mixes with the module's in-process node.
    proc = start_process('controller_node', '--ros-args', '-r', '__ns:=/sub')
    harness = Harness()
    try:
        listener = Listener(harness, ns='/sub')
        listener.wait_for_stream(timeout=20.0)
        response, js, dyn = run_and_collect(listener, START, GOAL, 1.15)
        check_paper_run(response, js, dyn)
    finally:
        harness.close()
        proc.send_signal(2)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert 'accepted: 1151 samples' in err + out
    assert 'Traceback' not in err


def test_scheduled_start_lies_on_its_grid(paper_node):
    node, listener = paper_node
    now = node.get_clock().now().nanoseconds
    start_ns = now + 300_000_123
    response, js, _ = run_and_collect(listener, START, (0.5, 0.301), 0.05, start_ns=start_ns)
    assert stamp_ns(response.plan.poses[0].header.stamp) == start_ns
    np.testing.assert_array_equal([stamp_ns(m.header.stamp) for m in js],
                                  start_ns + np.arange(51) * PERIOD_NS)


def current_xy(listener):
    last = listener.joint_states(listener.count() - 1)[0]
    return tuple(forward_kinematics(paper_model(), np.array([last.position]))[0][:2])


REJECTIONS = [
    ('non-finite', dict(start=(math.nan, 0.3), goal=GOAL, duration=1.0), 'non-finite'),
    ('wrong frame', dict(start=START, goal=GOAL, duration=1.0, frame_id='world'),
     "wrong frame: start.header.frame_id is 'world'"),
    ('unreachable start', dict(start=(2.0, 0.0), goal=GOAL, duration=1.0),
     'start (2, 0, 0) m is unreachable'),
    ('unreachable goal', dict(start=START, goal=(0.9, 0.5), duration=1.0),
     'goal (0.9, 0.5, 0) m is unreachable'),
    ('mid-way', dict(start=START, goal=(-0.3, 0.1), duration=3.0),
     'path leaves the workspace mid-way: at t = '),
    ('singular', dict(start=START, goal=(0.8, 0.0), duration=3.0),
     'path passes a singular configuration'),
    ('velocity', dict(start=START, goal=GOAL, duration=0.1),
     "joint 'joint2' exceeds its velocity limit 5"),
    ('effort', dict(start=START, goal=GOAL, duration=0.22),
     'the smallest duration that respects the effort limits is 0.235 s'),
    ('zero duration', dict(start=START, goal=GOAL, duration=0.0), 'duration must be > 0'),
    ('negative duration', dict(start=START, goal=GOAL, duration=-1.0), 'duration must be > 0'),
    ('absurd duration', dict(start=START, goal=GOAL, duration=1e6), 'exceeds max_duration'),
    ('too short', dict(start=START, goal=GOAL, duration=1e-4),
     'shorter than two sample periods'),
    ('not at current pose', dict(start=(0.5, 0.35), goal=GOAL, duration=1.0),
     'is not the current end-effector position (0.5, 0.3, 0) m'),
]


@pytest.mark.parametrize('case', REJECTIONS, ids=[c[0] for c in REJECTIONS])
def test_rejections(paper_node, case):
    node, listener = paper_node
    _, kwargs, expected = case
    kwargs = dict(kwargs)
    assert current_xy(listener) == pytest.approx(START, abs=1e-12)
    first = listener.count()
    before = len(listener.rejection_reasons())
    response = listener.plan(kwargs.pop('start'), kwargs.pop('goal'), kwargs.pop('duration'),
                             **kwargs)
    assert list(response.plan.poses) == []
    reason = listener.wait_reason(before)
    assert expected in reason, reason
    listener.wait_for_stream(n=100)
    assert_continuous_grid(listener.joint_states(first))
    # A valid request still succeeds afterwards (a zero-length line at the current pose).
    response, js, _ = run_and_collect(listener, START, START, 0.02)
    assert len(js) == 21


def test_reject_start_too_far_ahead(paper_node):
    node, listener = paper_node
    before = len(listener.rejection_reasons())
    later = node.get_clock().now().nanoseconds + 3600 * 10 ** 9
    response = listener.plan(START, GOAL, 1.0, start_ns=later)
    assert list(response.plan.poses) == []
    assert 'more than max_start_delay 60 s' in listener.wait_reason(before)


def test_check_trajectory_plans_without_moving(paper_node):
    node, listener = paper_node
    from nav_msgs.srv import GetPlan
    from primary_controller.ros.plan_client import build_request
    client = listener.node.create_client(GetPlan, '/primary_controller/check_trajectory')
    first = listener.count()
    ok = listener.call(client, build_request(START, GOAL, 1.15))
    assert len(ok.plan.poses) == 1151
    before = len(listener.rejection_reasons())
    bad = listener.call(client, build_request(START, GOAL, 0.1))
    assert list(bad.plan.poses) == []
    assert 'velocity limit' in listener.wait_reason(before)
    listener.wait_for_stream(n=100)
    # Nothing moved: the stream kept holding the start.
    positions = np.array([m.position for m in listener.joint_states(first)])
    np.testing.assert_array_equal(positions, [[0.0, math.pi / 2]] * len(positions))


def test_reject_start_in_the_past(paper_node):
    node, listener = paper_node
    before = len(listener.rejection_reasons())
    past = node.get_clock().now().nanoseconds - 10 ** 9
    response = listener.plan(START, GOAL, 1.0, start_ns=past)
    assert list(response.plan.poses) == []
    assert 'start in the past' in listener.wait_reason(before)


def test_reject_busy_then_reset(paper_node):
    node, listener = paper_node
    first_msg = listener.count()
    first = listener.plan(START, GOAL, 0.6)
    assert first.plan.poses
    t_end = stamp_ns(first.plan.poses[-1].header.stamp)
    before = len(listener.rejection_reasons())
    second = listener.plan(GOAL, START, 0.6)
    assert list(second.plan.poses) == []
    reason = listener.wait_reason(before)
    assert f'busy with another trajectory until {t_end // 10**9}.{t_end % 10**9:09d}' in reason
    refused = listener.reset()
    assert not refused.success and 'busy' in refused.message
    wait_until_stamp(listener, t_end + 5 * PERIOD_NS)
    assert current_xy(listener) == pytest.approx(GOAL, abs=1e-9)
    assert listener.reset().success
    wait_for_position(listener, START)
    for _ in range(5):
        assert listener.reset().success
    listener.wait_for_stream(n=50)
    assert_continuous_grid(listener.joint_states(first_msg))


def test_start_now_without_delay_never_repeats_a_stamp():
    """
    start_delay = 0.

    The plan may start on the tick the stream thread is waiting for; it replaces that hold sample
    instead of repeating its stamp.
    """
    harness = Harness()
    try:
        harness.add(PrimaryController(
            context=harness.context, namespace='nodelay',
            parameter_overrides=[Parameter('start_delay', value=0.0)]))
        listener = Listener(harness, ns='/nodelay')
        listener.wait_for_stream()
        first = listener.count()
        for a, b in ((START, (0.5, 0.301)), ((0.5, 0.301), START)) * 3:
            run_and_collect(listener, a, b, 0.05)
        listener.wait_for_stream(n=50)
        assert_continuous_grid(listener.joint_states(first))
    finally:
        harness.close()


def test_position_limits_with_own_urdf():
    with open(config_file('paper_2dof.urdf')) as f:
        urdf = f.read().replace('lower="-3.14159265358979" upper="3.14159265358979"',
                                'lower="-0.3" upper="0.3"', 1)
    harness = Harness()
    try:
        node = harness.add(PrimaryController(
            context=harness.context, namespace='limited',
            parameter_overrides=[Parameter('robot_description', value=urdf)]))
        assert node.model.upper[0] == 0.3
        listener = Listener(harness, ns='/limited')
        listener.wait_for_stream()
        before = len(listener.rejection_reasons())
        response = listener.plan(START, GOAL, 1.15)
        assert list(response.plan.poses) == []
        reason = listener.wait_reason(before)
        assert "joint 'joint1' leaves its position limits [-0.3, 0.3]" in reason, reason
    finally:
        harness.close()


BAD_PARAMS = [
    ('rate_hz', '-5.0', 'rate_hz'),
    ('motor_inertias', '[0.1, 0.2, 0.3]', 'motor_inertias'),
    ('initial_positions', '[0.0]', 'initial_positions=[0.0]'),
    ('tip_link', 'no_such_link', "tip_link='no_such_link'"),
    ('robot_description_file', '/nonexistent/robot.urdf', '/nonexistent/robot.urdf'),
    ('gravity', '[0.0, 9.81]', 'gravity'),
    ('use_sim_time', 'true', 'use_sim_time=true'),
]


def bad_params_file(tmp_path, name, value, node='primary_controller'):
    params = tmp_path / 'bad.yaml'
    params.write_text(f'{node}:\n  ros__parameters:\n    {name}: {value}\n')
    return params


def assert_one_line(err, value, expected):
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and expected in lines[0], err
    assert value.split(',')[0].strip('[') in lines[0], err


@pytest.mark.parametrize('name,value,expected', BAD_PARAMS, ids=[b[0] for b in BAD_PARAMS])
def test_bad_params_file(tmp_path, capfd, name, value, expected):
    """
    controller_node's main in this process (no stream process is started for a bad value).

    In a namespace of its own: a second node named primary_controller in this process (the
    module's) would make rclpy warn "Publisher already registered" for its rosout logger.
    """
    params = bad_params_file(tmp_path, name, value, f'/bad_{name}/primary_controller')
    code = controller_node.main(['controller_node', '--ros-args', '-r', f'__ns:=/bad_{name}',
                                 '--params-file', str(params)])
    out, err = capfd.readouterr()
    assert code == 2, (out, err)
    assert_one_line(err, value, expected)


def test_a_bad_params_file_ends_the_installed_executable_with_exit_2(tmp_path):
    """The exit-code contract as a user meets it: the console script, as ros2 run starts it."""
    name, value, expected = BAD_PARAMS[0]
    proc = start_process('controller_node', '--ros-args', '--params-file',
                         str(bad_params_file(tmp_path, name, value)))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (out, err)
    assert_one_line(err, value, expected)


def test_a_bad_description_names_the_element_and_the_value(tmp_path):
    """The one line says where in the URDF: the file, the link's element, the value."""
    urdf = tmp_path / 'negative_mass.urdf'
    with open(config_file('paper_2dof.urdf')) as f:
        urdf.write_text(f.read().replace('<mass value="0.5"/>', '<mass value="-1.15"/>'))
    proc = start_process('controller_node', '--ros-args', '-p',
                         f'robot_description_file:={urdf}')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, (out, err)
    assert err.strip() == (f"[primary_controller] bad parameter: robot_description_file='{urdf}': "
                           "link 'payload' <inertial> <mass>: value must be >= 0, got -1.15"), err


def test_parameters_mirror_the_config_file():
    from primary_controller.control.controller_config import default_parameters, PARAMETERS
    assert set(default_parameters()) == {spec.name for spec in PARAMETERS}
    for spec in PARAMETERS:
        assert spec.description


def test_rclpy_is_initialised_per_harness_only():
    assert not rclpy.ok()


def test_six_joint_robot_tracks_orientation():
    """
    PUMA 560 (config/puma560.yaml, package:// URDF path).

    A zero quaternion means the current orientation, kept to the goal; another start orientation is
    rejected.
    """
    import yaml
    from primary_controller.core.planner import tip_pose
    with open(config_file('puma560.yaml')) as f:
        values = yaml.safe_load(f)['/**/primary_controller']['ros__parameters']
    harness = Harness()
    try:
        node = harness.add(PrimaryController(
            context=harness.context, namespace='puma',
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]))
        assert node.model.n == 6 and node.model.task_dim == 6
        listener = Listener(harness, ns='/puma')
        listener.wait_for_stream()
        q0 = np.array(values['initial_positions'])
        x0, R0 = tip_pose(node.model, q0)
        response, js, _ = run_and_collect(listener, x0, x0 + [0.02, 0.0, -0.02], 0.5)
        assert len(js) == 501
        q_end = np.array(js[-1].position)
        x1, R1 = tip_pose(node.model, q_end)
        np.testing.assert_allclose(x1, x0 + [0.02, 0.0, -0.02], atol=1e-9)
        np.testing.assert_allclose(R1, R0, atol=1e-9)
        from primary_controller.ros.plan_client import build_request
        request = build_request(x1, x0, 0.5)
        request.start.pose.orientation.w = 1.0      # identity: not the current orientation
        before = len(listener.rejection_reasons())
        bad = listener.call(listener.plan_client, request)
        assert list(bad.plan.poses) == []
        assert 'start orientation differs from the current one' in listener.wait_reason(before)
    finally:
        harness.close()


@pytest.mark.parametrize('duration', ['nan', 'inf', '3e9', '-1'])
def test_cli_rejects_bad_durations_with_one_line(capfd, duration):
    code = plan_client.main(['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration',
                             duration])   # in this process; the CLI as a process: below
    out, err = capfd.readouterr()
    assert code == 2, (out, err)
    assert 'Traceback' not in err and '--duration must be' in err


def test_cli_prints_the_rejection_reason_and_exits_1(paper_node):
    proc = start_process('plan_trajectory', '--start', '0.5', '0.3', '--goal', '0.9', '0.5',
                         '--duration', '1')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 1, (out, err)
    assert out.startswith('rejected: goal (0.9, 0.5, 0) m is unreachable'), out
