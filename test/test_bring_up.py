# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller in a real ROS 2 bring-up: names, the measured state, JTC, parameters, stopping.

Through the node as a user meets it (in-process on a Harness, or as the controller_node
process): defaults that collide with nothing a ros2_control bring-up owns; a measured state
with a deliberate offset refused, then re-synced by ~/reset; the trajectory's point fields for
joint_trajectory_controller; the effort stream's last command on SIGINT; the installed params
files in a namespace; a `ros2 param dump` that loads back; use_sim_time refused at run time too;
Ctrl-C at any moment of start-up.
"""
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.parameter import parameter_value_to_python, Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ros_harness import BIN, Harness, Listener, wait_for
from primary_controller.paths import config_file
from primary_controller.ros.controller_node import PrimaryController

START, GOAL = (0.5, 0.3), (0.5, 0.5)
Q0 = [0.0, 1.5707963267948966]


def make_node(harness, ns, **parameters):
    """Return a controller in namespace /ns with parameter overrides, spinning on harness."""
    overrides = [Parameter(k, value=v) for k, v in parameters.items()]
    return harness.add(PrimaryController(context=harness.context, namespace=ns,
                                         parameter_overrides=overrides))


def wait_future(future, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not future.done():
        assert time.monotonic() < deadline, 'no answer'
        time.sleep(0.01)
    return future.result()


# ------------------------------------------------------------------------------ the names
def test_the_planned_state_and_the_urdf_are_the_nodes_own_not_the_bring_ups():
    """/joint_states (joint_state_broadcaster) and /robot_description (controller_manager)."""
    harness = Harness()
    try:
        make_node(harness, 'names')
        probe = harness.add(rclpy.create_node('names_probe', context=harness.context),
                            events=True)
        wanted = {'/names/primary_controller/joint_states',
                  '/names/primary_controller/robot_description'}
        wait_for(lambda: wanted <= {n for n, _ in probe.get_topic_names_and_types()}, 20.0,
                 'the controller topics')
        topics = {n for n, _ in probe.get_topic_names_and_types()}
        assert not {'/names/joint_states', '/names/robot_description', '/joint_states',
                    '/robot_description'} & topics, topics
    finally:
        harness.close()


# ------------------------------------------------------------------------------ measured state
class JointStateBroadcaster:
    """Publishes a measured state as joint_state_broadcaster does: other joints, any order."""

    def __init__(self, harness, topic):
        self.node = harness.add(rclpy.create_node('fake_jsb', context=harness.context),
                                events=True)
        self.pub = self.node.create_publisher(JointState, topic, 10)
        self.q = None
        self.node.create_timer(0.02, self._publish)

    def _publish(self):
        if self.q is not None:
            msg = JointState(name=['gripper', 'joint2', 'joint1'],
                             position=[0.04, float(self.q[1]), float(self.q[0])])
            msg.header.stamp = self.node.get_clock().now().to_msg()
            self.pub.publish(msg)


def test_a_measured_state_off_the_hold_is_refused_with_the_distance_and_reset_resyncs():
    """The robot is 0.01 rad away from where the stream holds it: no jump, ~/reset, plan."""
    harness = Harness()
    try:
        node = make_node(harness, 'measured', measured_joint_states_topic='/measured/js')
        listener = Listener(harness, '/measured')
        listener.wait_for_stream()
        jsb = JointStateBroadcaster(harness, '/measured/js')
        before = len(listener.rejection_reasons())
        assert list(listener.plan(START, GOAL, 0.3).plan.poses) == []
        assert listener.wait_reason(before).startswith('inactive: no measured state on '
                                                       '/measured/js held yet')
        jsb.q = np.array(Q0)                 # the first measured state is held: active
        wait_for(lambda: node.session.active, 5.0, 'not active on the first measured state')
        measured = np.array(Q0) + [0.01, 0.0]  # then the robot is off the hold
        jsb.q = measured
        wait_for(lambda: node.measured.q is not None and node.measured.q[0] == measured[0], 5.0,
                 'no measured state taken')
        before = len(listener.rejection_reasons())
        assert list(listener.plan(START, GOAL, 0.3).plan.poses) == []
        reason = listener.wait_reason(before)
        assert reason.startswith('the robot is not where the stream holds it: tip '), reason
        assert 'joints up to 0.01 rad (m)' in reason and 'call ~/reset' in reason, reason
        answer = listener.reset()
        assert answer.success and 'the state measured on /measured/js' in answer.message
        first = listener.count()
        wait_for(lambda: listener.count() > first + 5, 5.0, 'stream after the reset')
        held = listener.joint_states(listener.count() - 1)[0]
        np.testing.assert_allclose(held.position, measured, atol=1e-12)
        # Now the request must start where the robot is (start_tolerance on the tip).
        from primary_controller.core.planner import tip_pose
        x, _ = tip_pose(node.model, measured)
        first = listener.count()
        assert len(listener.plan(tuple(x[:2]), GOAL, 0.3).plan.poses) == 301
        wait_for(lambda: listener.count() > first + 400, 10.0, 'the motion streamed')
        moved = [m for m in listener.joint_states(first) if m.velocity[0] != 0.0]
        jumps = np.abs(np.diff([m.position for m in listener.joint_states(first)], axis=0))
        assert moved and jumps.max() < 0.01, jumps.max()     # no jump at the start
        jsb.q = None
        time.sleep(0.6)                                        # older than the 0.5 s bound
        before = len(listener.rejection_reasons())
        assert list(listener.plan(GOAL, START, 0.3).plan.poses) == []
        assert 'is 0.' in listener.wait_reason(before) and 'measured_state_max_age_s' in \
            listener.rejection_reasons()[-1]
    finally:
        harness.close()


# ------------------------------------------------------------------------------ JTC
@pytest.mark.parametrize('fields', [None, ['positions', 'effort']])
def test_the_trajectory_carries_the_fields_a_jtc_accepts_and_reaches_a_late_reader(fields):
    """Default: no effort (a position JTC refuses it); TL: a reader that matches later gets it."""
    harness = Harness()
    try:
        extra = {} if fields is None else {'joint_trajectory_fields': fields}
        make_node(harness, 'jtc', joint_trajectory_topic='/jtc/jtc/joint_trajectory', **extra)
        listener = Listener(harness, '/jtc')
        listener.wait_for_stream()
        assert len(listener.plan(START, GOAL, 0.3).plan.poses) == 301
        got = []
        late = harness.add(rclpy.create_node('late_reader', context=harness.context),
                           events=True)
        late.create_subscription(JointTrajectory, '/jtc/jtc/joint_trajectory', got.append,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        wait_for(lambda: got, 10.0, 'the trajectory, for a reader that matched after it')
        (msg,) = got
        assert len(msg.points) == 301 and list(msg.points[0].positions) == Q0
        assert msg.points[-1].time_from_start.nanosec == 300_000_000
        if fields is None:
            assert all(len(p.velocities) == 2 and len(p.accelerations) == 2 and not p.effort
                       for p in msg.points)
        else:
            assert all(not p.velocities and not p.accelerations and len(p.effort) == 2
                       for p in msg.points)
    finally:
        harness.close()


def test_a_trajectory_without_positions_is_refused_at_start(capfd):
    from primary_controller.ros import controller_node
    code = controller_node.main(['controller_node', '--ros-args', '-r', '__ns:=/nopos', '-p',
                                 'joint_trajectory_fields:=[velocities, effort]'])
    err = capfd.readouterr().err
    assert code == 2 and 'positions are required' in err and 'Traceback' not in err, err


# ------------------------------------------------------------------------------ stopping
@pytest.mark.parametrize('stop_command', ['hold', 'nan'])
def test_sigint_sends_the_last_effort_command_the_parameter_says(stop_command, tmp_path):
    """The paper arm with gravity along -y (its plane): hold = G(q) of the last sample."""
    ns = f'stop_{stop_command}'
    harness = Harness()
    got = []
    probe = harness.add(rclpy.create_node('stop_probe', context=harness.context), events=True)
    probe.create_subscription(Float64MultiArray, f'/{ns}/effort_controller/commands',
                              got.append, QoSProfile(depth=5000,
                                                     reliability=ReliabilityPolicy.RELIABLE))
    proc = subprocess.Popen(
        [str(BIN / 'controller_node'), '--ros-args', '-r', f'__ns:=/{ns}',
         '-p', 'effort_command_topic:=effort_controller/commands',
         '-p', f'effort_stop_command:={stop_command}', '-p', 'gravity:=[0.0, -9.81, 0.0]'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        wait_for(lambda: len(got) > 200 or proc.poll() is not None, 30.0, 'the effort stream')
        assert len(got) > 200, proc.communicate(timeout=20)[0]
        count = len(got)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        wait_for(lambda: len(got) > count, 5.0, 'the last command')
        time.sleep(0.3)
        last, before = got[-1].data, got[-2].data
        hold = np.array(before)         # the stream held q0: G(q0) on every tick
        assert np.abs(hold).max() > 1.0
        if stop_command == 'hold':
            np.testing.assert_allclose(last, hold, rtol=0, atol=1e-12)
        else:
            assert np.isnan(last).all()
        assert 'stream stopped: last command on' in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        harness.close()


# ------------------------------------------------------------------------------ namespaces
def test_the_installed_params_files_apply_in_any_namespace():
    harness = Harness(['--ros-args', '--params-file', str(config_file('puma560.yaml'))])
    try:
        node = make_node(harness, 'left')
        assert node.model.n == 6 and node.model.name == 'puma560'
    finally:
        harness.close()


def test_a_params_file_whose_sections_match_no_node_is_named(tmp_path):
    """`primary_controller:` for a node in /stray: rcl ignores it; the node says so."""
    path = tmp_path / 'stray.yaml'
    path.write_text(yaml.safe_dump({'primary_controller': {'ros__parameters': {
        'rate_hz': 500.0}}}))
    proc = subprocess.Popen([str(BIN / 'controller_node'), '--ros-args', '-r', '__ns:=/stray',
                             '--params-file', str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if 'no section applies' in line or not line:
                break
        proc.send_signal(signal.SIGINT)
        out = ''.join(lines) + proc.communicate(timeout=20)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    warn = [line for line in out.splitlines() if 'no section applies' in line]
    assert len(warn) == 1 and '[WARN]' in warn[0], out
    assert f'params file {path}: no section applies to this node (/stray/primary_controller)' \
        in warn[0] and 'its sections are primary_controller' in warn[0] \
        and 'write /**/primary_controller:' in warn[0], warn[0]
    assert '1000 Hz' in out       # the file was ignored: the node said it before running


# ------------------------------------------------------------------------------ parameters
def dump(node_name, context):
    """Return the YAML `ros2 param dump NODE` prints (ros2param 0.32's algorithm, in-process)."""
    client_node = rclpy.create_node('dumper', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(client_node)
    try:
        client = AsyncParameterClient(client_node, node_name)
        assert client.wait_for_services(10.0)
        future = client.list_parameters()
        executor.spin_until_future_complete(future, 10.0)
        names = sorted(future.result().result.names)
        future = client.get_parameters(names)
        executor.spin_until_future_complete(future, 10.0)
        values = future.result().values
    finally:
        executor.shutdown()
        client_node.destroy_node()
    out = {}
    for name, value in zip(names, values):
        section = out
        *parents, leaf = name.split('.')
        for part in parents:
            section = section.setdefault(part, {})
        section[leaf] = parameter_value_to_python(value)
    return yaml.dump({node_name: {'ros__parameters': out}}, default_flow_style=False)


def test_a_param_dump_loads_back_as_the_same_node(tmp_path):
    """Empty lists typed (string array, not 'not set'), dumped as [] and read back as []."""
    harness = Harness()
    try:
        node = make_node(harness, 'dumped', **{'payload.mass': 0.25,
                                               'command_joints': ['joint2', 'joint1']})
        described = node.describe_parameters(['xacro_arguments', 'cpu_affinity', 'gravity'])
        assert [d.type for d in described] == [9, 7, 8]   # string, integer, double arrays
        text = dump('/dumped/primary_controller', harness.context)
        first = {p: node.get_parameter(p).value for p in node._parameters}
    finally:
        harness.close()
    assert 'xacro_arguments: []' in text and 'null' not in text, text
    path = tmp_path / 'dump.yaml'
    path.write_text(text)
    harness = Harness(['--ros-args', '--params-file', str(path)])
    try:
        node = make_node(harness, 'dumped')
        second = {p: node.get_parameter(p).value for p in node._parameters}
    finally:
        harness.close()
    assert second == first
    assert second['payload.mass'] == 0.25 and second['command_joints'] == ['joint2', 'joint1']


def test_use_sim_time_is_refused_at_run_time_too_and_the_node_goes_on():
    harness = Harness()
    try:
        node = make_node(harness, 'simtime')
        listener = Listener(harness, '/simtime')
        listener.wait_for_stream()
        (result,) = node.set_parameters([Parameter('use_sim_time', value=True)])
        assert not result.successful and result.reason.startswith('use_sim_time=true: not '
                                                                  'supported'), result.reason
        assert node.get_parameter('use_sim_time').value is False
        (result,) = node.set_parameters([Parameter('payload.mass', value=-1.0)])
        assert not result.successful and 'payload.mass' in result.reason
        assert len(listener.plan(START, GOAL, 0.3).plan.poses) == 301
    finally:
        harness.close()


# ------------------------------------------------------------------------------ payload
def test_a_payload_set_at_run_time_streams_the_paper_torques_of_the_heavier_load():
    """ros2 param set payload.mass 1.0 -> the next plan's Q is eq. (20)-(24) with m_s 1.5 kg."""
    import dataclasses
    from primary_controller.core import paper_2dof as paper
    harness = Harness()
    try:
        node = make_node(harness, 'payload')
        listener = Listener(harness, '/payload')
        listener.wait_for_stream()
        got = []
        probe = harness.add(rclpy.create_node('params_probe', context=harness.context),
                            events=True)
        from std_msgs.msg import String
        probe.create_subscription(String, '/payload/primary_controller/model_parameters',
                                  got.append, QoSProfile(
                                      depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                      durability=DurabilityPolicy.TRANSIENT_LOCAL))
        wait_for(lambda: got, 10.0, 'model parameters')
        assert 'payload' not in yaml.safe_load(got[-1].data)
        (result,) = node.set_parameters([Parameter('payload.mass', value=1.0)])
        assert result.successful, result.reason
        first = listener.count()
        response = listener.plan(START, GOAL, 1.15)
        t0, t1 = (p.header.stamp.sec * 10 ** 9 + p.header.stamp.nanosec
                  for p in (response.plan.poses[0], response.plan.poses[-1]))

        def stamps():
            return [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                    for m in listener.joint_states(first)]
        wait_for(lambda: stamps() and stamps()[-1] >= t1, 10.0, 'the motion streamed')
        run = [m for m, t in zip(listener.joint_states(first), stamps()) if t0 <= t <= t1]
        Q = np.array([m.effort for m in run[:1151]])
        *_, expected = paper.paper_case(arm=dataclasses.replace(paper.PAPER, m_s=1.5))
        np.testing.assert_allclose(Q, expected, rtol=0, atol=1e-9)
        *_, lighter = paper.paper_case()
        assert np.abs(Q - lighter).max() > 0.1            # the payload made a difference
        wait_for(lambda: 'payload' in yaml.safe_load(got[-1].data), 5.0, 'republished')
        assert yaml.safe_load(got[-1].data)['payload']['mass'] == 1.0
    finally:
        harness.close()


# ------------------------------------------------------------------------------ Ctrl-C
def package_code_runs(pid):
    """Return True once the interpreter has started and imports the package (numpy mapped)."""
    try:
        with open(f'/proc/{pid}/maps') as f:
            return 'numpy' in f.read()
    except OSError:
        return True


@pytest.mark.parametrize('after_s', [0.0, 0.05, 0.15, 0.3, 0.6, 1.0, 1.6])
def test_ctrl_c_at_any_moment_of_start_up_exits_0_without_a_traceback(after_s):
    """
    SIGINT at any moment from the package's first import on (numpy mapped): exit 0.

    Through rclpy, the model, the stream process and the warm-up, no traceback. Before that the
    interpreter itself initialises (~20-40 ms, more under load): a SIGINT there is Python's own
    fatal error, before any code of the package runs (README).
    """
    proc = subprocess.Popen([str(BIN / 'controller_node'), '--ros-args', '-r',
                             f'__ns:=/ctrlc{int(after_s * 100)}'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        wait_for(lambda: package_code_runs(proc.pid), 20.0, 'the interpreter did not start')
        time.sleep(after_s)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and 'Traceback' not in out, f'exit {proc.returncode}:\n{out}'


if __name__ == '__main__':
    sys.exit(pytest.main([__file__]))
