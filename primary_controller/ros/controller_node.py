"""
The primary_controller node: ~/plan_trajectory service and the fixed-rate effort stream.

A thin shell: parameters -> `controller_config` (the model), requests -> `plan_request` -> the
core planner, plans -> serialized samples (`cdr_stream`) -> the stream process
(`stream_link`, `stream_process`), which publishes them on its deadlines. Interfaces:
docs/interfaces.md and the README.
"""
import ctypes
import gc
import sys
import threading
import time
import traceback

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.errors import PlanRejected
from ..core.inverse_geometry import structural_rank
from ..core.planner import holding_torque, plan_line, PlannerSettings, tip_pose
from ..core.sizing import motor_sizing
from ..core.trajectory import matrix_quaternion, sample_count
from ..core.urdf_reduction import describe_reduction
from ..recording.model_parameters import model_parameters_yaml
from ..stamps import format_ns
from .cdr_stream import FixedLayout, PathLayout, TrajectoryLayout
from .controller_config import (default_parameters, load_config, NODE_NAME, PARAMETERS,
                                PREFIXED_PARAMETERS)
from .node_main import spin_node
from .parameters import ConfigError, declare, declare_prefixed
from .plan_request import clip, orientations, parse_request, PathResponse
from .stream import busy_message
from .stream_link import SharedRows, StreamLink, StreamLost

STREAM_DEPTH = 1000   # history of the stream publishers (reliable, volatile)
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
BIG_PLAN = 100_000    # samples: after a request this long, memory is handed back to the OS
RESPONSE_BYTES_PER_POSE = 500   # a PoseStamped of the response, in Python and converted


def sample_layouts(model):
    """Return the CDR layouts of a JointState and a dynamics JointTrajectory sample."""
    n, names, base = model.n, list(model.joint_names), model.base_link

    def joint_state(values, times):
        msg = JointState(name=names, position=values[:n], velocity=values[n:2 * n],
                         effort=values[2 * n:3 * n])
        msg.header.stamp = Time(sec=times[0][0], nanosec=times[0][1])
        return msg

    def dynamics(values, times):
        msg = JointTrajectory(joint_names=names)
        msg.header.stamp = Time(sec=times[0][0], nanosec=times[0][1])
        msg.header.frame_id = base
        rel = Duration(sec=times[1][0], nanosec=times[1][1])
        state = JointTrajectoryPoint(positions=values[:n], velocities=values[n:2 * n],
                                     accelerations=values[2 * n:3 * n],
                                     effort=values[3 * n:4 * n], time_from_start=rel)
        terms = [JointTrajectoryPoint(effort=values[(4 + i) * n:(5 + i) * n],
                                      time_from_start=rel) for i in range(4)]
        msg.points = [state] + terms
        return msg

    return FixedLayout(joint_state, 3 * n, 1), FixedLayout(dynamics, 8 * n, 2)


def _effort_layout(count):
    """Return the CDR layout of a std_msgs/Float64MultiArray of count efforts (no stamp)."""
    return FixedLayout(lambda values, times: Float64MultiArray(data=values), count, 0)


