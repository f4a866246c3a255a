# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
No silent configuration traps: a slip in a robot's set-up is refused or named at start-up.

Each trap as the user meets it, through the node's start-up (controller_node's main in this
process, or the node itself with a params file): the exit code, the one line, and that nothing
was streamed; or, where the node starts, the line that names what it chose.
"""
import re

import numpy as np
import pytest
import yaml
from ros_harness import Harness

from robot_catalogue import CATALOGUE, DATA, pinocchio_reference, robots_directory
from primary_controller.ros import controller_node
from primary_controller.ros.controller_node import PrimaryController

UR5 = next(c for c in CATALOGUE if c.name == 'ur5')
UR5_PARAMETERS = {'robot_description_file': str(UR5.path()), 'base_link': 'base_link',
                  'tip_link': 'tool0', 'motor_inertias': [0.0] * 6,
                  'initial_positions': [0.0, -1.0, 1.0, 0.0, 0.5, 0.0]}


def params_file(tmp_path, ns, values):
    path = tmp_path / f'{ns}.yaml'
    path.write_text(yaml.safe_dump({f'/{ns}/primary_controller': {'ros__parameters': values}}))
    return path


def start_up(capfd, tmp_path, ns, values, *extra):
    """Run controller_node's main on a params file in namespace /ns; return (code, stderr)."""
    code = controller_node.main(['controller_node', *extra, '--ros-args', '-r', f'__ns:=/{ns}',
                                 '--params-file', str(params_file(tmp_path, ns, values))])
    return code, capfd.readouterr().err


