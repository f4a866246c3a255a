# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's topics beside the stream: what it publishes of its model and its plans.

Latched (transient local, depth 1): ~/robot_description (the URDF text), ~/model_parameters
(what the URDF cannot carry: `recording.model_parameters`, again when a payload rebuilt the
model) and ~/planned_path (each accepted plan, `cdr_stream.PathLayout`); ~/stops (reliable,
transient local, depth `STOPS_DEPTH`: one YAML `recording.stops.StopRecord` per ~/stop that
cut a motion or withdrew queued ones, so that a recording closes a stopped run); with
joint_trajectory_topic, the accepted plan as a JointTrajectory (every
joint_trajectory_stride-th sample and the last); /diagnostics (reliable, depth 100). The
measured state's subscription (best effort). The answers of the plan services are
`plan_response.PathResponse`.
"""
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ..control.session import trajectory_samples
from ..recording.model_parameters import model_parameters_yaml
from ..recording.stops import stop_yaml, STOPS_DEPTH
from ..stamps import stamp_ns
from .cdr_stream import PathLayout, TrajectoryLayout

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
STOPS_QOS = QoSProfile(depth=STOPS_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       history=HistoryPolicy.KEEP_LAST)


class ControllerTopics:
    """The publishers of one controller node (see the module docstring), created on node."""

    def __init__(self, node, config, model, values, measured=None, on_measured=lambda: None):
        self.node, self.rate_hz = node, config.rate_hz
        self.description = node.create_publisher(String, '~/robot_description', LATCHED)
        self.path = node.create_publisher(Path, '~/planned_path', LATCHED)
        self.stops = node.create_publisher(String, '~/stops', STOPS_QOS)
        self.path_layout = PathLayout(model.base_link)
        self.stride = values['joint_trajectory_stride']
        self.trajectory = None
        if values['joint_trajectory_topic']:
            self.trajectory_layout = TrajectoryLayout(model.joint_names, model.base_link,
                                                      config.trajectory_fields)
            # Transient local for late readers that ask for it (a recorder, a tool);
            # joint_trajectory_controller's subscription is volatile: it gets what is
            # published after it matched (start it first; a plan published to nobody: WARN).
            self.trajectory = node.create_publisher(
                JointTrajectory, values['joint_trajectory_topic'], LATCHED)
        if measured is not None:
            # Best effort matches a reliable publisher (joint_state_broadcaster) and a sensor
            # data one alike. A group of its own: taken while an activate waits for it.
            node.create_subscription(
                JointState, values['measured_joint_states_topic'],
                lambda msg: (measured.take(msg.name, msg.position, stamp_ns(msg.header.stamp)),
                             on_measured()),
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
                callback_group=MutuallyExclusiveCallbackGroup())
        self.diag = node.create_publisher(
            DiagnosticArray, '/diagnostics',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.description.publish(String(data=config.urdf))
        # What the URDF cannot carry, so that a recording is self-contained (compare_run).
        self.model = node.create_publisher(String, '~/model_parameters', LATCHED)
        self.publish_model(model)

    def publish_model(self, model):
        """Publish ~/model_parameters of model (at start-up and when a payload rebuilt it)."""
        self.model.publish(String(data=model_parameters_yaml(model, self.rate_hz)))

    def publish_stop(self, record):
        """Publish a stop's `StopRecord` on ~/stops (YAML, `recording.stops.stop_yaml`)."""
        self.stops.publish(String(data=stop_yaml(record)))

    def publish_plan(self, outcome):
        """Publish an accepted plan on ~/planned_path and, if set, joint_trajectory_topic."""
        plan, stamps = outcome.motion.plan, outcome.stamps
        self.path.publish(self.path_layout.encode(plan.x, outcome.motion.quaternions, stamps,
                                                  stamps[0]))
        if self.trajectory is None:
            return
        if self.trajectory.get_subscription_count() == 0:
            self.node.get_logger().warning(
                f'no subscriber on {self.trajectory.topic_name}: the trajectory of this '
                'plan reaches no joint_trajectory_controller (start it before planning)')
        keep = trajectory_samples(len(plan.t), self.stride)
        self.trajectory.publish(self.trajectory_layout.encode(
            plan.q[keep], plan.dq[keep], plan.ddq[keep], plan.terms.Q[keep], outcome.rel[keep],
            outcome.t_start))
