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
sample's stamp. Parameters: config/plant.yaml; see docs/sim.md.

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

from ..control.parameters import (config_defaults, ConfigError, finite_number, number_list,
                                  ParamSpec, string_list)
from ..control.robot_description import read_description
from ..core.errors import ModelError
from ..core.trajectory import matrix_quaternion
from ..recording.cdr import plan_first_stamp
from ..recording.model_parameters import ModelParameters, read_model_parameters
from ..sim.plant import INTEGRATORS, plant_from_parameters, PlantError, route_warnings
from ..sim.simulate import HOLDS, Simulator
from ..stamps import join_ns
from .cdr_stream import FixedLayout
from .messages import stamp_ns, time_msg
from .node_main import spin_node
from .parameters import declare, declare_prefixed, unknown_parameters
from .taken import QueueLag, take_queued, TakeLoop, TakenGroup

NODE_NAME = 'plant'
DEFAULTS_FILE = 'plant.yaml'
JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT_ARRAY = 'std_msgs/msg/Float64MultiArray'
EFFORT_TYPES = ('auto', JOINT_STATE, FLOAT_ARRAY)
TAKE_PERIOD_S = 0.005   # the take thread's wake-up period (latency only: stamps drive physics)
TAKE_BATCH = 1000       # samples taken per wake-up at most (a backlog takes several)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)

# Every parameter, in one place; config/plant.yaml holds the defaults, one to one.
PARAMETERS = (
    ParamSpec('robot_description',
              "URDF text of the plant; wins over robot_description_file; '' (both) = the "
              "controller's ~/robot_description topic"),
    ParamSpec('robot_description_file',
              "URDF file path or package://pkg/path (.xacro expanded); '' = robot_description "
              "or the controller's ~/robot_description topic"),
    ParamSpec('xacro_arguments',
              'NAME:=VALUE arguments of a .xacro robot_description_file; [] for none',
              array='string'),
    ParamSpec('base_link', "first link of the chain; '' = the controller's"),
    ParamSpec('tip_link', "link of the simulated tip pose; '' = the controller's"),
    ParamSpec('controller',
              'the controller node whose ~/model_parameters and ~/planned_path are read'),
    ParamSpec('effort_topic', 'the torque stream (JointState effort or Float64MultiArray)'),
    ParamSpec('effort_topic_type', 'message type of effort_topic; auto = as published',
              choices=EFFORT_TYPES),
    ParamSpec('command_joints',
              "joint order of a Float64MultiArray stream; [] = the controller's",
              array='string'),
    ParamSpec('kp', 'joint PD proportional gains around the feedforward; [] = zeros',
              array='double'),
    ParamSpec('kd', 'joint PD derivative gains around the feedforward; [] = zeros',
              array='double'),
    ParamSpec('hold', 'effort between two samples: linear or zero (held)', choices=HOLDS),
    ParamSpec('substeps', 'integration steps per sample period at most', low=1, high=1000),
    ParamSpec('integrator', 'MuJoCo integrator', choices=tuple(INTEGRATORS)),
    ParamSpec('initial_positions',
              'state at the first sample, one per joint; [] = the first JointState',
              array='double'),
    ParamSpec('sync_on_plan',
              "set the plant to each plan's first sample state (JointState streams)"),
    ParamSpec('max_gap_s', 'a longer gap between samples restarts the plant at the new one (s)',
              low=0.0, high=86400.0),
    ParamSpec('queue_depth', 'history depth of the effort subscription and the outputs',
              low=1, high=1000000),
)
PREFIXED_PARAMETERS = {
    'locked_joint_positions':
        "position (rad or m) of a joint off the chain; default: the controller's",
}


