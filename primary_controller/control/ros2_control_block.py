# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A mock ros2_control bring-up of the controller's own robot: its `<ros2_control>` block and YAML.

Pure functions, no rclpy: from the URDF and the chain the controller builds (`controller_config`),
the `<ros2_control>` block of a `mock_components/GenericSystem` (per chain joint: effort and
position command interfaces, position / velocity / effort state interfaces, the position starting
at the controller's initial_positions), the URDF with that block (what the controller_manager
reads on robot_description), the controller_manager's parameters (update_rate, the
joint_state_broadcaster, a JointGroupEffortController on command_joints, optionally a
joint_trajectory_controller on the position interfaces) and the controller's own overrides
that point its stream at them. launch/ros2_control.launch.py is their one user.
"""
import math
import re
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

import yaml

from .controller_config import default_parameters, load_config
from .parameters import ConfigError, node_parameters

MOCK_PLUGIN = 'mock_components/GenericSystem'
COMMAND_INTERFACES = ('effort', 'position')
STATE_INTERFACES = ('position', 'velocity', 'effort')
SYSTEM_NAME = 'primary_controller_mock'
# The controllers' names: each is also the namespace-relative prefix of its topics.
BROADCASTER = 'joint_state_broadcaster'
EFFORT_CONTROLLER = 'effort_controller'
TRAJECTORY_CONTROLLER = 'joint_trajectory_controller'
CONTROLLER_TYPES = {
    BROADCASTER: 'joint_state_broadcaster/JointStateBroadcaster',
    EFFORT_CONTROLLER: 'effort_controllers/JointGroupEffortController',
    TRAJECTORY_CONTROLLER: 'joint_trajectory_controller/JointTrajectoryController',
}
# The controller's topics, relative: resolved in the bring-up's namespace.
EFFORT_COMMAND_TOPIC = EFFORT_CONTROLLER + '/commands'
MEASURED_TOPIC = 'joint_states'
TRAJECTORY_TOPIC = TRAJECTORY_CONTROLLER + '/joint_trajectory'
_BLOCK = re.compile(r'<ros2_control\b.*?</ros2_control\s*>\s*', re.DOTALL)
_END = re.compile(r'</robot\s*>\s*\Z')


def ros2_control_block(joint_names, initial_positions, name=SYSTEM_NAME, plugin=MOCK_PLUGIN):
    """
    Return the `<ros2_control>` element (text) of a mock system with these joints.

    joint_names: the chain's joints; initial_positions (n,) rad or m: each position state's
    initial_value (the velocity and effort states start at 0).
    """
    names = [str(n) for n in joint_names]
    q0 = [float(v) for v in initial_positions]
    if not names or len(q0) != len(names) or len(set(names)) != len(names):
        raise ValueError(f'joints {names!r} with initial positions {q0!r}: one position per '
                         'joint, each joint once')
    if not all(math.isfinite(v) for v in q0):
        raise ValueError(f'initial positions {q0!r}: not finite')
    lines = [f'<ros2_control name={quoteattr(name)} type="system">',
             '  <hardware>', f'    <plugin>{plugin}</plugin>', '  </hardware>']
    for joint, position in zip(names, q0):
        lines.append(f'  <joint name={quoteattr(joint)}>')
        lines += [f'    <command_interface name="{i}"/>' for i in COMMAND_INTERFACES]
        for interface in STATE_INTERFACES:
            initial = repr(position) if interface == 'position' else '0.0'
            lines += [f'    <state_interface name="{interface}">',
                      f'      <param name="initial_value">{initial}</param>',
                      '    </state_interface>']
        lines.append('  </joint>')
    lines.append('</ros2_control>')
    return '\n'.join(lines) + '\n'


def with_ros2_control(urdf_text, block):
    """
    Return urdf_text with block as the last element of <robot>.

    A `<ros2_control>` block the URDF already has (its real hardware) is taken out: the
    controller_manager would load both systems, and they would claim the same joints.
    """
    text = _BLOCK.sub('', urdf_text)
    end = _END.search(text)
    if end is None:
        raise ValueError('the robot description does not end with </robot>')
    indented = ''.join('  ' + line if line.strip() else line
                       for line in block.splitlines(keepends=True))
    return f'{text[:end.start()].rstrip()}\n{indented}</robot>\n'


def controller_manager_parameters(chain_joints, command_joints, update_rate,
                                  trajectory_controller=True):
    """
    Return the params file (a dict) of ros2_control_node and its controllers.

    update_rate Hz; the effort controller's joints in command_joints order (the order of each
    message's data); the joint_trajectory_controller, when given, commands the position
    interfaces (GenericSystem mirrors them to the position states: its state follows the
    trajectory) and reads position and velocity.
    """
    controllers = [BROADCASTER, EFFORT_CONTROLLER] + (
        [TRAJECTORY_CONTROLLER] if trajectory_controller else [])
    manager = {'update_rate': int(update_rate)}
    manager.update({c: {'type': CONTROLLER_TYPES[c]} for c in controllers})
    document = {'/**/controller_manager': {'ros__parameters': manager},
                f'/**/{EFFORT_CONTROLLER}': {'ros__parameters': {
                    'joints': list(command_joints)}}}
    if trajectory_controller:
        document[f'/**/{TRAJECTORY_CONTROLLER}'] = {'ros__parameters': {
            'joints': list(chain_joints),
            'command_interfaces': ['position'],
            'state_interfaces': ['position', 'velocity']}}
    return document


class BringUp(NamedTuple):
    """What the launch file starts: the controller's Config, the URDF with the block, the YAML."""

    config: object
    robot_description: str
    manager_parameters: dict
    controller_overrides: dict
    command_joints: tuple


