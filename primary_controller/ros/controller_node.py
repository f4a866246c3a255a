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
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..control.controller_config import (default_parameters, load_config, NODE_NAME, PARAMETERS,
                                         PREFIXED_PARAMETERS)
from ..control.measured_state import check_start, MeasuredState
from ..control.parameters import ConfigError
from ..control.plan_request import clip, numbers_text, orientations, parse_request
from ..control.run_time_parameters import payload_values, refusal, SIM_TIME_REFUSED
from ..control.stream import busy_message, queue_refusal
from ..control.stream_health import StreamHealth
from ..control.stream_link import StreamLink, StreamLost
from ..core.errors import ModelError, PlanRejected
from ..core.inverse_geometry import structural_rank
from ..core.payload import with_payload
from ..core.planner import plan_line, PlannerSettings, tip_pose
from ..core.sizing import motor_sizing
from ..core.trajectory import matrix_quaternion, sample_count
from ..core.urdf_reduction import describe_reduction
from ..recording.model_parameters import model_parameters_yaml
from ..stamps import format_ns
from . import name_claim
from .cdr_stream import PathLayout, TrajectoryLayout
from .node_main import spin_node
from .parameters import declare, declare_prefixed, unknown_parameters
from .plan_response import PathResponse
from .stream_rows import StreamRows
from .stream_watch import StreamWatch

STREAM_DEPTH = 1000   # history of the stream publishers (reliable, volatile)
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
BIG_PLAN = 100_000    # samples: after a request this long, memory is handed back to the OS
RESPONSE_BYTES_PER_POSE = 500   # a PoseStamped of the response, in Python and converted
HOLD_REPORT_WAIT_S = 0.5        # a plan's hold is reported a period after its last sample
STALL_GRACE_S = 0.25            # a request that finds the stream stalled waits this long


