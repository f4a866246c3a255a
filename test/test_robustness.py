# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller under load and abuse: every caller answered, long requests bounded, no crash.

Each test names the item of the robustness issue it guards: concurrent callers (1), long
requests' stream pauses and memory (3), requests that must not end the process (4), one-line
errors (6), reasons that say what happened (7), shutdown and the CLI (9), echoed user text (10).
"""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.srv import GetPlan
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import Harness, Listener, start_process

from primary_controller.paths import config_file
from primary_controller.ros import controller_node
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.ros.plan_client import build_parser, build_request

START = (0.5, 0.3)
GOAL = (0.5, 0.5)


@pytest.fixture(scope='module')
def node_and_listener():
    harness = Harness()
    node = harness.add(PrimaryController(context=harness.context, namespace='robust'))
    listener = Listener(harness, ns='/robust')
    listener.wait_for_stream()
    yield node, listener, harness
    harness.close()


def reason_of(listener, call):
    before = len(listener.rejection_reasons())
    response = call()
    assert list(response.plan.poses) == []
    return listener.wait_reason(before)


# 1 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize('service', ['check_trajectory', 'plan_trajectory'])
def test_a_hundred_concurrent_callers_all_get_an_answer(node_and_listener, service):
    """100 clients call at once: every one gets a plan or a rejection (default QoS: 10 did)."""
    _, listener, harness = node_and_listener
    caller = rclpy.create_node('callers', context=harness.context)
    # Every client of a service receives every response and drops the others' (ros2/rclcpp#2397);
    # with the default depth of 10, a caller whose executor falls 10 responses behind loses its
    # own (15 of 100 once in CI; 39 of 100 here with 200 earlier clients still alive). A caller
    # that may be one of N concurrent ones keeps N responses: then none can be pushed out.
    concurrent = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    clients = [caller.create_client(GetPlan, f'/robust/primary_controller/{service}',
                                    qos_profile=concurrent)
               for _ in range(100)]
    harness.add(caller, events=True)
    for client in clients:
        assert client.wait_for_service(timeout_sec=30.0)
    # wait_for_service sees this side matched; the server's side may match a little later, and
    # rmw_fastrtps does not send a response to a reader it has not matched (ros2/rmw_fastrtps#390).
    time.sleep(0.5)
    futures = [client.call_async(build_request(START, (0.5, 0.31), 0.2)) for client in clients]
    deadline = time.monotonic() + 60.0
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        time.sleep(0.05)
    answered = [f.result() for f in futures if f.done()]
    assert len(answered) == 100, f'{100 - len(answered)} callers never got an answer'
    accepted = sum(bool(r.plan.poses) for r in answered)
    assert accepted == (100 if service == 'check_trajectory' else 1)
    if service == 'plan_trajectory':
        time.sleep(0.4)
        assert listener.reset().success


# 3: the 300 s check is test_long_check.py (a module of its own: no other node meanwhile)


def test_memory_estimate_rejects_a_request_before_planning(node_and_listener):
    """max_duration raised at run time: a 3600 s check is rejected with its memory figure."""
    node, listener, _ = node_and_listener
    node.set_parameters([Parameter('max_duration', value=86400.0)])
    try:
        reason = reason_of(listener, lambda: listener.call(
            listener.node.create_client(GetPlan, '/robust/primary_controller/check_trajectory'),
            build_request(START, GOAL, 3600.0)))
    finally:
        node.set_parameters([Parameter('max_duration', value=600.0)])
    assert 'the plan needs about' in reason and 'MB (3600001 samples of 2 joints)' in reason
    assert 'more than max_plan_memory_mb 2048' in reason
    listener.wait_for_stream(n=50)


def test_memory_estimate_bounds_what_a_plan_takes():
    """
    The estimate is an upper bound of plan_line's peak (tracemalloc), within 3x of it.

    Traced in a process of its own (test/plan_peak_probe.py): this one runs a node's threads.
    """
    probe = subprocess.run([sys.executable, str(Path(__file__).with_name('plan_peak_probe.py'))],
                           capture_output=True, text=True, timeout=300,
                           cwd=Path(__file__).parent)
    assert probe.returncode == 0, probe.stderr[-2000:]
    rows = json.loads(probe.stdout)
    assert [name for name, _, _ in rows] == ['paper_2dof', 'six_r', 'seven_r']
    for name, peak, estimate in rows:
        assert peak <= estimate <= 3 * peak, (name, peak, estimate)


# 4 --------------------------------------------------------------------------------------------
@pytest.mark.parametrize('failure', [MemoryError, RuntimeError])
def test_a_failing_request_is_answered_and_the_node_keeps_streaming(node_and_listener,
                                                                    monkeypatch, failure):
    node, listener, _ = node_and_listener
    import primary_controller.control.session as session

    def broken(*args, **kwargs):
        raise failure('simulated')
    monkeypatch.setattr(session, 'plan_motion', broken)
    reason = reason_of(listener, lambda: listener.plan(START, GOAL, 1.15))
    expected = 'out of memory' if failure is MemoryError else 'internal error: RuntimeError'
    assert expected in reason
    monkeypatch.undo()
    listener.wait_for_stream(n=50)
    response = listener.plan(START, (0.5, 0.301), 0.05)
    assert response.plan.poses
    time.sleep(0.3)
    assert listener.reset().success


# 6 --------------------------------------------------------------------------------------------
def _chain_urdf(extra_links=0, loop_to_base=False, fixed_depth=0):
    with open(config_file('paper_2dof.urdf')) as f:
        text = f.read()
    parts = []
    parent = 'payload'
    for k in range(fixed_depth):
        parts.append(f'<link name="deep{k}"><inertial><mass value="0.001"/><inertia ixx="1e-9" '
                     'iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                     f'<joint name="deep_joint{k}" type="fixed"><parent link="{parent}"/>'
                     f'<child link="deep{k}"/><origin xyz="0 0 0.001"/></joint>')
        parent = f'deep{k}'
    if loop_to_base:
        parts.append('<joint name="back" type="fixed"><parent link="payload"/>'
                     '<child link="base_link"/></joint>')
    return text.replace('</robot>', ''.join(parts) + '</robot>')


def test_1500_nested_fixed_links_fold_without_recursion():
    """Folding is iterative: 1500 fixed links below the tip fold into it (no RecursionError)."""
    from primary_controller.core.urdf import load_chain
    model = load_chain(_chain_urdf(fixed_depth=1500), 'base_link', 'payload')
    assert model.n == 2
    assert sum(b.mass for b in model.folded_bodies) == pytest.approx(1.5, rel=1e-9)


@pytest.mark.parametrize('case', ['not utf-8', 'loop through base'])
def test_bad_descriptions_are_one_line_and_exit_2(tmp_path, capfd, case):
    path = tmp_path / 'robot.urdf'
    if case == 'not utf-8':
        path.write_bytes(_chain_urdf().replace('payload', 'pa\xffyload').encode('latin-1'))
        expected = 'not UTF-8 text'
    else:
        path.write_text(_chain_urdf(loop_to_base=True))
        expected = 'kinematic loop through joints'
    code = controller_node.main(['controller_node', '--ros-args', '-r',
                                 f'__ns:=/bad{abs(hash(case))}', '-p',
                                 f'robot_description_file:={path}'])   # in this process
    _, err = capfd.readouterr()
    assert 'Traceback' not in err, err[-2000:]
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and expected in lines[0], err[-2000:]
    if case == 'loop through base':
        assert "'back'" in lines[0]


# 7 --------------------------------------------------------------------------------------------
def test_a_reachable_goal_behind_the_inner_hole_is_a_path_reason(node_and_listener):
    """(-0.5, -0.3) is reachable; the straight line to it crosses the unreachable inner disc."""
    _, listener, _ = node_and_listener
    reason = reason_of(listener, lambda: listener.plan(START, (-0.5, -0.3), 3.0))
    assert 'unreachable' not in reason.split(':')[0] and 'goal' not in reason.split(':')[0]
    assert reason.startswith('path leaves the workspace mid-way: at t = '), reason


def test_a_start_off_the_plane_within_tolerance_is_the_current_pose(node_and_listener):
    """A start 0.5 mm off the arm's plane is within start_tolerance (1 mm): it is accepted."""
    _, listener, _ = node_and_listener
    response = listener.plan((0.5, 0.3, 0.0005), (0.5, 0.301), 0.05)
    assert response.plan.poses, listener.rejection_reasons()[-1:]
    time.sleep(0.3)
    assert listener.reset().success


