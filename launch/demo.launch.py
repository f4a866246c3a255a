# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Launch the paper's case: ros2 launch primary_controller demo.launch.py.

Starts the controller (controller.launch.py, with the paper's config/paper_2dof.yaml) and the
MCAP recorder (`recorder_node`, node `mcap_recorder`, with config/recorder.yaml), and sends the
paper's request with the `plan_trajectory` client once the recorder has subscribed to the
controller's joint_states, dynamics and planned_path (it logs one "subscribed to NAME [TYPE]"
line per topic; the handler below reads them): O_s from (0.5, 0.3) to (0.5, 0.5) m in 1.15 s.

    ros2 launch primary_controller demo.launch.py
    ros2 launch primary_controller demo.launch.py output_dir:=/tmp/runs split:=continuous
    ros2 launch primary_controller demo.launch.py namespace:=left

Launch arguments:
  namespace      ROS namespace of every node of the demo (default '': the root). In `left`:
                 /left/primary_controller (its topics /left/primary_controller/joint_states,
                 ...), /left/primary_controller_stream, /left/mcap_recorder (recording the
                 topics of /left, its bags as in the root) and the request's client, which
                 calls /left/primary_controller/plan_trajectory.
  output_dir     directory of the recorder's bags (default out/recordings, relative to the
                 directory `ros2 launch` runs in).
  split          per_run (one bag per accepted trajectory, default) or continuous.
  log_level      log level of the controller and the recorder (default info).
  request_delay  seconds from the recorder's last of those subscriptions to the request
                 (default 0.5). `plan_trajectory` waits for the controller's ~/plan_trajectory
                 service itself (--timeout 30).
  params_file    (controller.launch.py's) parameters file of the controller.

The parameters files are passed as they are installed and the nodes keep their own names
(primary_controller, mcap_recorder): a file's node key must match the node in the namespace
(`/**/primary_controller:`, see controller.launch.py); the recorder's topics and plan_topic
are relative names, resolved in the namespace.

Waiting for the subscriptions matters: the controller needs a few seconds to start on a busy
machine, and a request sent a fixed time after the processes start can be accepted before the
recorder listens (the first samples of the run are then missing from the bag).

The request's outcome ('accepted: 1151 samples ...' or 'rejected: <reason>') is printed by
`plan_trajectory`, and one line says how it exited. Both nodes keep running (Ctrl-C stops
them); a per_run bag is closed 0.5 s (run_tail_s) after the motion ends. compare_run compares
the bag with the paper's closed forms:

    compare_run out/recordings/<run>/<run>_0.mcap

`make demo` runs the same case without launch.
"""
import os
import re

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, IncludeLaunchDescription, LogInfo,
                            OpaqueFunction, RegisterEventHandler, TimerAction)
from launch.event_handlers import OnProcessExit, OnProcessIO
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'primary_controller'
LOG_LEVELS = ['debug', 'info', 'warn', 'error', 'fatal']
# The paper's case: (0.5, 0.3) -> (0.5, 0.5) m in 1.15 s (eq. (14), (15)).
PAPER_REQUEST = ['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1.15',
                 '--timeout', '30']
# What the recorder must listen to before the request, for the whole run to be in the bag:
# the controller's topics, relative to the demo's namespace.
RUN_TOPICS = ('primary_controller/joint_states', 'primary_controller/dynamics',
              'primary_controller/planned_path')
# The recorder's log line for each subscription (recorder_node.py, _subscribe).
SUBSCRIBED = re.compile(r'subscribed to (/\S+) \[')


def absolute_namespace(namespace):
    """Return '' for the root namespace ('' or '/'), else '/NAME' ('left', '/left/' -> '/left')."""
    name = namespace.strip('/')
    return '/' + name if name else ''


class RecorderWatch:
    """
    Follows the recorder's output until it has subscribed to every topic of RUN_TOPICS.

    The topics are those of the namespace ('' or '/': the root; 'left': /left/...). feed(text,
    stream) takes one chunk of the process output (any split of its lines) and returns True
    once: for the chunk that completes the set.
    """

    def __init__(self, namespace=''):
        self.missing = {f'{absolute_namespace(namespace)}/{t}' for t in RUN_TOPICS}
        self.partial = {}
        self.done = False

    def feed(self, text, stream='stderr'):
        """Read one chunk of output; True when the last missing subscription was just seen."""
        lines = (self.partial.get(stream, '') + text).split('\n')
        self.partial[stream] = lines.pop()
        for line in lines:
            match = SUBSCRIBED.search(line)
            if match:
                self.missing.discard(match.group(1))
        if self.done or self.missing:
            return False
        self.done = True
        return True


def _report(event, context):
    """Say how plan_trajectory ended (0 accepted, 1 rejected, 2 no service or bad request)."""
    outcomes = {0: 'the paper request was accepted; the run is being recorded',
                1: 'the paper request was rejected (the reason is printed above)',
                2: 'the paper request was not answered (no service, or a bad request)'}
    text = outcomes.get(event.returncode, 'plan_trajectory failed')
    return LogInfo(msg=f'plan_trajectory exited with code {event.returncode}: {text}')


def _recorder_and_request(context):
    """Return the recorder, the request and their handlers, in the namespace given."""
    namespace = LaunchConfiguration('namespace').perform(context)
    # Where the nodes end up: a relative namespace goes under one an including file pushed
    # (PushROSNamespace), as launch_ros's Node puts it.
    pushed = context.launch_configurations.get('ros_namespace', '') or ''
    where = namespace if namespace.startswith('/') else f'{pushed}/{namespace}'
    log_level = LaunchConfiguration('log_level')
    recorder = Node(
        package=PACKAGE,
        executable='recorder_node',
        namespace=namespace,
        parameters=[
            PathJoinSubstitution([FindPackageShare(PACKAGE), 'config', 'recorder.yaml']),
            {'output_dir': ParameterValue(LaunchConfiguration('output_dir'), value_type=str),
             'split': ParameterValue(LaunchConfiguration('split'), value_type=str)},
        ],
        ros_arguments=['--log-level', log_level],
        output='screen',
    )
    # The client's node in the namespace too; it calls NAMESPACE/primary_controller/...
    prefix = absolute_namespace(where)
    target = ['--namespace', prefix] if prefix else []
    request = Node(
        package=PACKAGE,
        executable='plan_trajectory',
        namespace=namespace,
        arguments=PAPER_REQUEST + target,
        output='screen',
    )
    watch = RecorderWatch(where)

    def on_recorder_output(event):
        stream = 'stderr' if event.from_stderr else 'stdout'
        if not watch.feed(event.text.decode('utf-8', 'replace'), stream):
            return None
        return [LogInfo(msg='the recorder listens to the stream and the plan: sending the '
                            'paper request'),
                TimerAction(period=LaunchConfiguration('request_delay'), actions=[request])]

    return [
        recorder,
        RegisterEventHandler(OnProcessIO(
            target_action=recorder, on_stdout=on_recorder_output,
            on_stderr=on_recorder_output)),
        RegisterEventHandler(OnProcessExit(target_action=request, on_exit=_report)),
    ]


def generate_launch_description():
    """Return the description: the controller, the recorder and the paper request."""
    controller = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(
            os.path.join(os.path.dirname(os.path.abspath(__file__)), 'controller.launch.py')),
        launch_arguments={'namespace': LaunchConfiguration('namespace'),
                          'log_level': LaunchConfiguration('log_level')}.items(),
    )
    return LaunchDescription([
        DeclareLaunchArgument(
            'namespace', default_value='',
            description="ROS namespace of every node of the demo ('' = root)"),
        DeclareLaunchArgument(
            'output_dir', default_value='out/recordings',
            description="Directory of the recorder's bags (relative: to the working directory)"),
        DeclareLaunchArgument(
            'split', default_value='per_run', choices=['per_run', 'continuous'],
            description='per_run: one bag per accepted trajectory; continuous: one bag'),
        DeclareLaunchArgument(
            'log_level', default_value='info', choices=LOG_LEVELS,
            description='Log level of the controller and the recorder'),
        DeclareLaunchArgument(
            'request_delay', default_value='0.5',
            description='Seconds from the recorder subscribing to the run topics to the paper '
                        'request'),
        controller,
        OpaqueFunction(function=_recorder_and_request),
    ])