class PrimaryController(Node):
    """ROS shell: parameters, the plan services, the stream process and diagnostics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        values = declare(self, PARAMETERS, default_parameters())
        prefixed = {prefix: declare_prefixed(self, prefix, description)
                    for prefix, description in PREFIXED_PARAMETERS.items()}
        if self.get_parameter('use_sim_time').value:
            raise ConfigError('parameter use_sim_time=true: not supported (the stream is timed '
                              'by the system clock)')
        self.config = load_config(values.__getitem__, prefixed.get)
        self.model = self.config.model
        self.rate_hz = self.config.rate_hz
        self.period_ns = 1e9 / self.rate_hz
        self.rank = structural_rank(self.model)
        self.layouts = list(sample_layouts(self.model))
        self.effort_topic = values['effort_command_topic']
        self.command_order = list(self.config.command_order)
        if self.effort_topic:
            self.layouts.append(_effort_layout(len(self.command_order)))
        # What the node keeps per planned sample besides the planner's arrays: the value rows,
        # their serialized rows and the response's pose (a 120 s check of the paper arm peaked
        # at ~1.5 kB per sample in all, planner included).
        self.bytes_per_sample = (88 * self.model.n + sum(len(layout.template)
                                                         for layout in self.layouts)
                                 + RESPONSE_BYTES_PER_POSE)
        self.path_layout = PathLayout(self.model.base_link)
        self.path_response = PathResponse(self.model.base_link)
        self.stream_failure = None
        # Status names on /diagnostics: 'primary_controller: ...', 'left/primary_controller: ...'
        self.status_name = self.get_fully_qualified_name().lstrip('/')
        self.request_samples = 0   # of the request being answered (services run one at a time)
        self.release_memory = False
        self.lock = threading.Lock()   # the held configuration and the counters
        self.held_q = self.config.initial_positions.copy()
        self.counts = {'accepted': 0, 'rejected': 0}

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST)
        self.pub_description = self.create_publisher(String, 'robot_description', latched)
        self.pub_path = self.create_publisher(Path, '~/planned_path', latched)
        self.trajectory_stride = values['joint_trajectory_stride']
        self.pub_trajectory = None
        if values['joint_trajectory_topic']:
            self.trajectory_layout = TrajectoryLayout(self.model.joint_names, self.model.base_link)
            self.pub_trajectory = self.create_publisher(
                JointTrajectory, values['joint_trajectory_topic'],
                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_diag = self.create_publisher(
            DiagnosticArray, '/diagnostics',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_description.publish(String(data=self.config.urdf))
        # What the URDF cannot carry, so that a recording is self-contained (compare_run).
        self.pub_model = self.create_publisher(String, '~/model_parameters', latched)
        self.pub_model.publish(String(data=model_parameters_yaml(self.model, self.rate_hz)))
        self.stream = self._start_stream(values)
        # Every caller gets an answer: the default service QoS keeps the last 10 requests only.
        self.create_service(GetPlan, '~/plan_trajectory', self.on_plan, qos_profile=SERVICE_QOS)
        self.create_service(GetPlan, '~/check_trajectory', self.on_check,
                            qos_profile=SERVICE_QOS)
        self.create_service(Trigger, '~/reset', self.on_reset, qos_profile=SERVICE_QOS)
        self.create_timer(1.0, self.publish_status)
        self._warm_up()
        for note in self.model.notes:
            self.get_logger().warning(f'robot description: {note}')
        reduction = describe_reduction(self.model)
        if reduction:
            self.get_logger().info(reduction)
        x, _ = tip_pose(self.model, self.config.initial_positions)
        self.get_logger().info(
            f'{self.model.name}: {self.model.n} joints {list(self.model.joint_names)}, '
            f'{self.model.base_link} -> {self.model.tip_link}, {self.rate_hz:g} Hz; end effector '
            f'at ({x[0]:.6g}, {x[1]:.6g}, {x[2]:.6g}) m; stream process pid {self.stream.pid} '
            f'({self.stream.ready["realtime"]})')

    def _start_stream(self, values):
        """Start the stream process: node <name>_stream, the stream topics as resolved here."""
        topics = [(self.resolve_topic_name('joint_states'), 'sensor_msgs/msg/JointState',
                   STREAM_DEPTH),
                  (self.resolve_topic_name('~/dynamics'), 'trajectory_msgs/msg/JointTrajectory',
                   STREAM_DEPTH)]
        if self.effort_topic:
            topics.append((self.resolve_topic_name(self.effort_topic),
                           'std_msgs/msg/Float64MultiArray', STREAM_DEPTH))
        config = {
            'node_name': f'{self.get_name()}_stream', 'namespace': self.get_namespace(),
            'topics': topics, 'period_ns': self.period_ns,
            'row_sizes': [len(layout.template) for layout in self.layouts],
            'stamp_offsets': [_stamp_offsets(layout) for layout in self.layouts],
            'hold': self._hold_rows(self.config.initial_positions),
            'spin_margin_ns': int(min(values['spin_margin_us'] * 1e3, self.period_ns / 4)),
            'realtime': {'priority': values['realtime_priority'],
                         'lock_memory': values['lock_memory'],
                         'cpu_affinity': self.config.cpu_affinity},
            'log_level': _log_level(self.get_logger()),
        }
        try:
            return StreamLink(config, self._on_stream_lost)
        except StreamLost as exc:
            raise StreamStartError(str(exc)) from None

    def _warm_up(self):
        """
        Plan a zero-length line once, so that the first request finds the kernels compiled.

        Compiling a model's kernels takes a few ms for 2 joints, ~0.1 s for 6; the response is
        serialized once too.
        """
        q = self.config.initial_positions
        x, R = tip_pose(self.model, q)
        try:
            plan = plan_line(self.model, q, x, x, 10.0 / self.rate_hz,
                             PlannerSettings(rate_hz=self.rate_hz), R, R, self.rank)
            rel = self._offsets_ns(len(plan.t))
            self._plan_rows(plan, rel, shared=False)
            # rclpy loads the conversion functions of Path's nested types on first use (~25 ms).
            response = GetPlan.Response(plan=self.path_response.message(
                plan.x, matrix_quaternion(plan.R), rel))
            serialize_message(response)
        except PlanRejected as exc:   # e.g. initial_positions at a singularity: say so
            self.get_logger().warning(f'warm-up plan at initial_positions rejected: {exc}')

    # ---------------------------------------------------------------- the stream process
    def _on_stream_lost(self, reason):
        """Report the unasked end of the stream process on /diagnostics and stop (exit 1)."""
        self.stream_failure = reason
        message = f'{reason}: no torque stream; the controller stops'
        self.get_logger().error(message)
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=f'{self.status_name}: stream',
                                  message=message, hardware_id=self.model.name)
        try:
            self.pub_diag.publish(DiagnosticArray(header=self._header_now(), status=[status]))
            self.pub_diag.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
        except Exception:   # the context is shutting down already
            pass
        self.context.try_shutdown()

    def _hold_rows(self, q):
        """Return the bytes, per topic, of the sample that holds q: q' = 0, torque G(q)."""
        n = self.model.n
        q = np.array(q, dtype=float)
        G = holding_torque(self.model, q)[None]
        values = self._topic_values(q[None], np.zeros((1, n)), np.zeros((1, n)), G, G * 0, G * 0,
                                    G * 0, G)
        zero = np.zeros((1, 2), dtype=np.int64)
        return [layout.encode(v, zero[:, :len(layout.time_offsets)]).tobytes()
                for layout, v in zip(self.layouts, values)]

    def _topic_values(self, q, dq, ddq, Q, inertial, coriolis, centrifugal, gravity):
        """Return the (N, width) float values of each stream topic's samples."""
        values = [np.concatenate([q, dq, Q], axis=1),
                  np.concatenate([q, dq, ddq, Q, inertial, coriolis, centrifugal, gravity],
                                 axis=1)]
        if self.effort_topic:
            values.append(Q[:, self.command_order])
        return values

    def _offsets_ns(self, n):
        return np.round(np.arange(n) * self.period_ns).astype(np.int64)

    def _plan_rows(self, plan, rel, shared=True):
        """
        Return the plan's serialized samples per topic (`SharedRows` if shared, else arrays).

        Times from the start (rel, ns per sample) are written; header stamps are written by the
        stream process when it publishes a sample.
        """
        T = plan.terms
        values = self._topic_values(plan.q, plan.dq, plan.ddq, T.Q, T.inertial, T.coriolis,
                                    T.centrifugal, T.gravity)
        times = [np.repeat(rel[:, None], len(layout.time_offsets), axis=1)
                 for layout in self.layouts]
        if not shared:
            return [layout.encode(v, t) for layout, v, t in zip(self.layouts, values, times)]
        out = []
        try:
            for layout, v, t in zip(self.layouts, values, times):
                out.append(SharedRows(len(rel), len(layout.template)))
                layout.encode(v, t, out[-1].rows)
        except BaseException:
            for rows in out:
                rows.close()
            raise
        return out

    # ---------------------------------------------------------------- services
    def on_plan(self, request, response):
        """Handle ~/plan_trajectory (nav_msgs/srv/GetPlan); see the README for the contract."""
        return self._answer('plan_trajectory', self._execute, request, response)

    def on_check(self, request, response):
        """Handle ~/check_trajectory: plan and check as ~/plan_trajectory, never execute."""
        return self._answer('check_trajectory', self._check, request, response)

    def _answer(self, service, handler, request, response):
        """
        Run a plan service handler; a rejection, or any failure, is an empty plan and a reason.

        No request ends the process: MemoryError and errors of the code itself are answered
        too (and logged with their traceback at debug level).
        """
        self.request_samples = 0
        try:
            return handler(request, response)
        except PlanRejected as exc:
            reason = str(exc)
        except MemoryError:
            reason = ('out of memory while planning: lower max_plan_memory_mb, shorten the '
                      'duration or lower rate_hz')
        except Exception as exc:   # a bug: say it, keep streaming, keep serving
            self.get_logger().debug(traceback.format_exc())
            reason = f'internal error: {type(exc).__name__}: {clip(str(exc), 200)}'
        finally:
            # The response is sent after this returns: memory is handed back at the next status.
            self.release_memory |= self.request_samples >= BIG_PLAN
        self._reject(reason, service)
        response.plan = Path()
        return response

    def _execute(self, request, response):
        """Plan, hand over, answer."""
        t0 = time.perf_counter()
        plan, requested_start = self._plan(request)
        t1 = time.perf_counter()
        lead_ns = int(self.get_parameter('start_delay').value * 1e9)
        rel = self._offsets_ns(len(plan.t))
        t_start = self.stream.offer(self._plan_rows(plan, rel), requested_start, lead_ns,
                                    self._hold_rows(plan.q[-1]))
        with self.lock:
            self.held_q = plan.q[-1].copy()
            self.counts['accepted'] += 1
        t2 = time.perf_counter()
        stamps = t_start + rel
        quat = matrix_quaternion(plan.R)
        self.pub_path.publish(self.path_layout.encode(plan.x, quat, stamps, stamps[0]))
        if self.pub_trajectory is not None:
            self.pub_trajectory.publish(self._trajectory_bytes(plan, rel, t_start))
        response.plan = self.path_response.message(plan.x, quat, stamps)
        sizing = motor_sizing(plan.t, plan.dq, plan.terms.Q)
        self.get_logger().info(
            f'accepted: {len(plan.t)} samples at {self.rate_hz:g} Hz, {plan.duration:.6g} s from '
            f't_start = {format_ns(t_start)} s (ROS time); {self._peaks(sizing)}'
            + ''.join(f'; {note}' for note in plan.notes)
            + f'; planned in {(t1 - t0) * 1e3:.1f} ms, handed over in {(t2 - t1) * 1e3:.1f} ms, '
            f'answered after {(time.perf_counter() - t0) * 1e3:.1f} ms')
        return response

    def _check(self, request, response):
        """Plan and check, answer without executing."""
        t0 = time.perf_counter()
        plan, requested_start = self._plan(request)
        t1 = time.perf_counter()
        rel = self._offsets_ns(len(plan.t))
        self._plan_rows(plan, rel, shared=False)   # the same work as an accepted plan, dropped
        t_start = requested_start or self.get_clock().now().nanoseconds
        response.plan = self.path_response.message(plan.x, matrix_quaternion(plan.R),
                                                   t_start + rel)
        sizing = motor_sizing(plan.t, plan.dq, plan.terms.Q)
        summary = f'check passed: {len(plan.t)} samples, {plan.duration:.6g} s'
        self._publish_sizing(summary, sizing)
        self.get_logger().info(f'{summary}; {self._peaks(sizing)}'
                               + ''.join(f'; {note}' for note in plan.notes)
                               + f'; planned in {(t1 - t0) * 1e3:.1f} ms, answered after '
                               f'{(time.perf_counter() - t0) * 1e3:.1f} ms')
        return response

    def _peaks(self, sizing):
        """Return the peaks of a motion for a log line: |Q|, |q'|, |Q q'| per joint."""
        names = self.model.joint_names
        return '; '.join(
            f'{label} = ' + ', '.join(f'{name} {v:.6g}' for name, v in zip(names, values))
            for label, values in (('peak |Q|', sizing.peak_torque),
                                  ("peak |q'|", sizing.peak_speed),
                                  ("peak |Q q'| (W)", sizing.peak_power)))

    def _publish_sizing(self, message, sizing):
        """Publish a check's motor sizing on /diagnostics: JOINT.FIGURE values, level OK."""
        values = [KeyValue(key=f'{row["joint"]}.{key}', value=f'{value:.6g}')
                  for row in sizing.rows(self.model.joint_names)
                  for key, value in row.items() if key != 'joint']
        status = DiagnosticStatus(level=DiagnosticStatus.OK,
                                  name=f'{self.status_name}: check_trajectory', message=message,
                                  hardware_id=self.model.name, values=values)
        self.pub_diag.publish(DiagnosticArray(header=self._header_now(), status=[status]))

    def _trajectory_bytes(self, plan, rel, t_start):
        """Return the plan as a serialized JointTrajectory (every stride-th sample, the last)."""
        keep = np.arange(0, len(plan.t), self.trajectory_stride)
        if keep[-1] != len(plan.t) - 1:
            keep = np.append(keep, len(plan.t) - 1)
        from_start = rel[keep]
        return self.trajectory_layout.encode(plan.q[keep], plan.dq[keep], plan.ddq[keep],
                                             plan.terms.Q[keep], from_start, t_start)

    def busy_reason(self):
        """Return why a new plan cannot start now ('' when idle), from the stream's status."""
        end_ns = self.stream.status.active_end_ns()
        return busy_message(end_ns) if end_ns else ''

    def _plan(self, request):
        """Return (the checked plan of a request, its requested start ns); PlanRejected."""
        line = parse_request(request, self.model.base_link, self.get_clock().now().nanoseconds,
                             self.get_parameter('max_start_delay').value)
        busy = self.busy_reason()
        if busy:
            raise PlanRejected(busy)
        self.request_samples = sample_count(line.duration, self.rate_hz)
        with self.lock:
            q_now = self.held_q.copy()
        R0 = R1 = None
        if self.model.task_dim == 6:
            R0, R1 = orientations(line, tip_pose(self.model, q_now)[1])
        p = self.get_parameter
        settings = PlannerSettings(
            rate_hz=self.rate_hz, start_tolerance=p('start_tolerance').value,
            max_duration=p('max_duration').value,
            singularity_threshold=p('singularity_threshold').value,
            max_memory_bytes=p('max_plan_memory_mb').value * 2 ** 20,
            extra_bytes_per_sample=self.bytes_per_sample)
        plan = plan_line(self.model, q_now, line.start, line.goal, line.duration, settings, R0,
                         R1, self.rank)
        return plan, line.start_ns

    def _reject(self, reason, service='plan_trajectory'):
        self.get_logger().error(f'{service} rejected: {reason}')
        with self.lock:
            self.counts['rejected'] += 1
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR,
                                  name=f'{self.status_name}: {service}', message=reason,
                                  hardware_id=self.model.name)
        self.pub_diag.publish(DiagnosticArray(header=self._header_now(), status=[status]))

    def _header_now(self):
        msg = DiagnosticArray().header
        msg.stamp = self.get_clock().now().to_msg()
        return msg

    def on_reset(self, request, response):
        """Handle ~/reset (std_srvs/srv/Trigger): when idle, hold initial_positions."""
        q = self.config.initial_positions
        # The stream switches to it at its next tick (no stamp twice).
        busy = self.busy_reason() or self.stream.reset(self._hold_rows(q))
        if not busy:
            with self.lock:
                self.held_q = q.copy()
        response.success = not busy
        response.message = busy or f'holding initial_positions {q.tolist()}'
        # rclpy ties a severity to a call site: one call per severity.
        if busy:
            self.get_logger().warning(f'reset refused: {response.message}')
        else:
            self.get_logger().info(f'reset: {response.message}')
        return response

    def publish_status(self):
        """Publish the 1 Hz controller status on /diagnostics (and free a long plan's memory)."""
        if self.release_memory:
            self.release_memory = False
            _release_memory()
        stats = self.stream.status.snapshot()
        end_ns = self.stream.status.active_end_ns()
        with self.lock:
            stats.update(self.counts)
            q = self.held_q.copy()
        if end_ns:
            message = f'moving until {format_ns(end_ns)} s'
        else:
            message = 'idle, holding ' + ', '.join(f'{v:.6g}' for v in q)
        values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                  for k, v in stats.items()]
        values += [KeyValue(key='rate_hz', value=f'{self.rate_hz:g}'),
                   KeyValue(key='stream_pid', value=str(self.stream.pid)),
                   KeyValue(key='stream_scheduling', value=self.stream.ready['realtime'])]
        status = DiagnosticStatus(level=DiagnosticStatus.OK,
                                  name=f'{self.status_name}: controller', message=message,
                                  hardware_id=self.model.name, values=values)
        self.pub_diag.publish(DiagnosticArray(header=self._header_now(), status=[status]))

    def stop(self):
        """Stop the stream process and wait for it."""
        if getattr(self, 'stream', None) is not None:
            self.stream.stop()