def default_parameters():
    """Return the default parameter values: the ros__parameters of config/plant.yaml."""
    return config_defaults(DEFAULTS_FILE, NODE_NAME)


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
        self.values = values = declare(self, PARAMETERS, default_parameters())
        self.locked = declare_prefixed(self, 'locked_joint_positions',
                                       PREFIXED_PARAMETERS['locked_joint_positions'])
        unknown = unknown_parameters(self, PARAMETERS, PREFIXED_PARAMETERS)
        if unknown:
            self.get_logger().warning(unknown)
        self.kp = number_list('kp', values['kp'] or [])
        self.kd = number_list('kd', values['kd'] or [])
        self.q_init = number_list('initial_positions', values['initial_positions'] or [])
        self.command_joints = string_list('command_joints', values['command_joints'])
        self.max_gap_ns = int(finite_number('max_gap_s', values['max_gap_s']) * 1e9)
        if not values['controller'].strip('/'):
            raise ConfigError("parameter controller='': expected the controller node's name")
        if not values['effort_topic']:
            raise ConfigError("parameter effort_topic='': expected a topic name")
        self.urdf = self._urdf_parameter()
        if self.urdf is not None and values['base_link'] and values['tip_link']:
            # Given in full: a description MuJoCo refuses ends the node now (exit 2). Only
            # compiled: the motor inertias that may make it definite come with the controller's
            # ~/model_parameters.
            self._build(ModelParameters(values['base_link'], values['tip_link']),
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
        depth = int(values['queue_depth'])
        stream = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_joints = self.create_publisher(JointState, '~/joint_states', stream)
        self.pub_tip = self.create_publisher(PoseStamped, '~/tip_pose', stream)
        self.stream_qos = stream
        controller = {name: self.resolve_topic_name(_topic(values['controller'], name))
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
        if values['effort_topic_type'] == 'auto':
            self.type_timer = self.create_timer(0.1, self._detect_type)
        else:
            self._subscribe(values['effort_topic_type'])
        self.get_logger().info(
            f'waiting for {controller["model_parameters"]}'
            + ('' if self.urdf is not None else f' and {controller["robot_description"]}')
            + f'; torque stream {self.resolve_topic_name(values["effort_topic"])}')

    # ---------------------------------------------------------------- model inputs
    def _urdf_parameter(self):
        """Return the URDF text given by parameters, or None (then: the topic)."""
        v = self.values
        arguments = string_list('xacro_arguments', v['xacro_arguments'])
        try:
            if v['robot_description']:
                return v['robot_description']
            if v['robot_description_file']:
                return read_description(v['robot_description_file'], arguments)
        except ModelError as exc:
            raise ConfigError(f'parameter {exc}') from None
        return None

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
            self._fail(f'{self.values["controller"]}/model_parameters: unreadable ({exc})')
            return
        if params != self.params:
            self.params = params
            self._maybe_build()

    def _model_inputs(self, params):
        """Return the ~/model_parameters with this node's overrides applied."""
        return params.replace(
            base_link=self.values['base_link'] or params.base_link,
            tip_link=self.values['tip_link'] or params.tip_link,
            locked_joint_positions={**params.locked_joint_positions, **self.locked})

    def _build(self, params, require_definite=True):
        """Return the Plant of self.urdf and params; raise ConfigError naming the problem."""
        try:
            return plant_from_parameters(self.urdf, self._model_inputs(params),
                                         int(self.values['substeps']),
                                         self.values['integrator'], require_definite)
        except (ModelError, PlantError) as exc:
            raise ConfigError(f'cannot build the plant: {exc}') from None

    def _maybe_build(self):
        if self.urdf is None or self.params is None:
            return
        try:
            plant = self._build(self.params)
            n = plant.n
            for name, value in (('kp', self.kp), ('kd', self.kd),
                                ('initial_positions', self.q_init)):
                if value.size not in (0, n):
                    raise ConfigError(f'parameter {name}={value.tolist()}: expected {n} values '
                                      f'(joints {list(plant.joint_names)}) or []')
            columns = self._command_columns(plant)
            sim = Simulator(plant, self.values['hold'], self.kp, self.kd)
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
            f'{plant.chain.base_link} -> {plant.chain.tip_link}, {self.values["integrator"]} '
            f'steps <= {plant.max_step_s * 1e3:.4g} ms, hold {self.values["hold"]}, '
            f'kp {self.kp.tolist() or 0}, kd {self.kd.tolist() or 0}, gravity '
            f'{plant.chain.gravity.tolist()}{restored}')

    def _command_columns(self, plant):
        """Return, per chain joint, its index in a Float64MultiArray sample."""
        order = self.command_joints or list(self.params.joint_names or plant.joint_names)
        missing = [j for j in plant.joint_names if j not in order]
        if missing:
            raise ConfigError(f'parameter command_joints={order!r}: joints {missing} of the '
                              'chain are missing')
        return np.array([order.index(j) for j in plant.joint_names]), len(order)

    def _fail(self, reason):
        """Stop the node with a reason (main prints it on one line and exits 2)."""
        if self.failure is None:
            self.failure = reason
            self.context.try_shutdown()

    # ---------------------------------------------------------------- the stream
    def _detect_type(self):
        topic = self.resolve_topic_name(self.values['effort_topic'])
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
        self.effort_sub = self.create_subscription(cls, self.values['effort_topic'], _ignore,
                                                   self.stream_qos,
                                                   callback_group=TakenGroup())
        topic = self.resolve_topic_name(self.values['effort_topic'])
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
        if first is not None and self.values['sync_on_plan'] and self.effort_type != FLOAT_ARRAY:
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
        restart = ''
        if not self.sim.started:
            restart = 'first sample'
        elif t <= self.sim.t_ns:
            self._drop(f'a sample stamped {t} ns, not after the last one ({self.sim.t_ns} ns)')
            return
        elif t - self.sim.t_ns > self.max_gap_ns:
            restart = f'gap of {(t - self.sim.t_ns) * 1e-9:.3f} s'
        elif self.values['sync_on_plan'] and t in self.plan_starts and q is not None:
            restart = 'plan start'
        self.plan_starts.discard(t)
        if restart:
            q0 = self.q_init if (self.q_init.size and restart == 'first sample') else q
            if q0 is None:
                self._drop('a first JointState without position (set initial_positions)')
                return
            return self._restart(restart, t, q0, dq if q0 is q else None, effort, q, dq)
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
            return self._restart('first sample', self.float_t0, q0, None, effort, None, None)
        self.float_k += 1
        t = self.float_t0 + int(round(self.float_k * 1e9 / self.params.rate_hz))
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

    def _restart(self, why, t, q0, dq0, effort, q_ref, dq_ref):
        if why != 'first sample':
            self.get_logger().info(f"{why} at {t} ns: plant state set to the sample's q, dq")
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
            self.sim = Simulator(self.plant, self.values['hold'], self.kp, self.kd)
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
