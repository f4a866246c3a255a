# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The plant node over DDS: the real controller drives it, fake streams pin its data path.

End to end: `controller_node` and `plant_node` (installed executables, subprocesses), the
paper request; the simulated tip follows the planned line within issue 14's 0.05 mm and every
planned stamp has its plant sample. In-process: a fake controller (latched robot_description
and ~/model_parameters, then a JointState or Float64MultiArray stream) whose outputs must be
exactly what `sim.simulate` computes offline. Start-up failures: one line, exit code 2. The
parameters' checks and the restart rule without DDS: test_plant_config.py.
"""
import threading
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import Harness, Listener, stamp_ns, start_process, STREAM_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from chains import paper_urdf
from primary_controller.core.planner import plan_line
from primary_controller.core.urdf import load_chain
from primary_controller.review.demo_run import interrupt
from primary_controller.review.tracking import tracking
from primary_controller.ros.messages import RawTopics
from primary_controller.ros import plant_node
from primary_controller.recording.model_parameters import model_parameters_yaml
from primary_controller.sim.plant import build_plant
from primary_controller.sim.simulate import simulate
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES

MOTORS = [1.8e-2, 4.7605e-2]
Q0 = [0.0, 1.5707963267948966]
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Outputs(RawTopics):
    """Raw subscriptions to /plant/joint_states and /plant/tip_pose (and the plan stream)."""

    def __init__(self, harness):
        self.node = rclpy.create_node('plant_test_outputs', context=harness.context)
        super().__init__(self.node, (('joints', JointState, '/plant/joint_states'),
                                     ('tip', PoseStamped, '/plant/tip_pose'),
                                     ('plan_js', JointState, JOINT_STATES)), STREAM_QOS)
        harness.add(self.node, events=True)

    def wait(self, key, count, timeout=30.0, after_ns=None):
        deadline = time.monotonic() + timeout
        while True:
            if after_ns is None and self.count(key) >= count:
                return
            if after_ns is not None and self.count(key):
                if stamp_ns(self.last(key).header.stamp) >= after_ns:
                    return
            assert time.monotonic() < deadline, f'no {key} output ({self.count(key)} so far)'
            time.sleep(0.02)


def _wait(condition, what, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


@pytest.mark.slow
def test_controller_drives_the_plant_along_the_paper_line():
    """
    The real controller_node and plant_node, the paper request: open loop within 0.05 mm.

    Every planned stamp has one plant sample, stamped as the controller's, with the
    controller's effort applied; the tip pose is in base_link.
    """
    controller = start_process('controller_node')
    plant = start_process('plant_node')
    harness = Harness()
    try:
        outputs = Outputs(harness)
        listener = Listener(harness)
        for key in ('tip', 'joints', 'plan_js'):      # every subscription matched
            outputs.wait(key, 50, timeout=60.0)
        paths = []
        listener.node.create_subscription(
            Path, '/primary_controller/planned_path', paths.append,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        response = listener.plan((0.5, 0.3), (0.5, 0.5), 1.15)
        poses = response.plan.poses
        assert len(poses) == 1151
        t_ns = np.array([stamp_ns(p.header.stamp) for p in poses], dtype=np.int64)
        for key in ('tip', 'joints', 'plan_js'):
            outputs.wait(key, 0, timeout=30.0, after_ns=t_ns[-1])
        _wait(lambda: paths, 'no planned_path')
    finally:
        harness.close()
        codes = [interrupt(proc) for proc in (plant, controller)]
    assert codes == [(0, False), (0, False)], (codes, plant.stderr.read()[-2000:])
    x = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in poses])
    np.testing.assert_array_equal(
        t_ns, [stamp_ns(p.header.stamp) for p in paths[-1].poses])      # same plan
    lo, hi = t_ns[0], t_ns[-1]

    def within(msgs):
        return [m for m in msgs if lo <= stamp_ns(m.header.stamp) <= hi]

    joints, tips, planned = (within(outputs.messages(k)) for k in ('joints', 'tip', 'plan_js'))
    plant_t = np.array([stamp_ns(m.header.stamp) for m in joints], dtype=np.int64)
    np.testing.assert_array_equal(plant_t, t_ns)                         # each once, in order
    np.testing.assert_array_equal([stamp_ns(m.header.stamp) for m in tips], t_ns)
    assert {m.header.frame_id for m in tips} == {'base_link'}
    assert list(joints[0].name) == ['joint1', 'joint2']
    np.testing.assert_array_equal([m.effort for m in joints], [m.effort for m in planned])
    report = tracking(t_ns, x, np.array([m.position for m in planned]), plant_t,
                      np.array([m.position for m in joints]),
                      np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                                for m in tips]), ('joint1', 'joint2'))
    assert report.missing_samples == 0
    assert report.max_line_deviation <= 0.05e-3, report.max_line_deviation
    assert report.max_tip_error < 0.01e-3 and np.all(report.max_joint_error < 1e-5)


class FakeController:
    """Latched robot_description and ~/model_parameters of the paper arm, and a stream."""

    def __init__(self, harness, stream_type, topic, depth=5000):
        self.node = rclpy.create_node('fake_controller', namespace='/', context=harness.context)
        self.pub_description = self.node.create_publisher(String, DESCRIPTION, LATCHED)
        self.pub_params = self.node.create_publisher(
            String, '/primary_controller/model_parameters', LATCHED)
        self.pub_stream = self.node.create_publisher(
            stream_type, topic, QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
        harness.add(self.node, events=True)
        model = load_chain(paper_urdf(), 'base_link', 'payload', MOTORS)
        self.pub_description.publish(String(data=paper_urdf()))
        self.pub_params.publish(String(data=model_parameters_yaml(model, 1000.0)))
        self.model = model


def _paper_plan(model):
    return plan_line(model, np.array(Q0), [0.5, 0.3, 0.0], [0.5, 0.5, 0.0], 0.3)


def test_joint_state_stream_with_pd_on_another_plant_is_what_simulate_computes(tmp_path):
    """
    A plant whose payload is doubled (its own robot_description_file), PD around the plan.

    Every output equals the offline simulation of the same samples: the node adds nothing
    but messages.
    """
    heavy = paper_urdf().replace('<mass value="0.5"/>', '<mass value="1.0"/>')
    path = tmp_path / 'heavy.urdf'
    path.write_text(heavy)
    harness = Harness()
    try:
        fake = FakeController(harness, JointState, '/primary_controller/joint_states')
        node = harness.add(plant_node.PlantNode(context=harness.context, parameter_overrides=[
            Parameter('robot_description_file', value=str(path)),
            Parameter('kp', value=[300.0, 200.0]), Parameter('kd', value=[30.0, 20.0])]))
        outputs = Outputs(harness)
        _wait(lambda: node.plant is not None and node.effort_type is not None,
              'the plant was not built')
        assert node.plant.chain.masses[1] == pytest.approx(1.15 + 1.0)   # link2 + payload
        _wait(lambda: fake.pub_stream.get_subscription_count() >= 2, 'no stream subscriber')
        plan = _paper_plan(fake.model)
        t_ns = 1_800_000_000_000_000_000 + np.round(plan.t * 1e9).astype(np.int64)
        for k in range(len(t_ns)):
            msg = JointState(name=['joint2', 'joint1'], position=plan.q[k, ::-1].tolist(),
                             velocity=plan.dq[k, ::-1].tolist(),
                             effort=plan.terms.Q[k, ::-1].tolist())
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns[k]), 10 ** 9)
            fake.pub_stream.publish(msg)
        outputs.wait('joints', len(t_ns))
        outputs.wait('tip', len(t_ns))
    finally:
        harness.close()
    joints = outputs.messages('joints')
    offline = simulate(build_plant(heavy, 'base_link', 'payload', MOTORS), t_ns, plan.terms.Q,
                       plan.q[0], plan.dq[0], kp=[300.0, 200.0], kd=[30.0, 20.0],
                       q_ref=plan.q, dq_ref=plan.dq)
    np.testing.assert_array_equal([stamp_ns(m.header.stamp) for m in joints], t_ns)
    np.testing.assert_allclose([m.position for m in joints], offline.q, rtol=0, atol=1e-13)
    np.testing.assert_allclose([m.velocity for m in joints], offline.dq, rtol=0, atol=1e-12)
    np.testing.assert_allclose([m.effort for m in joints], offline.effort, rtol=0, atol=1e-10)
    tips = outputs.messages('tip')
    np.testing.assert_allclose([[m.pose.position.x, m.pose.position.y] for m in tips],
                               offline.tip_x[:, :2], rtol=0, atol=1e-13)
    assert not np.allclose(offline.effort, plan.terms.Q)      # the PD acted


def test_float_array_stream_is_timed_by_the_rate_and_mapped_by_command_joints():
    """
    Float64MultiArray Q in command_joints order, no stamps: sample k at t_0 + k / rate_hz.

    The type is detected from the publisher (effort_topic_type auto).
    """
    harness = Harness()
    try:
        fake = FakeController(harness, Float64MultiArray, '/fake/commands')
        node = harness.add(plant_node.PlantNode(context=harness.context, parameter_overrides=[
            Parameter('effort_topic', value='/fake/commands'),
            Parameter('command_joints', value=['joint2', 'joint1']),
            Parameter('initial_positions', value=Q0)]))
        outputs = Outputs(harness)
        _wait(lambda: node.plant is not None and node.effort_type is not None,
              'the plant was not built or the stream type not detected')
        assert node.effort_type == 'std_msgs/msg/Float64MultiArray'
        _wait(lambda: fake.pub_stream.get_subscription_count() >= 1, 'no stream subscriber')
        plan = _paper_plan(fake.model)
        for Q in plan.terms.Q:
            fake.pub_stream.publish(Float64MultiArray(data=Q[::-1].tolist()))
        outputs.wait('joints', len(plan.t))
    finally:
        harness.close()
    joints = outputs.messages('joints')
    stamps = np.array([stamp_ns(m.header.stamp) for m in joints])
    np.testing.assert_array_equal(np.diff(stamps), np.full(len(stamps) - 1, 1_000_000))
    offline = simulate(build_plant(paper_urdf(), 'base_link', 'payload', MOTORS),
                       np.arange(len(plan.t)) * 1_000_000, plan.terms.Q, Q0)
    np.testing.assert_allclose([m.position for m in joints], offline.q, rtol=0, atol=1e-13)
    # Open loop from the planned start at rest: the plan is followed.
    np.testing.assert_allclose(offline.q, plan.q, atol=1e-4)


def test_a_urdf_mujoco_cannot_compile_ends_the_node_with_one_line(tmp_path):
    bad = tmp_path / 'bad.urdf'
    bad.write_text(paper_urdf().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1e-11"/>', 1))
    proc = start_process('plant_node', '--ros-args', '-p', f'robot_description_file:={bad}',
                         '-p', 'base_link:=base_link', '-p', 'tip_link:=payload')
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert 'MuJoCo cannot compile the robot description: axis too small' in lines[0], err


def test_a_urdf_from_the_topic_that_mujoco_refuses_ends_the_node_with_one_line():
    harness = Harness()
    proc = None
    try:
        node = rclpy.create_node('fake_controller', context=harness.context)
        description = node.create_publisher(String, DESCRIPTION, LATCHED)
        params = node.create_publisher(String, '/primary_controller/model_parameters', LATCHED)
        harness.add(node, events=True)
        urdf = paper_urdf().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1e-11"/>', 1)
        model = load_chain(urdf, 'base_link', 'payload', MOTORS)    # the controller takes it
        description.publish(String(data=urdf))
        params.publish(String(data=model_parameters_yaml(model, 1000.0)))
        proc = start_process('plant_node')
        out, err = proc.communicate(timeout=60)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        harness.close()
    assert proc.returncode == 2, (out, err)
    errors = [line for line in err.splitlines() if 'cannot' in line or 'Traceback' in line]
    assert len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], err
    assert 'MuJoCo cannot compile the robot description: axis too small' in errors[0], err


@pytest.mark.parametrize('args, expected', [
    (['-p', 'hold:=cubic'], "parameter hold='cubic': expected one of linear, zero"),
    (['-p', 'substeps:=0'], 'parameter substeps=0: expected a value in [1, 1000]'),
    (['-p', 'robot_description_file:=/no/such.urdf'],
     "parameter robot_description_file: '/no/such.urdf': cannot read"),
])
def test_bad_parameters_end_the_node_with_one_line(args, expected):
    proc = start_process('plant_node', '--ros-args', *args)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert expected in lines[0], err


def test_a_publisher_offering_incompatible_qos_gives_one_warning_naming_the_topic():
    """
    A BEST_EFFORT torque stream, the plant's subscription RELIABLE: one WARN naming the topic.

    The effort subscription sits in a TakenGroup, which no executor runs: its incompatible-QoS
    event is seen only because the take thread polls its event handlers (before it was not:
    the warning never came).
    """
    topic = '/qos_test/joint_states'
    harness = Harness()
    proc, lines = None, []
    try:
        node = rclpy.create_node('best_effort_stream', context=harness.context)
        node.create_publisher(   # its own side of the mismatch is not what is tested: silent
            JointState, topic, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        harness.add(node, events=True)
        proc = start_process('plant_node', '--ros-args', '-p', f'effort_topic:={topic}',
                             '-p', 'effort_topic_type:=sensor_msgs/msg/JointState')
        reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
        reader.start()
        _wait(lambda: any('incompatible QoS' in line for line in lines),
              'no incompatible-QoS warning', timeout=20.0)
        time.sleep(2.5)          # polled every second: still one line
    finally:
        if proc is not None:
            code, killed = interrupt(proc)
            reader.join(5.0)
        harness.close()
    assert (code, killed) == (0, False), ''.join(lines)
    (warning,) = [line for line in lines if 'incompatible QoS' in line]
    assert warning.startswith('[WARN]') and f"topic '{topic}'" in warning, warning
    assert '[plant]' in warning and 'RELIABILITY' in warning, warning


@pytest.mark.slow
def test_a_plant_that_falls_behind_the_stream_says_so_once_and_when_it_caught_up(tmp_path):
    """
    The real plant_node, frozen 0.5 s (SIGSTOP) while the controller streams its hold at 1 kHz.

    The samples then waited >= 0.5 s since they were sent: one WARN, and one INFO once it caught
    up (the longest wait >= 0.45 s). The freeze's episode is judged alone: a loaded machine can
    delay the plant at its start too (once in a fresh-clone run: 0.22 s), so the freeze waits
    until any such episode is over and the log is read from there.
    """
    import signal
    from ros_harness import start_logged, stop_logged
    controller = start_logged(tmp_path, 'controller', 'controller_node')
    plant = start_logged(tmp_path, 'plant', 'plant_node')
    log = tmp_path / 'plant.log'
    try:
        _wait(lambda: 'torque stream: ' in log.read_text(), 'no torque stream', 60.0)
        time.sleep(1.0)
        _wait(lambda: log.read_text().count('fell behind') == log.read_text().count('caught up'),
              'the plant did not catch up before the freeze', 20.0)
        start = len(log.read_text())
        plant[0].send_signal(signal.SIGSTOP)
        time.sleep(0.5)
        plant[0].send_signal(signal.SIGCONT)
        _wait(lambda: 'the plant caught up' in log.read_text(), 'no "caught up"', 20.0)
    finally:
        codes = stop_logged(*plant), stop_logged(*controller)
    assert codes == (0, 0), log.read_text()
    text = log.read_text()[start:]
    (behind,) = [line for line in text.splitlines() if 'fell behind' in line]
    assert '[WARN]' in behind and 'the plant fell behind: samples waited 0.' in behind, behind
    (caught,) = [line for line in text.splitlines() if 'caught up' in line]
    longest = float(caught.split('the longest wait was ')[1].split(' s')[0])
    assert '[INFO]' in caught and longest >= 0.45, caught