def _release_memory():
    """Hand freed memory back to the OS after a long request (glibc keeps it otherwise)."""
    gc.collect()
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):   # not glibc
        pass


class StreamStartError(RuntimeError):
    """The stream process could not be started."""


def _stamp_offsets(layout):
    """Return the offsets of the header stamp (time group 0) of a layout's rows ([]: none)."""
    if not layout.time_offsets:
        return []
    sec_at, nanosec_at = layout.time_offsets[0]
    if [a + 4 for a in sec_at] != list(nanosec_at):
        raise RuntimeError('stamp layout: nanosec does not follow sec')
    return list(sec_at)


def _log_level(logger):
    level = logger.get_effective_level()
    names = {10: 'debug', 20: 'info', 30: 'warn', 40: 'error', 50: 'fatal'}
    return names.get(int(level), 'info')


def main(args=None):
    """Run the node: `ros2 run primary_controller controller_node [--ros-args ...]`."""
    code, node = spin_node(NODE_NAME, PrimaryController, lambda: MultiThreadedExecutor(2), args,
                           errors=((ConfigError, 2, 'bad parameter: '),
                                   (StreamStartError, 1, 'cannot start the stream: ')))
    if code is not None:
        return code
    return 1 if node is not None and node.stream_failure else 0


if __name__ == '__main__':
    sys.exit(main())