def bring_up(params_file=None, description_file='', trajectory_controller=True):
    """
    Return the `BringUp` of the controller's params file (None: the paper arm's defaults).

    description_file (a path or package:// URL, '' = the params file's) replaces its
    robot_description(_file). The controller gets the URDF with the block as robot_description
    (so it publishes that on ~/robot_description, which the controller_manager reads), the
    gravity its own description chose (given explicitly: the text is no longer the paper
    arm's file), and its effort, measured-state and trajectory topics on the controllers.
    Raises ConfigError naming the parameter, as the controller would at start-up.
    """
    given = {}
    if params_file:
        try:
            with open(params_file, encoding='utf-8') as f:
                given = node_parameters(yaml.safe_load(f), 'primary_controller',
                                        any_namespace=True)
        except OSError as exc:
            raise ConfigError(f'params_file={params_file!r}: cannot read ({exc.strerror})')
    values = {**default_parameters(), **given}
    if description_file:
        values.update(robot_description='', robot_description_file=str(description_file))

    def prefixed(prefix):
        return {k[len(prefix) + 1:]: v for k, v in values.items() if k.startswith(prefix + '.')}
    config = load_config(values.__getitem__, prefixed)
    model = config.model
    command = tuple(model.joint_names[i] for i in config.command_order)
    block = ros2_control_block(model.joint_names, config.initial_positions)
    description = with_ros2_control(config.urdf, block)
    overrides = {
        'robot_description': description,
        'robot_description_file': '',
        'xacro_arguments': [],   # the text is already expanded
        'gravity': [float(g) for g in model.gravity],
        'effort_command_topic': EFFORT_COMMAND_TOPIC,
        'command_joints': list(command),
        'measured_joint_states_topic': MEASURED_TOPIC,
    }
    if trajectory_controller:
        overrides['joint_trajectory_topic'] = TRAJECTORY_TOPIC
    manager = controller_manager_parameters(model.joint_names, command,
                                            round(config.rate_hz), trajectory_controller)
    return BringUp(config, description, manager, overrides, command)