class PrimaryController(StreamWatch, Node):
    """ROS shell: parameters, the plan services, the stream process and its watchdog."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        values = self._configure()
        self.stopping = threading.Event()      # set by stop(): planning ends at its next step
        self._name_lock = self._claim_name()
        self._make_publishers(values)
        self.stream = self._start_stream(values)
        # Every caller gets an answer: the default service QoS keeps the last 10 requests only.
        self.create_service(GetPlan, '~/plan_trajectory', self.on_plan, qos_profile=SERVICE_QOS)
        self.create_service(GetPlan, '~/check_trajectory', self.on_check,
                            qos_profile=SERVICE_QOS)
        self.create_service(Trigger, '~/reset', self.on_reset, qos_profile=SERVICE_QOS)
        self.create_timer(1.0, self.publish_status)
        self._watchdog = threading.Thread(target=self._watch, name='stream_watchdog',
                                          daemon=True)
        self._watchdog.start()
        self._warm_up()
        self._log_start()

    def _configure(self):
        """Declare the parameters, build the model and what follows from it; return the values."""
        values = declare(self, PARAMETERS, default_parameters())
        prefixed = {prefix: declare_prefixed(self, prefix, description)
                    for prefix, description in PREFIXED_PARAMETERS.items()}
        unknown = unknown_parameters(self, PARAMETERS, PREFIXED_PARAMETERS)
        if unknown:
            self.get_logger().warning(unknown)
        if self.get_parameter('use_sim_time').value:
            raise ConfigError(f'parameter {SIM_TIME_REFUSED}')
        self.config = load_config(values.__getitem__, prefixed.get)
        self.payload = payload_values(values.__getitem__)
        try:
            self.model = with_payload(self.config.model, *self.payload)
        except ModelError as exc:
            raise ConfigError(f'parameter {exc}') from None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.rate_hz = self.config.rate_hz
        self.period_ns = 1e9 / self.rate_hz
        self.rank = structural_rank(self.model)
        self.effort_topic = values['effort_command_topic']
        self.rows = StreamRows(self.model, self.period_ns,
                               self.config.command_order if self.effort_topic else None)
        # What the node keeps per planned sample besides the planner's arrays: the value rows,
        # their serialized rows and the response's pose (a 120 s check of the paper arm peaked
        # at ~1.5 kB per sample in all, planner included).
        self.bytes_per_sample = (88 * self.model.n + self.rows.bytes_per_sample()
                                 + RESPONSE_BYTES_PER_POSE)
        self.max_queued_motions = values['max_queued_motions']
        self.path_layout = PathLayout(self.model.base_link)
        self.path_response = PathResponse(self.model.base_link)
        self.stream_failure = None
        # Status names on /diagnostics: 'primary_controller: ...', 'left/primary_controller: ...'
        self.status_name = self.get_fully_qualified_name().lstrip('/')
        self.request_samples = 0   # of the request being answered (services run one at a time)
        self.release_memory = False
        self.lock = threading.Lock()   # the held configuration and the counters
        self.held_q = self.config.initial_positions.copy()   # what the controller believes
        self.expected_generation = 0   # the command whose hold the stream should report
        self.health = StreamHealth(int(values['stream_stall_s'] * 1e9), self.held_q.copy())
        self.counts = {'accepted': 0, 'rejected': 0}
        return values

    def _claim_name(self):
        """Refuse to start when a node of this name runs already (`name_claim`)."""
        try:
            return name_claim.claim(self.get_fully_qualified_name())
        except name_claim.NameTaken as exc:
            raise ConfigError(str(exc)) from None

    def _make_publishers(self, values):
        """Create the latched, trajectory and diagnostics publishers; publish the latched ones."""
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST)
        self.pub_description = self.create_publisher(String, '~/robot_description', latched)
        self.pub_path = self.create_publisher(Path, '~/planned_path', latched)
        self.trajectory_stride = values['joint_trajectory_stride']
        self.pub_trajectory = None
        if values['joint_trajectory_topic']:
            self.trajectory_layout = TrajectoryLayout(self.model.joint_names, self.model.base_link,
                                                      self.config.trajectory_fields)
            # Transient local for late readers that ask for it (a recorder, a tool);
            # joint_trajectory_controller's subscription is volatile: it gets what is
            # published after it matched (start it first; a plan published to nobody: WARN).
            self.pub_trajectory = self.create_publisher(
                JointTrajectory, values['joint_trajectory_topic'], latched)
        self.measured = None
        if values['measured_joint_states_topic']:
            self.measured = MeasuredState(self.resolve_topic_name(
                values['measured_joint_states_topic']), self.model.joint_names)
            # Best effort matches a reliable publisher (joint_state_broadcaster) and a sensor
            # data one alike.
            self.create_subscription(
                JointState, values['measured_joint_states_topic'],
                lambda msg: self.measured.take(msg.name, msg.position),
                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.pub_diag = self.create_publisher(
            DiagnosticArray, '/diagnostics',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_description.publish(String(data=self.config.urdf))
        # What the URDF cannot carry, so that a recording is self-contained (compare_run).
        self.pub_model = self.create_publisher(String, '~/model_parameters', latched)
        self.pub_model.publish(String(data=model_parameters_yaml(self.model, self.rate_hz)))

    def _log_start(self):
        """Say what was built: notes on the description, what was locked, the chain, the stream."""
        for note in self.model.notes:
            self.get_logger().warning(f'robot description: {note}')
        reduction = describe_reduction(self.model)
        if reduction:
            self.get_logger().info(reduction)
        x, _ = tip_pose(self.model, self.config.initial_positions)
        self.get_logger().info(
            f'{self.model.name}: {self.model.n} joints {list(self.model.joint_names)}, '
            f'{self.model.base_link} -> {self.model.tip_link}, {self.rate_hz:g} Hz; gravity '
            f'{numbers_text(self.model.gravity)} m/s^2 in {self.model.base_link} '
            f'({self.config.gravity_note}); end effector at ({x[0]:.6g}, {x[1]:.6g}, '
            f'{x[2]:.6g}) m; stream process pid {self.stream.pid} '
            f'({self.stream.ready["realtime"]})')

    def _start_stream(self, values):
        """Start the stream process: node <name>_stream, the stream topics as resolved here."""
        from ..control.stream_protocol import ProtocolError, Realtime, StreamConfig, Topic
        topics = [Topic(self.resolve_topic_name('~/joint_states'), 'sensor_msgs/msg/JointState',
                        STREAM_DEPTH),
                  Topic(self.resolve_topic_name('~/dynamics'),
                        'trajectory_msgs/msg/JointTrajectory', STREAM_DEPTH)]
        if self.effort_topic:
            topics.append(Topic(self.resolve_topic_name(self.effort_topic),
                                'std_msgs/msg/Float64MultiArray', STREAM_DEPTH))
        try:
            config = StreamConfig(
                node_name=f'{self.get_name()}_stream', namespace=self.get_namespace(),
                topics=tuple(topics), period_ns=self.period_ns,
                row_sizes=tuple(self.rows.row_sizes()),
                stamp_offsets=tuple(tuple(o) for o in self.rows.stamp_offsets()),
                hold=tuple(self.rows.hold_rows(self.config.initial_positions)),
                q=tuple(float(v) for v in self.config.initial_positions),
                max_late_periods=values['max_late_periods'],
                max_queued_motions=values['max_queued_motions'],
                stop_command=self.config.stop_command,
                stop_row=self.rows.stop_row(self.config.stop_command),
                spin_margin_ns=int(min(values['spin_margin_us'] * 1e3, self.period_ns / 4)),
                realtime=Realtime(values['realtime_priority'], values['lock_memory'],
                                  tuple(self.config.cpu_affinity)),
                log_level=_log_level(self.get_logger()))
            return StreamLink(config, self._on_stream_lost, self._on_stream_event)
        except (StreamLost, ProtocolError) as exc:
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
            rel = self.rows.offsets_ns(len(plan.t))
            self.rows.plan_rows(plan, rel, shared=False)
            # rclpy loads the conversion functions of Path's nested types on first use (~25 ms).
            response = GetPlan.Response(plan=self.path_response.message(
                plan.x, matrix_quaternion(plan.R), rel))
            serialize_message(response)
        except PlanRejected as exc:   # e.g. initial_positions at a singularity: say so
            self.get_logger().warning(f'warm-up plan at initial_positions rejected: {exc}')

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
        rel = self.rows.offsets_ns(len(plan.t))
        t_start, command = self.stream.offer(self.rows.plan_rows(plan, rel), requested_start,
                                             lead_ns, self.rows.hold_rows(plan.q[-1]), plan.q[-1])
        with self.lock:
            self.held_q = plan.q[-1].copy()
            self.expected_generation = command
            self.counts['accepted'] += 1
        t2 = time.perf_counter()
        stamps = t_start + rel
        quat = matrix_quaternion(plan.R)
        self.pub_path.publish(self.path_layout.encode(plan.x, quat, stamps, stamps[0]))
        if self.pub_trajectory is not None:
            if self.pub_trajectory.get_subscription_count() == 0:
                self.get_logger().warning(
                    f'no subscriber on {self.pub_trajectory.topic_name}: the trajectory of this '
                    'plan reaches no joint_trajectory_controller (start it before planning)')
            self.pub_trajectory.publish(self._trajectory_bytes(plan, rel, t_start))
        response.plan = self.path_response.message(plan.x, quat, stamps, self.stopping.is_set)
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
        rel = self.rows.offsets_ns(len(plan.t))
        self.rows.plan_rows(plan, rel, shared=False)   # the same work as an accepted plan, dropped
        t_start = requested_start or self.get_clock().now().nanoseconds
        response.plan = self.path_response.message(plan.x, matrix_quaternion(plan.R),
                                                   t_start + rel, self.stopping.is_set)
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
        self._publish_diag(status)

    def _trajectory_bytes(self, plan, rel, t_start):
        """Return the plan as a serialized JointTrajectory (every stride-th sample, the last)."""
        keep = np.arange(0, len(plan.t), self.trajectory_stride)
        if keep[-1] != len(plan.t) - 1:
            keep = np.append(keep, len(plan.t) - 1)
        from_start = rel[keep]
        return self.trajectory_layout.encode(plan.q[keep], plan.dq[keep], plan.ddq[keep],
                                             plan.terms.Q[keep], from_start, t_start)

    def busy_reason(self, start_ns=0):
        """
        Return why a plan starting at start_ns (0: now) cannot be taken ('' when it can).

        A stall; or a motion queued or running that it would overlap: a plan whose start stamp
        is at or after the end of the last accepted one is queued (the stream checks the bound).
        """
        stalled = self._stalled_after_grace()
        if stalled:
            return stalled
        status = self.stream.status
        if start_ns and status.active_end_ns() and self.pub_trajectory is not None:
            return (f'{busy_message(status.active_end_ns())}; motions are not queued with '
                    'joint_trajectory_topic set (joint_trajectory_controller replaces the '
                    'trajectory it runs with each new one)')
        return queue_refusal(start_ns, status.active_end_ns(), status.queued_motions(),
                             self.max_queued_motions)

    def _stream_holds(self):
        """
        Return the configuration the stream holds (its own report): the one truth to plan from.

        When the controller believed another, the stream's wins and a WARN says so.
        """
        q, generation = self.health.held(self.expected_generation, HOLD_REPORT_WAIT_S)
        if generation < self.expected_generation:
            raise PlanRejected('the stream has not reported what it holds since the last '
                               f'command (command {self.expected_generation}, reported '
                               f'{generation}): try again')
        with self.lock:
            believed, self.held_q = self.held_q, q.copy()
        if not np.allclose(believed, q, rtol=0.0, atol=1e-12):
            self.get_logger().warning(
                f'the stream holds q = {numbers_text(q)}, the controller believed '
                f'{numbers_text(believed)}: planning from what the stream holds')
        return q

    def _stalled_after_grace(self):
        """
        Return the stall reason if the stream is still stalled STALL_GRACE_S from now, else ''.

        A request that meets a hiccup of a few tens of ms (a loaded machine, a VM's steal time)
        waits for the next tick rather than being refused; a real stall is refused after it.
        """
        deadline = time.monotonic() + STALL_GRACE_S
        stalled = self.stall_reason()
        while stalled and time.monotonic() < deadline and not self.stopping.is_set():
            time.sleep(0.01)
            stalled = self.stall_reason()
        return stalled

    def _start_state(self):
        """
        Return the configuration the next plan starts from.

        Behind a queued or running motion: its goal. Idle: what the stream holds, or with a
        measured state, the robot's (refused when the stream holds another: start_tolerance).
        """
        if self.stream.status.active_end_ns():
            with self.lock:
                return self.held_q.copy()
        held = self._stream_holds()
        if self.measured is None:
            return held
        q = self.measured.positions(self.get_parameter('measured_state_max_age_s').value)
        check_start(q, held, tip_pose(self.model, q)[0], tip_pose(self.model, held)[0],
                    self.get_parameter('start_tolerance').value)
        return q

    def _take_payload(self):
        """Rebuild the model when the payload parameters changed (at a request): ModelError."""
        payload = payload_values(lambda name: self.get_parameter(name).value)
        if payload == self.payload:
            return
        model = with_payload(self.config.model, *payload)
        self.model, self.payload = model, payload
        self.rows = StreamRows(model, self.period_ns, self.rows.command_order)
        self.pub_model.publish(String(data=model_parameters_yaml(model, self.rate_hz)))
        self.get_logger().info(f'payload {payload[0]:g} kg at {list(payload[1])} m in '
                               f'{model.tip_link} (inertia {list(payload[2])} kg m^2): the '
                               'model from this request on')

    def _plan(self, request):
        """Return (the checked plan of a request, its requested start ns); PlanRejected."""
        line = parse_request(request, self.model.base_link, self.get_clock().now().nanoseconds,
                             self.get_parameter('max_start_delay').value)
        busy = self.busy_reason(line.start_ns)
        if busy:
            raise PlanRejected(busy)
        self.request_samples = sample_count(line.duration, self.rate_hz)
        self._take_payload()
        q_now = self._start_state()
        R0 = R1 = None
        if self.model.task_dim == 6:
            R0, R1 = orientations(line, tip_pose(self.model, q_now)[1])
        p = self.get_parameter
        settings = PlannerSettings(
            rate_hz=self.rate_hz, start_tolerance=p('start_tolerance').value,
            max_duration=p('max_duration').value,
            singularity_threshold=p('singularity_threshold').value,
            max_memory_bytes=p('max_plan_memory_mb').value * 2 ** 20,
            extra_bytes_per_sample=self.bytes_per_sample, cancelled=self.stopping.is_set)
        plan = plan_line(self.model, q_now, line.start, line.goal, line.duration, settings, R0,
                         R1, self.rank)
        return plan, line.start_ns

    def _on_set_parameters(self, parameters):
        """Refuse use_sim_time=true and a payload no body has, before anything is set."""
        reason = refusal(parameters, lambda name: self.get_parameter(name).value,
                         self.config.model.tip_link)
        return SetParametersResult(successful=not reason, reason=reason)

    def _reject(self, reason, service='plan_trajectory'):
        self.get_logger().error(f'{service} rejected: {reason}')
        with self.lock:
            self.counts['rejected'] += 1
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR,
                                  name=f'{self.status_name}: {service}', message=reason,
                                  hardware_id=self.model.name)
        self._publish_diag(status)

    def _header_now(self):
        msg = DiagnosticArray().header
        msg.stamp = self.get_clock().now().to_msg()
        return msg

    def on_reset(self, request, response):
        """Handle ~/reset (std_srvs/srv/Trigger): when idle, hold initial_positions (measured)."""
        q, what = self.config.initial_positions, 'initial_positions'
        # The stream switches to it at its next tick (no stamp twice).
        busy = self.busy_reason()
        if not busy:
            try:
                self._take_payload()
                if self.measured is not None:
                    q = self.measured.positions(
                        self.get_parameter('measured_state_max_age_s').value)
                    what = f'the state measured on {self.measured.topic}'
            except (PlanRejected, ModelError) as exc:
                busy = str(exc)
        if not busy:
            busy, command = self.stream.reset(self.rows.hold_rows(q), q)
        if not busy:
            with self.lock:
                self.held_q = q.copy()
                self.expected_generation = command
        response.success = not busy
        response.message = busy or f'holding {what} {q.tolist()}'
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
        self._publish_diag(status)
        if not self.stall_reason():      # while stalled the watchdog says it (ERROR)
            figures = self.health.figures()
            self._stream_status(DiagnosticStatus.OK, f'streaming at {self.rate_hz:g} Hz; '
                                f'{figures["stalls"]} stalls so far (the longest '
                                f'{figures["longest_stall_ms"]:.0f} ms), '
                                f'{figures["skipped_samples"]} samples skipped')

    def stop(self):
        """
        Stop planning (at its next step), the watchdog and the stream process (bounded).

        A stream process that does not answer the stop is resumed, or killed (`StreamLink.stop`):
        one WARN says which.
        """
        if getattr(self, 'stopping', None) is not None:
            self.stopping.set()
        if getattr(self, 'stream', None) is not None:
            self.stream.stop()
            if self.stream.stop_note:
                self.get_logger().warning(self.stream.stop_note)
        if getattr(self, '_name_lock', None) is not None:
            self._name_lock.close()       # the name is free again (flock ends with the file)
            self._name_lock = None


def _release_memory():
    """Hand freed memory back to the OS after a long request (glibc keeps it otherwise)."""
    gc.collect()
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):   # not glibc
        pass


class StreamStartError(RuntimeError):
    """The stream process could not be started."""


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