def one_line(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert 'streaming' not in err       # the stream process never started
    return lines[0]


def started(tmp_path, ns, values):
    """Return a harness and the node started on a params file (namespace /ns)."""
    harness = Harness(['--ros-args', '--params-file', str(params_file(tmp_path, ns, values))])
    return harness, harness.add(PrimaryController(context=harness.context, namespace=ns))


# ------------------------------------------------------------------------------------ gravity
def test_a_robot_without_gravity_given_gets_standard_gravity_and_the_log_says_so(
        tmp_path, capfd):
    """The UR5 of example-robot-data, no gravity in its params file: G is Pinocchio's, not 0."""
    harness, node = started(tmp_path, 'ur5g', UR5_PARAMETERS)
    try:
        np.testing.assert_array_equal(node.model.gravity, [0.0, 0.0, -9.81])
        q = np.array(UR5_PARAMETERS['initial_positions'])
        reference = pinocchio_reference(UR5.urdf(), node.model)
        G = reference.gravity(q[None])[0]
        assert np.max(np.abs(G)) > 5.0                      # N m: what G = 0 would have missed
        from primary_controller.core.planner import holding_torque
        np.testing.assert_allclose(holding_torque(node.model, q), G, rtol=1e-12, atol=1e-12)
    finally:
        harness.close()
    err = capfd.readouterr().err
    assert ('gravity (0, 0, -9.81) m/s^2 in base_link (not given: standard gravity along -z '
            'of the base frame; give gravity for another direction or none)') in err, err


def test_the_paper_arm_keeps_g_zero_and_says_why(tmp_path, capfd):
    harness, node = started(tmp_path, 'paperg', {})
    harness.close()
    assert not np.any(node.model.gravity)
    assert ('gravity (0, 0, 0) m/s^2 in base_link (not given: 0 for the paper arm, which moves '
            'in the horizontal plane)') in capfd.readouterr().err


# ------------------------------------------------------------------------- a chain with no mass
def massless_ur5(tmp_path):
    text = re.sub(r'<inertial>.*?</inertial>', '', UR5.urdf(), flags=re.S)
    assert '<inertial>' not in text
    path = tmp_path / 'ur5_massless.urdf'
    path.write_text(text)
    return dict(UR5_PARAMETERS, robot_description_file=str(path),
                motor_inertias=[0.1] * 6, gravity=[0.0, 0.0, -9.81])


def test_a_description_without_mass_is_refused_naming_the_file_and_what_to_add(
        tmp_path, capfd):
    """As kuka_experimental's iiwa14: no <inertial> at all; the motor inertias alone move."""
    values = massless_ur5(tmp_path)
    code, err = start_up(capfd, tmp_path, 'nomass', values)
    line = one_line(err)
    assert code == 2, err
    assert f"robot_description_file='{values['robot_description_file']}': no link that moves " \
        "with the chain 'base_link' -> 'tool0' carries mass" in line, line
    assert "Add each link's <inertial>" in line and 'allow_massless_chain: true' in line


def test_a_massless_chain_is_accepted_when_asked_for_with_the_note(tmp_path, capfd):
    harness, node = started(tmp_path, 'nomassok',
                            dict(massless_ur5(tmp_path), allow_massless_chain=True))
    harness.close()
    assert not np.any(node.model.masses)
    assert "Q is the motor inertias' I_m q'' and nothing else" in capfd.readouterr().err


# ------------------------------------------------------------------------------ xacro arguments
def test_a_misspelt_xacro_argument_is_refused_with_the_declared_ones(tmp_path, capfd):
    """A misspelt xacro argument is ignored by xacro: griper:= dropped the gripper."""
    panda = robots_directory() / 'panda_description' / 'urdf' / 'panda.urdf'
    values = {'robot_description_file': str(DATA / 'panda_with_tool.urdf.xacro'),
              'xacro_arguments': [f'panda_urdf:={panda}', 'tool_mas:=2.0'],
              'base_link': 'panda_link0', 'tip_link': 'tool_tip', 'motor_inertias': [0.0] * 7,
              'initial_positions': [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]}
    code, err = start_up(capfd, tmp_path, 'xacroarg', values)
    line = one_line(err)
    assert code == 2
    assert ('parameter xacro_arguments=' in line and "'tool_mas' is not an argument of"
            in line and '(its arguments: panda_urdf, tool_mass): did you mean tool_mass?'
            in line), line


# -------------------------------------------------------------------- keys nothing declares
def test_unknown_keys_of_a_params_file_are_named_in_one_warning(tmp_path, capfd):
    harness, node = started(tmp_path, 'typos', {'gravty': [0.0, 0.0, -9.81], 'rate_hzz': 500.0,
                                                'bogus_key': 1})
    harness.close()
    assert node.rate_hz == 1000.0
    warnings = [line for line in capfd.readouterr().err.splitlines()
                if 'unknown parameter' in line]
    assert len(warnings) == 1, warnings
    assert ('unknown parameters bogus_key, gravty (did you mean gravity?), rate_hzz (did you '
            'mean rate_hz?): ignored') in warnings[0], warnings


def test_the_recorder_names_unknown_keys_too(tmp_path):
    """recorder_node: `output_dri` is named with the closest key, and it records as before."""
    from test_recorder_support import Recorder
    path = tmp_path / 'rec.yaml'
    path.write_text(yaml.safe_dump({'/**/mcap_recorder': {'ros__parameters': {
        'output_dri': 'elsewhere', 'split': 'continuous'}}}))
    recorder = Recorder(tmp_path / 'out', ros_args=['-r', '__ns:=/rectypo', '--params-file',
                                                    str(path)])
    try:
        (line,) = recorder.wait_for_line('unknown parameter', timeout=30.0)
        recorder.wait_for_line('recording ', timeout=30.0)
    finally:
        assert recorder.stop() == 0, recorder.output
    assert '[WARN]' in line and ('unknown parameter output_dri (did you mean output_dir?): '
                                 'ignored') in line, line
    assert '(continuous,' in recorder.output      # the file's known key applied


def test_an_unknown_command_line_option_is_refused(tmp_path, capfd):
    code, err = start_up(capfd, tmp_path, 'bogusarg', {}, '--bogus')
    assert code == 2
    assert one_line(err) == ('[primary_controller] bad command line: unknown argument --bogus '
                             '(primary_controller takes only ROS arguments: --ros-args -p '
                             'NAME:=VALUE --params-file FILE -r FROM:=TO ...)')


# ------------------------------------------------------------------------------------ wording
def test_an_integer_for_a_float_parameter_says_so(tmp_path, capfd):
    code = controller_node.main(['controller_node', '--ros-args', '-r', '__ns:=/intrate',
                                 '-p', 'rate_hz:=-5'])
    line = one_line(capfd.readouterr().err)
    assert code == 2
    assert line.endswith('bad parameter: parameter rate_hz=-5: expected a floating-point '
                         'number in [1, 10000], got the integer -5 (write -5.0)'), line


@pytest.mark.parametrize('limits', ['ur5e_joint_limits.yaml', 'moveit2_joint_limits.yaml'])
def test_vendor_and_moveit2_joint_limit_files_are_read(tmp_path, limits):
    """Both apply: UR's file (xacro's !degrees tags) and MoveIt 2's parameter form (ICube's)."""
    names = {'ur5e_joint_limits.yaml': 'shoulder_pan_joint'}
    harness, node = started(tmp_path, f'limits{len(limits)}',
                            dict(UR5_PARAMETERS, joint_limits_file=str(DATA / limits)))
    harness.close()
    j = node.model.joint_names.index(names.get(limits, 'shoulder_pan_joint'))
    expected = np.pi if limits.startswith('ur5e') else 1.0        # 180 degrees/s, or 1 rad/s
    assert node.model.velocity[j] == pytest.approx(expected, rel=1e-15)
