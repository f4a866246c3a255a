# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Launch the primary controller: ros2 launch primary_controller controller.launch.py.

Starts `controller_node` (node `primary_controller`; it starts its stream process, node
`primary_controller_stream`, itself) with a parameters file, in a namespace, at a log level:

    ros2 launch primary_controller controller.launch.py
    ros2 launch primary_controller controller.launch.py params_file:=/path/my_robot.yaml
    ros2 launch primary_controller controller.launch.py namespace:=left log_level:=debug

Launch arguments:
  params_file  parameters file of the controller (default: the installed
               share/primary_controller/config/paper_2dof.yaml, the paper's 2-DOF arm).
  namespace    ROS namespace of both nodes (default '': the root namespace); in a namespace
               every name becomes relative to it (/left/primary_controller/joint_states,
               /left/primary_controller/plan_trajectory, ...).
  log_level    debug, info, warn, error or fatal (default info); the stream process logs at
               the same level.
  autostart    '' (default: the params file's autostart, itself true by default): configure
               and activate at start; false: a managed node left unconfigured (ros2 lifecycle
               set /NAMESPACE/primary_controller configure, then activate), as a hardware
               bring-up wants it; true overrides a params file's false.

The node key of a parameters file must match the node's fully qualified name, or be a
wildcard; the file is passed to the node as it is and the node keeps its name. A key
`primary_controller:` is read by rcl as `/primary_controller`: it matches the node in the root
namespace only. In a namespace the node is `/NAMESPACE/primary_controller`, such a file's
parameters are then silently ignored and the node runs with its defaults (the paper's arm).
For a file used in a namespace, write the key as one of:

    /left/primary_controller:      # that namespace only
      ros__parameters: {...}
    /**/primary_controller:        # a node named primary_controller in any namespace
      ros__parameters: {...}
    /**:                           # every node that reads the file
      ros__parameters: {...}

(See the ROS 2 "parameters YAML files" guide on wildcards.) The stream process takes no
parameters: it is configured by the controller.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'primary_controller'
LOG_LEVELS = ['debug', 'info', 'warn', 'error', 'fatal']


def _controller(context):
    """Return the controller node; autostart given overrides the params file's, else not."""
    autostart = LaunchConfiguration('autostart').perform(context)
    if autostart not in ('', 'true', 'false'):
        raise ValueError(f"autostart={autostart!r}: true, false or '' (the params file's)")
    given = [{'autostart': autostart == 'true'}] if autostart else []
    return [Node(
        package=PACKAGE,
        executable='controller_node',
        namespace=LaunchConfiguration('namespace'),
        parameters=[LaunchConfiguration('params_file'), *given],
        ros_arguments=['--log-level', LaunchConfiguration('log_level')],
        output='screen',
    )]


def generate_launch_description():
    """Return the description: four arguments and the controller node."""
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare(PACKAGE), 'config', 'paper_2dof.yaml']),
            description='Parameters file of the controller; its node key must match '
                        '/NAMESPACE/primary_controller or be a wildcard (/**/primary_controller '
                        'or /**) when a namespace is given'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description="ROS namespace of the controller and its stream node ('' = root)"),
        DeclareLaunchArgument(
            'log_level', default_value='info', choices=LOG_LEVELS,
            description='Log level of the controller and its stream process'),
        DeclareLaunchArgument(
            'autostart', default_value='', choices=['', 'true', 'false'],
            description='Configure and activate at start (false: a managed node left '
                        "unconfigured, for ros2 lifecycle set; '': the params file's)"),
        OpaqueFunction(function=_controller),
    ])
