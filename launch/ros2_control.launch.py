# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
r"""
A real ros2_control with the controller: ros2 launch primary_controller ros2_control.launch.py.

Starts `ros2_control_node` (controller_manager) with a `mock_components/GenericSystem` robot, the
real `spawner`s of `joint_state_broadcaster` and an `effort_controllers/JointGroupEffortController`
(active) and, when the package is installed, a `joint_trajectory_controller` (loaded inactive, to
switch to), and `controller_node` feeding them:

    ros2 launch primary_controller ros2_control.launch.py
    ros2 launch primary_controller ros2_control.launch.py \
        params_file:=/path/puma560.yaml description_file:=/path/puma560.urdf

The robot is the controller's own: its URDF (params_file's robot_description(_file), or
description_file) plus a `<ros2_control>` block generated from the chain the controller builds
(primary_controller/control/ros2_control_block.py): per joint, effort and position command
interfaces and position / velocity / effort state interfaces, positions starting at the
controller's initial_positions. The controller is given that text as robot_description and
publishes it on ~/robot_description (transient local), which the controller_manager reads.
update_rate = the controller's rate_hz (1000 for the shipped files). The controller streams
each tick's Q to effort_controller/commands (in command_joints order, the effort controller's
joints), reads the broadcaster's joint_states as its measured state and, with the
trajectory controller, publishes each plan on joint_trajectory_controller/joint_trajectory.
GenericSystem mirrors each command to the state of the same name, so joint_states carries the
efforts the hardware was commanded; a NaN command leaves the last effort state.

It needs ros2_control, which package.xml leaves out (rosdep would install the C++ stack for
every user): on a Jazzy install `sudo apt install ros-jazzy-ros2-control
ros-jazzy-ros2-controllers`, here `make ros2-control` (README, "ros2_control in the loop").

Launch arguments:
  params_file       parameters file of the controller (default: the installed
                    share/primary_controller/config/paper_2dof.yaml, the paper's 2-DOF arm).
  description_file  URDF or .xacro file (path or package:// URL) replacing the params file's
                    robot description ('' = the params file's).
  trajectory_controller  auto (default: when joint_trajectory_controller is installed), true
                    or false.
  start_controller  true (default), or false: everything but controller_node, to start it
                    yourself (ros2 run, a debugger) with the same parameters.
  autostart         '' (default: the params file's autostart, itself true by default): the
                    controller configures and activates at start (the activation holds the
                    broadcaster's first measured state); false: a managed node left
                    unconfigured, brought up with ros2 lifecycle set
                    NAMESPACE/primary_controller configure, then activate; true overrides a
                    params file's false.
  namespace         ROS namespace of every node ('' = the root namespace).
  log_level         debug, info, warn, error or fatal (default info).

Workspace without a ROS 2 install: `make ros2-control` builds ros2_control against the venv and
writes $ROS2_CONTROL_WS/setup.bash, which sets ROS2_CONTROL_LD_PRELOAD (the interpreter's
libpython, preloaded into ros2_control_node: the PyPI wheels' message libraries leave Python's
symbols to the interpreter). A bad parameter stops the launch with the controller's one-line
message before anything starts.
"""
import os
import tempfile
from types import SimpleNamespace

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'primary_controller'
LOG_LEVELS = ['debug', 'info', 'warn', 'error', 'fatal']
SPAWN_TIMEOUT = '120'   # s the spawners wait for the controller_manager's services


def _trajectory_controller_installed():
    """Return whether the joint_trajectory_controller package is in the ament index."""
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    try:
        get_package_prefix('joint_trajectory_controller')
    except PackageNotFoundError:
        return False
    return True


