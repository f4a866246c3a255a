# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Watch the arm live: ros2 launch primary_controller view.launch.py.

Starts `robot_state_publisher`, which turns the controller's joint states into the link frames
(/tf, /tf_static), and RViz with the package's config/primary_controller.rviz (the URDF of
~/robot_description, the frames, the planned path), next to a running controller
(controller.launch.py or demo.launch.py, in the same namespace):

    ros2 launch primary_controller view.launch.py
    ros2 launch primary_controller view.launch.py namespace:=left
    ros2 launch primary_controller view.launch.py description_file:=/path/arm.urdf.xacro \
        xacro_arguments:='hand:=true' rviz:=false

Launch arguments:
  namespace         the controller's namespace (default '': the root). Both nodes run in it:
                    robot_state_publisher reads NAMESPACE/primary_controller/joint_states (its
                    joint_states remapped), RViz shows NAMESPACE/primary_controller/
                    robot_description and .../planned_path (the configuration names the root's
                    topics; they are remapped into the namespace).
  description_file  the URDF or .xacro file robot_state_publisher gets as its
                    robot_description parameter, expanded by xacro (a plain URDF comes out as
                    the same XML): the controller's robot_description_file (default: the
                    installed config/paper_2dof.urdf, the controller's default). A path: for
                    the controller's package://PKG/PATH give
                    $(ros2 pkg prefix --share PKG)/PATH.
  xacro_arguments   NAME:=VALUE mappings for xacro, space separated (the controller's
                    xacro_arguments; default: none).
  rviz              true (default) or false: robot_state_publisher alone (e.g. for Foxglove).
  rviz_config       RViz configuration (default: the installed config/primary_controller.rviz).

Jazzy's robot_state_publisher takes the URDF from its robot_description parameter only (the
topic input came after Jazzy); the parameter is passed as a string (ParameterValue, value_type
str), so a URDF that is not a valid YAML scalar (the paper's comments hold ': ') is not refused.
It republishes the URDF on its own NAMESPACE/robot_description, which the controller's
NAMESPACE/primary_controller/robot_description does not collide with. The frames are
published at most publish_frequency (20 Hz) times a second: enough for the eye; the 1 kHz
stream is for the recorder. robot_state_publisher and rviz2 come with a ROS 2 Jazzy desktop
install (ros-jazzy-robot-state-publisher, ros-jazzy-rviz2), not with the project venv.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import (Command, FindExecutable, LaunchConfiguration,
                                  PathJoinSubstitution)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'primary_controller'
# The controller's topics the view reads, relative to the namespace (its ~/ names).
JOINT_STATES = 'primary_controller/joint_states'
RVIZ_TOPICS = ('primary_controller/robot_description', 'primary_controller/planned_path')


def generate_launch_description():
    """Return the description: robot_state_publisher and RViz in the controller's namespace."""
    namespace = LaunchConfiguration('namespace')
    robot_description = ParameterValue(
        Command([FindExecutable(name='xacro'), ' ', LaunchConfiguration('description_file'),
                 ' ', LaunchConfiguration('xacro_arguments')]),
        value_type=str)
    return LaunchDescription([
        DeclareLaunchArgument(
            'namespace', default_value='',
            description="The controller's namespace ('' = root); both nodes run in it"),
        DeclareLaunchArgument(
            'description_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare(PACKAGE), 'config', 'paper_2dof.urdf']),
            description="URDF or .xacro file of the robot: the controller's "
                        'robot_description_file'),
        DeclareLaunchArgument(
            'xacro_arguments', default_value='',
            description="NAME:=VALUE mappings for xacro, space separated (the controller's "
                        'xacro_arguments)'),
        DeclareLaunchArgument(
            'rviz', default_value='true', choices=['true', 'false'],
            description='Start RViz (false: robot_state_publisher alone)'),
        DeclareLaunchArgument(
            'rviz_config',
            default_value=PathJoinSubstitution(
                [FindPackageShare(PACKAGE), 'config', 'primary_controller.rviz']),
            description='RViz configuration file'),
        Node(
            package='robot_state_publisher',
            executable='robot_state_publisher',
            namespace=namespace,
            parameters=[{'robot_description': robot_description}],
            remappings=[('joint_states', JOINT_STATES)],
            output='screen',
        ),
        Node(
            package='rviz2',
            executable='rviz2',
            namespace=namespace,
            arguments=['-d', LaunchConfiguration('rviz_config')],
            # The configuration's absolute root names, into the namespace ('' : unchanged).
            remappings=[('/' + topic, topic) for topic in RVIZ_TOPICS],
            condition=IfCondition(LaunchConfiguration('rviz')),
            output='screen',
        ),
    ])
