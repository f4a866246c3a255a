# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The node on a real robot file.

The Panda of example-robot-data as shipped, its hand and fingers locked and folded, limits
overridden by a MoveIt-shaped file, and the xacro path.

In-process (a plan streamed and compared with Pinocchio) and as subprocesses of the installed
`controller_node` (the start-up log line, and every bad input as one line with exit code 2).
"""
import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import Harness, Listener, start_process
from std_msgs.msg import String

from robot_catalogue import DATA, pinocchio_reference, robots_directory
from primary_controller.ros import controller_node
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.core.planner import tip_pose

PANDA = robots_directory() / 'panda_description/urdf/panda.urdf'
Q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
PANDA_PARAMETERS = {
    'robot_description_file': str(PANDA), 'base_link': 'panda_link0',
    'tip_link': 'panda_link8', 'motor_inertias': [0.0] * 7, 'gravity': [0.0, 0.0, -9.81],
    'initial_positions': Q0, 'joint_limits_file': str(DATA / 'panda_joint_limits.yaml'),
    'locked_joint_positions.panda_finger_joint1': 0.03,
}


def _params_file(tmp_path, values, node='primary_controller'):
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': values}}))
    return path


def _nested_params(values):
    """
    Return the ros__parameters mapping with the dotted names as nested maps.

    As a user writes them: locked_joint_positions, then panda_finger_joint1: 0.03 under it.
    """
    out = {}
    for key, value in values.items():
        *path, leaf = key.split('.')
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


@pytest.fixture(scope='module')
def panda_node(tmp_path_factory):
    """Start the controller from a params file for the Panda (nested maps, as users write)."""
    params = tmp_path_factory.mktemp('panda') / 'panda.yaml'
    params.write_text(yaml.safe_dump({'/panda/primary_controller': {
        'ros__parameters': _nested_params(PANDA_PARAMETERS)}}))
    assert 'locked_joint_positions:\n      panda_finger_joint1: 0.03' in params.read_text()
    harness = Harness()
    node = harness.add(PrimaryController(
        context=harness.context, namespace='panda',
        cli_args=['--ros-args', '--params-file', str(params)]))
    listener = Listener(harness, ns='/panda')
    listener.wait_for_stream()
    yield harness, node, listener
    harness.close()


def test_panda_plan_streams_the_efforts_of_pinocchio_with_the_hand_locked(panda_node):
    """
    A 0.5 s line of the Panda.

    The streamed efforts equal Pinocchio's rnea of the whole file with the fingers locked at 0.03 m
    (1e-9 relative) on the streamed q, q', q''.
    """
    from test_controller_node import run_and_collect
    harness, node, listener = panda_node
    model = node.model
    assert [(j.name, j.value) for j in model.locked_joints] == [
        ('panda_finger_joint1', 0.03), ('panda_finger_joint2', 0.03)]
    x0, _ = tip_pose(model, np.array(Q0))
    response, js, dyn = run_and_collect(listener, x0, x0 + [0.05, -0.04, 0.03], 0.5)
    assert len(js) == len(dyn) == 501
    q = np.array([m.points[0].positions for m in dyn])
    dq = np.array([m.points[0].velocities for m in dyn])
    ddq = np.array([m.points[0].accelerations for m in dyn])
    effort = np.array([m.effort for m in js])
    ref = pinocchio_reference(PANDA.read_text(), model).rnea(q, dq, ddq)
    assert np.max(np.abs(effort - ref)) <= 1e-9 * np.max(np.abs(ref))
    x1, _ = tip_pose(model, np.array(js[-1].position))
    np.testing.assert_allclose(x1, x0 + [0.05, -0.04, 0.03], atol=1e-9)


def test_model_parameters_carry_the_locked_positions(panda_node):
    """
    ~/model_parameters (transient local) holds the locked positions.

    A recording rebuilds the same model (`ModelParameters.chain`, as compare_run does).
    """
    from primary_controller.recording.model_parameters import read_model_parameters
    import rclpy
    import time
    harness, node, _ = panda_node
    got = []
    probe = rclpy.create_node('model_probe', context=harness.context)
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.create_subscription(String, '/panda/primary_controller/model_parameters',
                              lambda m: got.append(m.data), qos)
    harness.add(probe, events=True)
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        time.sleep(0.02)
    params = yaml.safe_load(got[0])
    assert params['locked_joint_positions'] == {'panda_finger_joint1': 0.03}
    rebuilt = read_model_parameters(got[0]).chain(node.config.urdf)
    np.testing.assert_array_equal(rebuilt.inertias, node.model.inertias)
    np.testing.assert_array_equal(rebuilt.coms, node.model.coms)


def test_joint_limits_file_overrides_the_urdf(panda_node):
    """
    panda_joint1 is limited to 0.5 rad/s by the file (2.175 in the URDF).

    A turn of the base that the URDF would allow is rejected with the file's limit and a longer
    duration.
    """
    _, node, listener = panda_node
    assert node.model.velocity[0] == 0.5 and node.model.velocity[1] == 2.175
    assert node.model.effort[6] == 12.0          # has_effort_limits: true keeps the URDF's
    x0, _ = tip_pose(node.model, np.array(listener.joint_states(listener.count() - 1)[0]
                                          .position))
    before = len(listener.rejection_reasons())
    response = listener.plan(x0, x0 + [0.0, 0.3, 0.0], 0.5)
    assert list(response.plan.poses) == []
    reason = listener.wait_reason(before)
    assert "joint 'panda_joint1' exceeds its velocity limit 0.5" in reason, reason


def test_start_up_log_says_what_was_locked_and_folded(tmp_path):
    values = dict(PANDA_PARAMETERS)
    proc = start_process('controller_node', '--ros-args', '--params-file',
                         str(_params_file(tmp_path, values)))
    try:
        line = _wait_for_line(proc, 'folded')
    finally:
        proc.terminate()
        proc.communicate(timeout=20)
    assert 'panda_finger_joint1, panda_finger_joint2' in line and 'at 0.03' in line, line
    assert 'kg into panda_link7 (panda_hand, panda_leftfinger, panda_rightfinger)' in line, line


def _wait_for_line(proc, fragment, timeout=30.0):
    import select
    import time
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout, proc.stderr], [], [], 0.2)
        for stream in ready:
            line = stream.readline()
            seen.append(line)
            if fragment in line:
                return line
        if proc.poll() is not None and not ready:
            break
    raise AssertionError(f'no line with {fragment!r}: {"".join(seen)}')


BAD = [
    ({'locked_joint_positions.panda_fnger_joint1': 0.0},
     "parameter locked_joint_positions.panda_fnger_joint1=0.0: 'panda_fnger_joint1' is not a "
     'joint of the URDF'),
    ({'locked_joint_positions.panda_finger_joint1': 0.5},
     'parameter locked_joint_positions.panda_finger_joint1=0.5: 0.5 is outside the limits'),
    ({'locked_joint_positions.panda_finger_joint2': 0.01}, "mimics 'panda_finger_joint1'"),
    ({'joint_limits.panda_joint1.max_velocity': -1.0},
     'parameter joint_limits.panda_joint1.max_velocity=-1.0: must be > 0'),
    ({'joint_limits.panda_joint1.max_velocty': 1.0}, 'unknown key(s) max_velocty'),
    ({'joint_limits.panda_jont1.max_velocity': 1.0}, "'panda_jont1' is not a moving joint"),
    ({'joint_limits_file': '/nonexistent/limits.yaml'},
     "parameter joint_limits_file='/nonexistent/limits.yaml': '/nonexistent/limits.yaml': "
     'cannot read'),
    ({'xacro_arguments': ['tool_mass:=1']}, 'is not a .xacro file'),
    ({'motor_inertias': [0.0] * 7, 'tip_link': 'panda_link8',
      'robot_description_file': str(DATA / 'panda_with_tool.urdf.xacro'),
      'xacro_arguments': ['panda_urdf:=/nonexistent/panda.urdf']},
     'xacro failed on'),
]


@pytest.mark.parametrize('extra, expected', BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_robot_parameters_give_one_line_and_exit_2(tmp_path, capfd, extra, expected):
    """
    controller_node's main in this process (test_controller_node runs the executable).

    In a namespace of its own (one node name per rosout logger in a process).
    """
    values = dict(PANDA_PARAMETERS)
    values.update(extra)
    params = _params_file(tmp_path, values, '/bad_robot/primary_controller')
    code = controller_node.main(['controller_node', '--ros-args', '-r', '__ns:=/bad_robot',
                                 '--params-file', str(params)])
    out, err = capfd.readouterr()
    assert code == 2, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert expected in lines[0], lines[0]


def test_singular_inertia_matrix_at_initial_positions_names_the_joint(tmp_path):
    """
    A singular A(q) at initial_positions names the joint at start-up.

    The Panda cut after panda_joint7, with link 7's <inertial> and the hand removed and no motor
    inertia: joint 7 moves nothing.
    """
    text = PANDA.read_text()
    import re
    text = re.sub(r'(<link name="panda_link7">).*?(</link>)', r'\1\2', text, flags=re.S)
    for name in ('panda_joint8', 'panda_hand_joint'):
        text = re.sub(rf'<joint name="{name}".*?</joint>', '', text, flags=re.S)
    urdf = tmp_path / 'panda_cut.urdf'
    urdf.write_text(text)
    values = dict(PANDA_PARAMETERS, robot_description_file=str(urdf), tip_link='panda_link7')
    values.pop('locked_joint_positions.panda_finger_joint1')
    proc = start_process('controller_node', '--ros-args', '--params-file',
                         str(_params_file(tmp_path, values)))
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2, (out, err)
    assert 'parameter initial_positions=[0.0, -0.3' in err and \
        "the row of joint 'panda_joint7'" in err, err


def test_xacro_description_with_arguments(tmp_path):
    """
    A .xacro robot_description_file is expanded with xacro_arguments.

    The model carries the xacro's tool (mass from the argument) and
    /primary_controller/robot_description the expanded URDF.
    """
    harness = Harness()
    try:
        values = dict(PANDA_PARAMETERS, robot_description_file=str(
            DATA / 'panda_with_tool.urdf.xacro'), tip_link='tool_tip', xacro_arguments=[
            f'panda_urdf:={PANDA}', 'tool_mass:=1.5'])
        node = harness.add(PrimaryController(
            context=harness.context, namespace='xacro',
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]))
        assert '<link name="tool">' in node.config.urdf and 'xacro:' not in node.config.urdf
        plain = dict(PANDA_PARAMETERS)
        reference = harness.add(PrimaryController(
            context=harness.context, namespace='plain',
            parameter_overrides=[Parameter(k, value=v) for k, v in plain.items()]))
        assert node.model.masses[-1] == pytest.approx(reference.model.masses[-1] + 1.5,
                                                      rel=1e-12)
    finally:
        harness.close()
