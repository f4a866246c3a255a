# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The real ros2_control in the loop: controller_manager, mock hardware and the stock controllers.

Runs when `make ros2-control` has built its workspace (scripts/ros2_control/build.sh --check says
so; one skip line otherwise, naming why: absent, partial or stale). Each test brings the stack up
with the real `ros2 launch primary_controller ros2_control.launch.py` in the workspace's shell
($ROS2_CONTROL_WS/setup.bash) and reads the hardware through joint_state_broadcaster's
/joint_states: GenericSystem mirrors every command interface to its state interface, so the
efforts there are the ones the hardware was commanded, in the hardware's joint order.
"""
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import REPO

WS = Path(os.environ.get('ROS2_CONTROL_WS')
          or Path.home() / '.cache' / 'primary_controller' / 'ros2_control_ws')
BUILD = REPO / 'scripts' / 'ros2_control' / 'build.sh'


def _workspace():
    """Return (ready, the build script's one line about the workspace)."""
    env = dict(os.environ, ROS2_CONTROL_WS=str(WS), VENV=sys.prefix)
    check = subprocess.run(['bash', str(BUILD), '--check'], env=env, capture_output=True,
                           text=True, timeout=120)
    return check.returncode == 0, (check.stdout + check.stderr).strip()


READY, STATE = _workspace()
if not READY:
    pytest.skip(STATE, allow_module_level=True)

import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import Harness, Listener, stamp_ns  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from chains import paper_model  # noqa: E402
from primary_controller.control import ros2_control_block as block  # noqa: E402
from primary_controller.core.planner import holding_torque  # noqa: E402
from primary_controller.control.controller_config import config_from_file  # noqa: E402
from primary_controller.core.dynamics import gravity_vector_G  # noqa: E402
from primary_controller.core.planner import plan_line, PlannerSettings, tip_pose  # noqa: E402
from primary_controller.ros.messages import RawTopics  # noqa: E402
from primary_controller.ros.plan_client import build_request  # noqa: E402

TRAJECTORY = 'joint_trajectory_controller' in re.search(
    r'^targets: (.*)$', (WS / '.built').read_text(), re.MULTILINE).group(1).split()
PAPER_PARAMS = REPO / 'config' / 'paper_2dof.yaml'
PUMA_PARAMS = REPO / 'config' / 'puma560.yaml'
PUMA_URDF = REPO / 'config' / 'puma560.urdf'
BROADCAST_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
MATCH_TOL = 1e-9   # N m: an effort row "is" a computed one (the plan's Q, G(q)) within this
PLAN_TIMEOUT = 90.0   # s for a plan's answer (a 6-joint plan took 20 s on the loaded machine)
START_AHEAD_S = 30.0   # s from a scheduled plan's request to its start


def ask_plan(listener, start, goal, duration):
    """Return the answer to plan_trajectory start -> goal in duration s."""
    return listener.call(listener.plan_client, build_request(start, goal, duration),
                         timeout=PLAN_TIMEOUT)


class Stack:
    """`ros2 launch primary_controller ros2_control.launch.py ARGS` in the workspace's shell."""

    def __init__(self, log_path, *args):
        command = (f'. {WS}/setup.bash && exec ros2 launch primary_controller '
                   f'ros2_control.launch.py {" ".join(args)}')
        self.log_path = log_path
        self.lines = []
        self.changed = threading.Condition()
        self.process = subprocess.Popen(['bash', '-c', command], stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True,
                                        start_new_session=True)
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        with open(self.log_path, 'w', encoding='utf-8') as log:
            for line in self.process.stdout:
                log.write(line)
                log.flush()
                with self.changed:
                    self.lines.append(line)
                    self.changed.notify_all()
        with self.changed:
            self.changed.notify_all()

    @property
    def output(self):
        return ''.join(self.lines)

    def wait_for(self, pattern, count=1, timeout=120.0):
        """Wait until pattern is in the output count times; fail (with the log) otherwise."""
        deadline = time.monotonic() + timeout
        with self.changed:
            while True:
                output = self.output
                if len(re.findall(pattern, output)) >= count:
                    return
                ended = self.process.poll() is not None and not self.reader.is_alive()
                left = deadline - time.monotonic()
                if left <= 0 or ended or 'process has died' in output:
                    pytest.fail(f'no {pattern!r} x{count} in the launch output '
                                f'({self.log_path}):\n{output[-6000:]}')
                self.changed.wait(min(left, 0.5))

    def stop(self):
        """Ctrl-C to ros2 launch's group (`launch_support.Launched.stop`); SIGKILL if it hangs."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
        try:
            self.process.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self.reader.join(10)


class Hardware:
    """The broadcaster's /joint_states (and the effort controller's input), taken raw."""

    def __init__(self, harness, namespace=''):
        self.node = rclpy.create_node('ros2_control_stack_reader', context=harness.context)
        self.topics = RawTopics(self.node, (
            ('joints', JointState, namespace + '/joint_states'),
            ('commands', Float64MultiArray, namespace + '/effort_controller/commands')),
            BROADCAST_QOS)
        harness.add(self.node, events=True)

    def states(self, start=0):
        return self.topics.messages('joints', start)

    def wait_until(self, predicate, timeout, what):
        """Wait until predicate(last /joint_states message) is true; fail with what."""
        deadline = time.monotonic() + timeout
        while True:
            last = self.topics.last('joints')
            if last is not None and predicate(last):
                return last
            assert time.monotonic() < deadline, f'{what} (last /joint_states: {last})'
            time.sleep(0.01)

    def wait_past(self, t_ns, timeout=20.0):
        """Wait for a /joint_states message stamped after t_ns (the controller_manager's clock)."""
        return self.wait_until(lambda m: stamp_ns(m.header.stamp) > t_ns, timeout,
                               f'no /joint_states stamped after {t_ns}')


def efforts_of(msg, joints):
    """Return the message's efforts in the order of joints (matched by name)."""
    names = list(msg.name)
    return np.array([msg.effort[names.index(j)] for j in joints])


def positions_of(msg, joints):
    names = list(msg.name)
    return np.array([msg.position[names.index(j)] for j in joints])


def sample_index(row, Q):
    """Return k with Q[k] == row within MATCH_TOL (the first), or None."""
    error = np.max(np.abs(Q - row), axis=1)
    k = int(np.argmin(error))
    return k if error[k] <= MATCH_TOL else None


def start_stack(tmp_path, name, *args, controller=None):
    """
    Bring the stack up; return (stack, harness, hardware) once the spawners are done.

    controller: with start_controller:=false, a function that starts ours (the
    controller_manager offers its services, which the spawners wait for, only once it has the
    robot description, which our controller publishes).
    """
    spawners = 2 if 'trajectory_controller:=true' in args else 1
    stack = Stack(tmp_path / f'{name}.log', *args)
    try:
        if controller is not None:
            controller()
        stack.wait_for(r'\[spawner-\d+\]: process has finished cleanly', spawners)
    except BaseException:
        stack.stop()
        raise
    harness = Harness()
    return stack, harness, Hardware(harness)


def trajectory_args():
    return f'trajectory_controller:={"true" if TRAJECTORY else "false"}'


# -- the paper arm: the stream through the effort controller, then the trajectory controller ----
@pytest.fixture(scope='class')
def paper(tmp_path_factory):
    """Bring up the paper arm, command_joints reversed (joint2, joint1) to check the order."""
    folder = tmp_path_factory.mktemp('paper_stack')
    params = folder / 'paper_reversed.yaml'
    params.write_text(PAPER_PARAMS.read_text().replace('command_joints: []',
                                                       'command_joints: [joint2, joint1]'))
    assert 'command_joints: [joint2, joint1]' in params.read_text()
    stack, harness, hardware = start_stack(folder, 'paper', f'params_file:={params}',
                                           trajectory_args())
    listener = Listener(harness)
    try:
        listener.wait_for_stream(timeout=60.0)
        hardware.wait_until(lambda m: True, 30, 'no /joint_states from the broadcaster')
        yield stack, listener, hardware
    finally:
        harness.close()
        stack.stop()


def paper_plan():
    return plan_line(paper_model(), np.array([0.0, math.pi / 2]), (0.5, 0.3, 0.0),
                     (0.5, 0.5, 0.0), 1.15)


class TestPaperArm:
    """The paper arm's stack, one for both tests (torn down before the next stack starts)."""

    @pytest.mark.timeout(240)
    def test_every_effort_of_the_stream_reaches_the_hardware(self, paper):
        """
        The paper request through the real stack: the hardware's efforts are the plan's Q.

        Every effort on the broadcaster's /joint_states from before the start to after the end is
        the hold (G = 0 for the paper arm) or a sample of the plan, bit for bit, joint by joint
        (command_joints is joint2, joint1: a swapped order would be foreign rows), in the plan's
        order. The controller planned from the broadcaster's /joint_states as its measured state
        (measured_joint_states_topic; a plan without a fresh measured state is refused).
        """
        stack, listener, hardware = paper
        before = len(hardware.states())
        response = ask_plan(listener, (0.5, 0.3), (0.5, 0.5), 1.15)
        assert response.plan.poses, listener.rejection_reasons()
        t_start = stamp_ns(response.plan.poses[0].header.stamp)
        t_end = stamp_ns(response.plan.poses[-1].header.stamp)
        hardware.wait_past(t_end + 200_000_000)
        plan = paper_plan()
        Q = plan.terms.Q
        joints = ['joint1', 'joint2']
        exact = {Q[k].tobytes(): k for k in range(len(Q) - 1, -1, -1)}   # the first k of a row
        seen = []   # (stamp ns, sample index; -1: the hold, Q = G = 0)
        for msg in hardware.states(before):
            t = stamp_ns(msg.header.stamp)
            if not t_start - 100_000_000 <= t <= t_end + 200_000_000:
                continue
            row = efforts_of(msg, joints)
            k = -1 if not row.any() else exact.get(row.tobytes())
            assert k is not None, f'foreign effort {row.tolist()} at {t} (no Q row is equal)'
            seen.append((t, k))
        moving = [k for _, k in seen if k >= 0]
        assert len(moving) > 0.25 * len(Q), (len(moving), len(seen))
        assert moving == sorted(moving), 'the hardware got the samples out of order'
        # Of pairs of broadcaster ticks 1 ms apart, the sample step (1: none lost or repeated).
        steps = [k2 - k1 for (t1, k1), (t2, k2) in zip(seen, seen[1:])
                 if k1 >= 0 and k2 >= 0 and abs(t2 - t1 - 1_000_000) < 300_000]
        counts = {step: steps.count(step) for step in sorted(set(steps))}
        print(f'\nros2_control stack, paper request: {len(set(moving))} of {len(Q)} samples seen '
              f'on /joint_states by this reader; sample step between ticks 1 ms apart: {counts}')
        # The stream's last sample and the hold after it reach the hardware and stay there.
        assert seen[-1][1] == -1

    @pytest.mark.timeout(240)
    def test_the_trajectory_controller_executes_our_trajectory(self, paper):
        """
        Switch effort_controller -> joint_trajectory_controller; our joint_trajectory_topic runs.

        The trajectory controller commands the position interfaces (GenericSystem mirrors them to
        the position states): the hardware's positions follow the plan's q to its goal.
        """
        if not TRAJECTORY:
            pytest.skip('joint_trajectory_controller is not in the workspace (ROS2_CONTROL_JTC=0)')
        stack, listener, hardware = paper
        assert listener.reset().success     # hold the measured state (the mock did not move)
        switch = subprocess.run(
            ['bash', '-c', f'. {WS}/setup.bash && exec ros2 service call '
             '/controller_manager/switch_controller controller_manager_msgs/srv/SwitchController '
             '"{activate_controllers: [joint_trajectory_controller], deactivate_controllers: '
             '[effort_controller], strictness: 2, timeout: {sec: 5}}"'],
            capture_output=True, text=True, timeout=120)
        assert 'ok=True' in switch.stdout, switch.stdout + switch.stderr
        before = len(hardware.states())
        response = ask_plan(listener, (0.5, 0.3), (0.5, 0.5), 1.15)
        assert response.plan.poses, listener.rejection_reasons()
        t_end = stamp_ns(response.plan.poses[-1].header.stamp)
        plan = paper_plan()
        joints = ['joint1', 'joint2']
        last = hardware.wait_until(
            lambda m: np.allclose(positions_of(m, joints), plan.q[-1], atol=1e-9), 30,
            'the hardware did not reach the plan goal')
        assert stamp_ns(last.header.stamp) >= t_end - 50_000_000
        # On the way: every position is on the planned path (within one sample's step).
        step = np.max(np.abs(np.diff(plan.q, axis=0)))
        for msg in hardware.states(before):
            q = positions_of(msg, joints)
            assert np.min(np.max(np.abs(plan.q - q), axis=1)) <= step + 1e-9, q


# -- a second robot: PUMA 560, 6 joints with gravity -------------------------------------------
def puma_plan(config, offset=(0.02, 0.0, -0.02), duration=0.5):
    model, q0 = config.model, config.initial_positions
    x0, R0 = tip_pose(model, q0)
    return x0, x0 + np.array(offset), plan_line(model, q0, x0, x0 + np.array(offset),
                                                duration, PlannerSettings(), R0, R0)


def lifecycle(listener, transition_id=None):
    """Call the controller's ~/change_state (transition_id), or ~/get_state: success, label."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    if transition_id is None:
        client = listener.node.create_client(GetState, '/primary_controller/get_state')
        return listener.call(client, GetState.Request(), timeout=60.0).current_state.label
    client = listener.node.create_client(ChangeState, '/primary_controller/change_state')
    return listener.call(client, ChangeState.Request(transition=Transition(id=transition_id)),
                         timeout=60.0).success


@pytest.mark.timeout(240)
def test_a_six_joint_arm_with_gravity_brought_up_step_by_step_through_the_same_launch(tmp_path):
    """
    PUMA 560, autostart:=false: configure, activate by service; the plan's Q at the hardware.

    Unconfigured, the controller_manager waits for the robot description (published at
    configure); configured, the broadcaster and the effort controller run and the planned
    state streams, but no effort command reaches the effort controller; activated, the first
    is G(q_measured) (the broadcaster's positions, the mock's initial ones), then the plan's Q.
    """
    from lifecycle_msgs.msg import Transition
    config = config_from_file(PUMA_PARAMS)
    harness = Harness()
    hardware = Hardware(harness)
    stack = Stack(tmp_path / 'puma.log', f'params_file:={PUMA_PARAMS}',
                  f'description_file:={PUMA_URDF}', 'trajectory_controller:=false',
                  'autostart:=false')
    try:
        listener = Listener(harness)
        assert lifecycle(listener) == 'unconfigured'
        assert lifecycle(listener, Transition.TRANSITION_CONFIGURE)
        stack.wait_for(r'\[spawner-\d+\]: process has finished cleanly')
        listener.wait_for_stream(timeout=60.0)
        hardware.wait_until(lambda m: True, 30, 'no /joint_states from the broadcaster')
        time.sleep(0.5)
        assert hardware.topics.messages('commands') == [], 'an effort command before activate'
        assert lifecycle(listener, Transition.TRANSITION_ACTIVATE)
        joints = list(config.model.joint_names)
        G0 = gravity_vector_G(config.model, config.initial_positions).reshape(-1)
        assert np.linalg.norm(G0) > 1.0
        hardware.wait_until(lambda m: np.allclose(efforts_of(m, joints), G0, atol=MATCH_TOL),
                            30, 'the hardware does not hold G(q0)')
        first = hardware.topics.messages('commands')[0]
        np.testing.assert_allclose(first.data, G0, rtol=0, atol=MATCH_TOL)
        x0, x1, plan = puma_plan(config)
        before = len(hardware.states())
        response = ask_plan(listener, x0, x1, 0.5)
        assert response.plan.poses, listener.rejection_reasons()
        t_start = stamp_ns(response.plan.poses[0].header.stamp)
        t_end = stamp_ns(response.plan.poses[-1].header.stamp)
        hardware.wait_past(t_end + 200_000_000)
        G1 = gravity_vector_G(config.model, plan.q[-1]).reshape(-1)
        ks = []
        for msg in hardware.states(before):
            t = stamp_ns(msg.header.stamp)
            row = efforts_of(msg, joints)
            k = sample_index(row, plan.terms.Q)
            if k is None:
                hold = (np.allclose(row, G0, atol=MATCH_TOL) and t < t_start + 2_000_000 or
                        np.allclose(row, G1, atol=MATCH_TOL) and t > t_end - 2_000_000)
                assert hold, f'foreign effort {row.tolist()} at {t}'
            else:
                ks.append(k)
        assert len(set(ks)) > 0.25 * len(plan.t) and ks == sorted(ks), ks
        assert np.allclose(efforts_of(hardware.states()[-1], joints), G1, atol=MATCH_TOL)
    finally:
        harness.close()
        stack.stop()


# -- effort_stop_command at our exit, as the real effort controller passes it on ------------------
def _overrides_file(folder, params_file, description_file=''):
    setup = block.bring_up(str(params_file), str(description_file), trajectory_controller=False)
    path = folder / 'overrides.yaml'
    path.write_text(yaml.safe_dump({'/**/primary_controller': {
        'ros__parameters': setup.controller_overrides}}))
    return path


@pytest.mark.timeout(300)
def test_effort_stop_command_at_the_hardware(tmp_path):
    """
    Our node stopped (SIGINT) mid-motion: what the hardware is left with, per stop command.

    SIGINT first brings the motion to rest (~/stop's deceleration: the log names the rest q),
    then the stream ends. The effort controller writes each message's values to the command
    interfaces and keeps writing the last one; an all-NaN message it does not write at all (as
    before any command), and GenericSystem would keep its effort state on a NaN command too.
    So nan: the last published sample's Q stays at the hardware, the stop's last, at rest:
    G(q_rest); zero: 0; hold: G(q) of the last published sample, G(q_rest) too (PUMA 560:
    gravity, so it differs from zero and from every Q of the motion).
    """
    from ros_harness import start_logged, stop_logged
    config = config_from_file(PUMA_PARAMS)
    model = config.model
    joints = list(model.joint_names)
    overrides = _overrides_file(tmp_path, PUMA_PARAMS)
    running = {}

    def start(stop):
        running[stop] = start_logged(tmp_path, f'controller_{stop}', 'controller_node',
                                     '--ros-args', '--params-file', str(PUMA_PARAMS),
                                     '--params-file', str(overrides),
                                     '-p', f'effort_stop_command:={stop}')
    try:
        stack, harness, hardware = start_stack(
            tmp_path, 'puma_no_controller', f'params_file:={PUMA_PARAMS}',
            'trajectory_controller:=false', 'start_controller:=false',
            controller=lambda: start('nan'))
    except BaseException:
        stop_logged(*running['nan'])
        raise
    try:
        for stop in ('nan', 'zero', 'hold'):
            if stop not in running:
                start(stop)
            proc, log = running[stop]
            try:
                listener = Listener(harness)
                listener.wait_for_stream(timeout=60.0)
                x0, x1, motion = puma_plan(config, (0.1, 0.1, -0.1), 1.0)
                Q = motion.terms.Q
                mid = len(Q) // 3
                # This controller's hold of q0 has replaced what the last run left there.
                hardware.wait_until(
                    lambda m: np.allclose(efforts_of(m, joints), motion.terms.gravity[0],
                                          atol=MATCH_TOL), 60, 'the hardware does not hold G(q0)')
                # A scheduled start: the plan is answered before it (a start-now plan answered
                # late on a loaded machine is skipped up to its end). The answer is awaited
                # while the hardware is watched: the stop comes mid-motion.
                request = build_request(x0, x1, 1.0,
                                        start_ns=time.time_ns() + int(START_AHEAD_S * 1e9))
                answer = []
                asking = threading.Thread(target=lambda: answer.append(listener.call(
                    listener.plan_client, request, timeout=PLAN_TIMEOUT)), daemon=True)
                asking.start()
                hardware.wait_until(
                    lambda m: (sample_index(efforts_of(m, joints), Q[:-100]) or 0) > mid,
                    START_AHEAD_S + PLAN_TIMEOUT, 'the motion did not reach the hardware')
            finally:
                code = stop_logged(proc, log)
            asking.join(PLAN_TIMEOUT)
            assert answer and answer[0].plan.poses, listener.rejection_reasons()
            assert code == 0, (tmp_path / f'controller_{stop}.log').read_text()[-3000:]
            if stop == 'zero':
                hardware.wait_until(lambda m: not efforts_of(m, joints).any(), 10,
                                    'effort_stop_command zero: the hardware is not at 0')
            elif stop == 'hold':
                hardware.wait_until(lambda m: sample_index(efforts_of(m, joints), Q) is None,
                                    10, 'effort_stop_command hold: the hardware kept a Q row')
            last = efforts_of(hardware.wait_past(time.time_ns() + 50_000_000), joints)
            text = (tmp_path / f'controller_{stop}.log').read_text()
            found = re.search(r'stopping mid-motion: stopping from .* at q = \(([^)]*)\)', text)
            assert found, text[-3000:]
            q_rest = np.array([float(v) for v in found.group(1).split(',')])
            G_rest = holding_torque(model, q_rest)
            if stop == 'zero':
                assert not last.any(), last
            else:        # nan left the stop's last Q in place; hold sent G of that sample
                assert sample_index(last, Q) is None, last
                # q_rest as the log line gives it (6 digits): G of it within 1e-3 N m.
                np.testing.assert_allclose(last, G_rest, rtol=0, atol=1e-3)
                if stop == 'nan':
                    sent = hardware.topics.last('commands')
                    assert sent is not None and all(math.isnan(v) for v in sent.data), sent
            print(f'\neffort_stop_command {stop}: the hardware holds {last.round(4).tolist()}')
    finally:
        harness.close()
        stack.stop()
