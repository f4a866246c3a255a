# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The plant node `plant`: a MuJoCo simulation of the robot that the torque stream drives.

Thin ROS layer over `sim` (no rclpy there). The model: the URDF from the parameters
(robot_description, robot_description_file) or the controller's `~/robot_description` topic
(transient local), and the controller's `~/model_parameters` (chain, motor inertias -> armature,
gravity, rate_hz, locked joints). The input: the torque stream on `effort_topic`, a
sensor_msgs/JointState (effort = Q, stamped) or a std_msgs/Float64MultiArray (Q in
command_joints order, no stamp: sample k at t_0 + k / rate_hz). Each sample advances the
simulation to its stamp (`sim.simulate.Simulator`: simulation time follows the stamps, never
the wall clock), then `~/joint_states` (simulated q, q', applied effort) and `~/tip_pose`
(geometry_msgs/PoseStamped of the tip link in the base link frame) are published with the
sample's stamp. Parameters and the restart rule (first sample, a stamp not after the last, a
gap, a plan start): `control.plant_config`, defaults config/plant.yaml; see docs/sim.md.

Two threads, as the recorder: the executor runs the model inputs (latched topics, the plan,
the stream type detection); the effort subscription sits in a callback group it never runs,
and the take thread (`taken.TakeLoop`, the recorder's) wakes every TAKE_PERIOD_S, takes the
queued samples, simulates each and publishes the batch (outputs serialized with numpy,
`cdr_stream.FixedLayout`, the tip orientations converted at once); it polls the subscription's
QoS events once a second (a publisher offering incompatible QoS: one WARN). rclpy's executor
costs more per message than the simulation itself (10 RK4 steps of a 2-joint arm). The node
costs ~30 % of a core at 1 kHz here; when a sample is taken more than 0.1 s after it was sent
(a machine that does not give the node that), one WARN says it is behind and one INFO when it
caught up (`taken.QueueLag`).
"""
import sys
import threading
import time
import traceback

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from ..control.parameters import ConfigError
from ..control.plant_config import (ADVANCE, check_joint_counts, command_columns,
                                    default_parameters, description_parameter, DROP,
                                    FLOAT_ARRAY, float_array_stamp, JOINT_STATE, NODE_NAME,
                                    PARAMETERS, plant_config, PREFIXED_PARAMETERS, RESTART)
from ..core.errors import ModelError
from ..core.trajectory import matrix_quaternion
from ..recording.cdr import plan_first_stamp
from ..recording.model_parameters import ModelParameters, read_model_parameters
from ..sim.plant import plant_from_parameters, PlantError, route_warnings
from ..sim.simulate import Simulator
from ..stamps import join_ns
from .cdr_stream import FixedLayout
from .messages import stamp_ns, time_msg
from .node_main import spin_node, try_shutdown
from .parameters import declare, declare_prefixed, unknown_parameters
from .taken import QueueLag, take_queued, TakeLoop, TakenGroup

TAKE_PERIOD_S = 0.005   # the take thread's wake-up period (latency only: stamps drive physics)
TAKE_BATCH = 1000       # samples taken per wake-up at most (a backlog takes several)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


def _topic(controller, name):
    """Return the controller's topic NAME: CONTROLLER/NAME (relative: in the plant's namespace)."""
    return controller.rstrip('/') + '/' + name


class PlantNode(Node):
    """ROS shell of the plant: model inputs, the torque stream, the simulated state."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # MuJoCo's warnings (an unstable simulation) go to this node's log, not to a file.
        route_warnings(lambda text: self.get_logger().warning(f'MuJoCo: {text}',
                                                              throttle_duration_sec=1.0))
        values = declare(self, PARAMETERS, default_parameters())
        locked = declare_prefixed(self, 'locked_joint_positions',
                                  PREFIXED_PARAMETERS['locked_joint_positions'])
        unknown = unknown_parameters(self, PARAMETERS, PREFIXED_PARAMETERS)
        if unknown:
            self.get_logger().warning(unknown)
        self.config = config = plant_config(values, locked)
        self.kp, self.kd, self.q_init = config.kp, config.kd, config.initial_positions
        self.restart_rule = config.restart_rule()
        self.urdf = description_parameter(config)
        if self.urdf is not None and config.base_link and config.tip_link:
            # Given in full: a description MuJoCo refuses ends the node now (exit 2). Only
            # compiled: the motor inertias that may make it definite come with the controller's
            # ~/model_parameters.
            self._build(ModelParameters(config.base_link, config.tip_link),
                        require_definite=False)
        self.failure = None
        self.params = None
        self.plant = None
        self.sim = None
        self.plan_starts = set()
        self.dropped = 0
        self.samples = 0
        self.effort_type = None
        self.float_t0 = None
        self.effort_sub = None
        self.lock = threading.Lock()      # the plant and its simulator, for the take thread
        self.queue_lag = QueueLag('the plant')
        self.take_loop = TakeLoop('plant_take', TAKE_PERIOD_S, self._step, self._take_failed,
                                  self._taken_subscriptions)
        self.take_loop.start()
        depth = config.queue_depth
        stream = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_joints = self.create_publisher(JointState, '~/joint_states', stream)
        self.pub_tip = self.create_publisher(PoseStamped, '~/tip_pose', stream)
        self.stream_qos = stream
        controller = {name: self.resolve_topic_name(_topic(config.controller, name))
                      for name in ('model_parameters', 'planned_path', 'robot_description')}
        self.create_subscription(String, controller['model_parameters'],
                                 self.on_model_parameters, LATCHED)
        # Raw: only the first pose's stamp is read (rclpy would build every pose, 600 001 of a
        # 600 s plan, in Python).
        self.create_subscription(Path, controller['planned_path'], self.on_plan,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL),
                                 raw=True)
        if self.urdf is None:
            self.create_subscription(String, controller['robot_description'],
                                     self.on_description, LATCHED)
        if config.effort_topic_type == 'auto':
            self.type_timer = self.create_timer(0.1, self._detect_type)
        else:
            self._subscribe(config.effort_topic_type)
        self.get_logger().info(
            f'waiting for {controller["model_parameters"]}'
            + ('' if self.urdf is not None else f' and {controller["robot_description"]}')
            + f'; torque stream {self.resolve_topic_name(config.effort_topic)}')

    # ---------------------------------------------------------------- model inputs
    def on_description(self, msg):
        """Take the URDF of the controller's ~/robot_description (rebuild when it changes)."""
        if msg.data != self.urdf:
            self.urdf = msg.data
            self._maybe_build()

    def on_model_parameters(self, msg):
        """Take the controller's ~/model_parameters YAML (rebuild when it changes)."""
        try:
            params = read_model_parameters(msg.data)
        except ValueError as exc:
            self._fail(f'{self.config.controller}/model_parameters: unreadable ({exc})')
            return
        if params != self.params:
            self.params = params
            self._maybe_build()

    def _model_inputs(self, params):
        """Return the ~/model_parameters with this node's overrides applied."""
        config = self.config
        return params.replace(
            base_link=config.base_link or params.base_link,
            tip_link=config.tip_link or params.tip_link,
            locked_joint_positions={**params.locked_joint_positions,
                                    **config.locked_joint_positions})

    def _build(self, params, require_definite=True):
        """Return the Plant of self.urdf and params; raise ConfigError naming the problem."""
        try:
            return plant_from_parameters(self.urdf, self._model_inputs(params),
                                         self.config.substeps, self.config.integrator,
                                         require_definite)
        except (ModelError, PlantError) as exc:
            raise ConfigError(f'cannot build the plant: {exc}') from None

    def _maybe_build(self):
        if self.urdf is None or self.params is None:
            return
        try:
            plant = self._build(self.params)
            n = plant.n
            check_joint_counts(self.config, plant.joint_names)
            columns = command_columns(self.config, self.params.joint_names or plant.joint_names,
                                      plant.joint_names)
            sim = Simulator(plant, self.config.hold, self.kp, self.kd)
            layouts = _output_layouts(plant)
        except (ConfigError, PlantError) as exc:
            self._fail(str(exc))
            return
        with self.lock:
            self.plant, self.sim, self.layouts, self.columns = plant, sim, layouts, columns
            self._names = None
        restored = (f'; inertials written after compiling: {", ".join(plant.restored)}'
                    if plant.restored else '')
        self.get_logger().info(
            f'plant: {plant.chain.name}, {n} joints {list(plant.joint_names)}, '
            f'{plant.chain.base_link} -> {plant.chain.tip_link}, {self.config.integrator} '
            f'steps <= {plant.max_step_s * 1e3:.4g} ms, hold {self.config.hold}, '
            f'kp {self.kp.tolist() or 0}, kd {self.kd.tolist() or 0}, gravity '
            f'{plant.chain.gravity.tolist()}{restored}')

    def _fail(self, reason):
        """Stop the node with a reason (main prints it on one line and exits 2)."""
        if self.failure is None:
            self.failure = reason
            try_shutdown(self.context)

    # ---------------------------------------------------------------- the stream
    def _detect_type(self):
        topic = self.resolve_topic_name(self.config.effort_topic)
        types = dict(self.get_topic_names_and_types()).get(topic, [])
        known = [t for t in types if t in (JOINT_STATE, FLOAT_ARRAY)]
        if known:
            self.type_timer.cancel()
            self._subscribe(known[0])

    def _subscribe(self, type_name):
        if type_name == FLOAT_ARRAY and (np.any(self.kp) or np.any(self.kd)):
            self._fail('parameter kp/kd: the PD needs the planned q, dq of each sample, which '
                       f'a {FLOAT_ARRAY} stream does not carry (use a {JOINT_STATE} stream)')
            return
        self.effort_type = type_name
        if type_name == FLOAT_ARRAY:
            with self.lock:
                self.plan_starts.clear()
        cls = JointState if type_name == JOINT_STATE else Float64MultiArray
        # Taken by the take thread (no executor runs it); it polls the QoS events too, so the
        # default incompatible-QoS warning is logged.
        self.effort_sub = self.create_subscription(cls, self.config.effort_topic, _ignore,
                                                   self.stream_qos,
                                                   callback_group=TakenGroup())
        topic = self.resolve_topic_name(self.config.effort_topic)
        self.get_logger().info(f'torque stream: {topic} ({type_name})')

    def _taken_subscriptions(self):
        return [] if self.effort_sub is None else [self.effort_sub]

    def _take_failed(self, exc):
        """End the node at a failure of the take thread (unless it is shutting down)."""
        if self.context.ok() and not self.take_loop.stop_requested:
            self.get_logger().debug(traceback.format_exc())
            self._fail(f'internal error in the take thread: {type(exc).__name__}: {exc}')

    def _step(self):
        """Take up to TAKE_BATCH queued samples, simulate and publish them; True: more queued."""
        sub = self.effort_sub
        if sub is None:
            return False
        taken = take_queued(sub, TAKE_BATCH)
        if taken is None:     # the node is being destroyed
            self.take_loop.finish()
            return False
        sample = self.on_joint_state if self.effort_type == JOINT_STATE else self.on_float_array
        with self.lock:
            self._publish([out for out in (sample(msg) for msg, _ in taken) if out is not None])
        if taken:
            # The oldest sample of the batch waited longest: sent then, its output out now.
            said = self.queue_lag.update(taken[0][1]['source_timestamp'], time.time_ns())
            # Two call sites: rclpy's logger refuses two severities from one.
            if said is not None and said[0] == 'warn':
                self.get_logger().warning(said[1])
            elif said is not None:
                self.get_logger().info(said[1])
        return len(taken) == TAKE_BATCH

    def stop(self):
        """Stop the take thread and wait for it."""
        self.take_loop.stop(5.0)

    def on_plan(self, data):
        """Remember the first stamp of each plan (sync_on_plan); data: a serialized Path."""
        try:
            first = plan_first_stamp(data)
        except ValueError:      # not a nav_msgs/Path the controller would send: no plan start
            return
        # Only a JointState stream with sync_on_plan uses them (a Float64MultiArray has no
        # stamps to meet them).
        if first is not None and self.config.sync_on_plan and self.effort_type != FLOAT_ARRAY:
            with self.lock:
                self.plan_starts.add(first)

    def on_joint_state(self, msg):
        """Advance the plant to a JointState sample (effort = Q); its PlantSample, or None."""
        if self.sim is None:
            return
        t = stamp_ns(msg.header.stamp)
        index = self._name_index(msg)
        if index is None or len(msg.effort) != len(msg.name):
            self._drop(f'a JointState without the chain joints {list(self.plant.joint_names)} '
                       'or without effort')
            return
        effort = np.asarray(msg.effort, dtype=float)[index]
        q = np.asarray(msg.position, dtype=float)[index] if len(msg.position) == len(
            msg.name) else None
        dq = np.asarray(msg.velocity, dtype=float)[index] if len(msg.velocity) == len(
            msg.name) else None
        step = self.restart_rule.step(self.sim.t_ns, t, t in self.plan_starts, q is not None)
        if step.action == DROP:
            self._drop(step.why)
            return
        self.plan_starts.discard(t)
        if step.action == RESTART:
            if step.from_initial:
                return self._restart(step, t, self.q_init, None, effort, q, dq)
            return self._restart(step, t, q, dq, effort, q, dq)
        if step.action != ADVANCE:       # NO_POSITION
            self._drop(step.why)
            return
        return self._advance(t, effort, q, dq)

    def on_float_array(self, msg):
        """Advance the plant to the next Float64MultiArray sample (Q in command_joints order)."""
        if self.sim is None:
            return
        columns, count = self.columns
        if len(msg.data) != count:
            self._drop(f'a Float64MultiArray of {len(msg.data)} values, expected {count}')
            return
        effort = np.asarray(msg.data, dtype=float)[columns]
        if not self.sim.started:
            self.float_t0 = self.get_clock().now().nanoseconds
            self.float_k = 0
            q0 = self.q_init if self.q_init.size else np.clip(
                np.zeros(self.plant.n), self.plant.chain.lower, self.plant.chain.upper)
            return self._restart(None, self.float_t0, q0, None, effort, None, None)
        self.float_k += 1
        t = float_array_stamp(self.float_t0, self.float_k, self.params.rate_hz)
        return self._advance(t, effort, None, None)

    def _name_index(self, msg):
        names = tuple(msg.name)
        if getattr(self, '_names', None) != names:
            try:
                self._index = np.array([names.index(j) for j in self.plant.joint_names])
            except ValueError:
                self._index = None
            self._names = names
        return self._index

    def _restart(self, step, t, q0, dq0, effort, q_ref, dq_ref):
        """Restart the simulation at t (step: the rule's `Step`; None: a first sample)."""
        line = step.log_line(t) if step is not None else ''
        if line:
            self.get_logger().info(line)
        try:
            return self.sim.reset(t, q0, dq0, effort, q_ref, dq_ref)
        except PlantError as exc:
            self._drop(str(exc))
            return None

    def _advance(self, t, effort, q_ref, dq_ref):
        try:
            return self.sim.advance(t, effort, q_ref, dq_ref)
        except PlantError as exc:        # diverged: restart at the next sample
            self.get_logger().error(f'{exc}; the plant restarts at the next sample')
            self.sim = Simulator(self.plant, self.config.hold, self.kp, self.kd)
            return None

    def _drop(self, what):
        self.dropped += 1
        if self.dropped == 1 or self.dropped % 1000 == 0:
            self.get_logger().warning(f'ignored {what} ({self.dropped} ignored so far)')

    def _publish(self, outs):
        """
        Publish PlantSamples: all rows serialized at once with numpy (`cdr_stream.FixedLayout`).

        The tip orientations of the batch are converted to quaternions in one call.
        """
        if not outs:
            return
        self.samples += len(outs)
        joints, tip = self.layouts
        t = np.array([[out.t_ns] for out in outs])
        values = np.array([np.concatenate([out.q, out.dq, out.effort]) for out in outs])
        pose = np.concatenate([np.array([out.tip_x for out in outs]),
                               matrix_quaternion(np.array([out.tip_R for out in outs]))], axis=1)
        for joint_row, tip_row in zip(joints.encode(values, t), tip.encode(pose, t)):
            self.pub_joints.publish(joint_row.tobytes())
            self.pub_tip.publish(tip_row.tobytes())


def _ignore(*_):
    pass


def _output_layouts(plant):
    """Return the CDR layouts of ~/joint_states (q, dq, effort) and ~/tip_pose (x, quat)."""
    n, names, base = plant.n, list(plant.joint_names), plant.chain.base_link

    def joint_state(values, times):
        msg = JointState(name=names, position=values[:n], velocity=values[n:2 * n],
                         effort=values[2 * n:3 * n])
        msg.header.stamp = time_msg(join_ns(*times[0]))
        return msg

    def tip_pose(values, times):
        msg = PoseStamped()
        msg.header.stamp = time_msg(join_ns(*times[0]))
        msg.header.frame_id = base
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in values)
        return msg

    return FixedLayout(joint_state, 3 * n), FixedLayout(tip_pose, 7)


def main(args=None):
    """Run the node: `ros2 run primary_controller plant_node [--ros-args ...]`."""
    code, node = spin_node(NODE_NAME, PlantNode, SingleThreadedExecutor, args,
                           errors=((ConfigError, 2, ''),))
    if code is not None:
        return code
    if node is not None and node.failure:
        print(f'[{NODE_NAME}] {node.failure}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