def _nodes(context):
    """Build the bring-up from the controller's parameters; return its nodes."""
    from primary_controller.control import ros2_control_block as block
    namespace = LaunchConfiguration('namespace').perform(context)
    log_level = LaunchConfiguration('log_level').perform(context)
    wanted = LaunchConfiguration('trajectory_controller').perform(context)
    if wanted not in ('auto', 'true', 'false'):
        raise ValueError(f'trajectory_controller={wanted!r}: auto, true or false')
    trajectory = wanted == 'true' or (wanted == 'auto' and _trajectory_controller_installed())
    start_controller = LaunchConfiguration('start_controller').perform(context) == 'true'
    autostart = LaunchConfiguration('autostart').perform(context)
    if autostart not in ('', 'true', 'false'):
        raise ValueError(f"autostart={autostart!r}: true, false or '' (the params file's)")
    setup = block.bring_up(LaunchConfiguration('params_file').perform(context),
                           LaunchConfiguration('description_file').perform(context), trajectory)
    folder = tempfile.mkdtemp(prefix='ros2_control_bring_up_')
    files = SimpleNamespace(params=LaunchConfiguration('params_file').perform(context),
                            overrides=os.path.join(folder, 'primary_controller.yaml'),
                            manager=os.path.join(folder, 'controller_manager.yaml'))
    # Files, not dicts: launch_ros would read the URDF text of a dict value as YAML.
    overrides = dict(setup.controller_overrides)
    if autostart:          # given: it wins; not given: the params file's own (a false stays)
        overrides['autostart'] = autostart == 'true'
    for path, document in ((files.overrides, {'/**/primary_controller': {
            'ros__parameters': overrides}}), (files.manager, setup.manager_parameters)):
        with open(path, 'w', encoding='utf-8') as f:
            yaml.safe_dump(document, f)
    manager = '/' + '/'.join(p for p in namespace.split('/') + ['controller_manager'] if p)
    preload = os.environ.get('ROS2_CONTROL_LD_PRELOAD', '')
    spawn = ['--controller-manager', manager, '--controller-manager-timeout', SPAWN_TIMEOUT,
             '--param-file', files.manager]
    nodes = [
        Node(
            package='controller_manager',
            executable='ros2_control_node',
            namespace=namespace,
            parameters=[files.manager],
            # The controller publishes the URDF with the block (transient local).
            remappings=[('robot_description', 'primary_controller/robot_description')],
            additional_env={'LD_PRELOAD': preload} if preload else {},
            ros_arguments=['--log-level', log_level],
            output='screen',
        ),
        Node(
            package='controller_manager',
            executable='spawner',
            namespace=namespace,
            arguments=[block.BROADCASTER, block.EFFORT_CONTROLLER] + spawn,
            output='screen',
        ),
    ]
    if start_controller:
        nodes.append(Node(
            package=PACKAGE,
            executable='controller_node',
            namespace=namespace,
            parameters=[files.params, files.overrides],
            ros_arguments=['--log-level', log_level],
            output='screen',
        ))
    if trajectory:
        nodes.append(Node(
            package='controller_manager',
            executable='spawner',
            namespace=namespace,
            arguments=[block.TRAJECTORY_CONTROLLER, '--inactive'] + spawn,
            output='screen',
        ))
    return nodes


def generate_launch_description():
    """Return the description: seven arguments and the bring-up built from them."""
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare(PACKAGE), 'config', 'paper_2dof.yaml']),
            description='Parameters file of the controller (its robot, rate, initial positions, '
                        'command_joints, effort_stop_command)'),
        DeclareLaunchArgument(
            'description_file', default_value='',
            description="URDF or .xacro file replacing the params file's robot description "
                        "('' = the params file's)"),
        DeclareLaunchArgument(
            'trajectory_controller', default_value='auto', choices=['auto', 'true', 'false'],
            description='Load joint_trajectory_controller inactive (auto: when installed)'),
        DeclareLaunchArgument(
            'start_controller', default_value='true', choices=['true', 'false'],
            description='Start controller_node (false: start it yourself)'),
        DeclareLaunchArgument(
            'autostart', default_value='', choices=['', 'true', 'false'],
            description='Configure and activate the controller at start (false: ros2 lifecycle '
                        'set NODE configure, then activate)'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description="ROS namespace of every node ('' = root)"),
        DeclareLaunchArgument(
            'log_level', default_value='info', choices=LOG_LEVELS,
            description='Log level of the controller_manager and the controller'),
        OpaqueFunction(function=_nodes),
    ])