def test_reasons_carry_no_numpy_reprs(node_and_listener):
    _, listener, _ = node_and_listener
    for start, goal, duration in ((START, (2.0, 0.0), 1.0), ((0.6, 0.3), GOAL, 1.0),
                                  (START, GOAL, 0.1), (START, GOAL, 0.22), (START, GOAL, 1e-4)):
        reason = reason_of(listener, lambda: listener.plan(start, goal, duration))
        assert 'np.' not in reason and 'array(' not in reason, reason


# 9 --------------------------------------------------------------------------------------------
def test_the_cli_takes_any_float_position():
    args = build_parser().parse_args(['--start', '0.306891', '-7.42545e-17', '0.486882',
                                      '--goal', '-1e-3', '-.5', '--duration', '1.5'])
    assert args.start == [0.306891, -7.42545e-17, 0.486882] and args.goal == [-1e-3, -0.5]


@pytest.mark.slow
def test_sigint_always_exits_0_quietly():
    """
    Ctrl-C at different moments of the start-up and of the run: exit 0, no traceback.

    The six nodes start together and each is interrupted at its own delay after it runs the
    package's code (numpy mapped: its first imports, under the entry point's guard); 0 is during
    those imports. Before that the interpreter initializes itself (up to 0.3 s here under a
    parallel run), where no Python code can take a SIGINT: Python ends with its own message.
    """
    delays = (0.0, 0.3, 0.8, 1.5, 2.5, 4.0)
    procs = [start_process('controller_node', '--ros-args', '-r', f'__ns:=/sigint{k}')
             for k in range(len(delays))]
    started = [running_package_code(proc) for proc in procs]
    for proc, start, delay in sorted(zip(procs, started, delays), key=lambda p: p[1] + p[2]):
        time.sleep(max(0.0, start + delay - time.monotonic()))
        proc.send_signal(signal.SIGINT)
    for proc, delay in zip(procs, delays):
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, (delay, err[-2000:])
        assert 'Traceback' not in err and 'RCLError' not in err, (delay, err[-2000:])


def running_package_code(proc, timeout=30.0):
    """Return the monotonic time at which the process has numpy mapped (our imports began)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if 'numpy' in Path(f'/proc/{proc.pid}/maps').read_text():
                return time.monotonic()
        except OSError:
            pass
        time.sleep(0.002)
    raise AssertionError(f'process {proc.pid} did not import numpy within {timeout:g} s')


# 10 -------------------------------------------------------------------------------------------
def test_user_text_is_cut_and_bad_nanoseconds_rejected(node_and_listener):
    _, listener, _ = node_and_listener
    request = build_request(START, GOAL, 1.0, frame_id='x' * 1_000_000)
    reason = reason_of(listener, lambda: listener.call(listener.plan_client, request))
    assert len(reason) < 300 and '(1000000 characters)' in reason
    request = build_request(START, GOAL, 1.0)
    request.goal.header.stamp.nanosec = 1_500_000_000
    reason = reason_of(listener, lambda: listener.call(listener.plan_client, request))
    assert 'goal.header.stamp.nanosec = 1500000000: must be < 1000000000' in reason
