# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The primary_controller node: ~/plan_trajectory service and the fixed-rate effort stream.

A thin shell: parameters -> `controller_config` (the model); requests, parameters and answers
translated to and from `control.session.ControllerSession`, which decides (what the stream
holds, the start state, busy and queue rules, payload rebuilds, the log texts); plans ->
serialized samples (`stream_rows`, `cdr_stream`) -> the stream process (`stream_link`,
`stream_process`), which publishes them on its deadlines. Interfaces: docs/interfaces.md and
the README.
"""
import sys
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.executors import MultiThreadedExecutor
from rclpy.lifecycle import LifecycleNode
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

from ..control.controller_config import (default_parameters, load_config, NODE_NAME, PARAMETERS,
                                         PREFIXED_PARAMETERS)
from ..control.idle_effort import IdleGravity
from ..control.measured_state import MeasuredState, StaleWatch
from ..control.parameters import ConfigError
from ..control.run_time_parameters import refusal, SIM_TIME_REFUSED
from ..control.session import ControllerSession
from ..control.stream_link import StreamLink, StreamLost
from ..core.errors import PlanRejected
from . import name_claim
from .controller_lifecycle import ControllerLifecycle, StreamStartError
from .node_main import spin_node
from .parameters import declare, declare_prefixed, unknown_parameters
from .controller_topics import ControllerTopics
from .plan_response import PathResponse
from .stream_rows import StreamRows
from .stream_watch import StreamWatch

EXIT_STOP_REPLY_S = 0.25      # exiting: a stream that does not take the stop by then is frozen
STOP_SETTLE_NS = 50_000_000   # after a stop's rest, the rest is held this long before the end
STOP_WAIT_MAX_NS = 61 * 10**9   # a stop's rest is waited for at most this long (stop_time <= 60)
STREAM_DEPTH = 1000   # history of the stream publishers (reliable, volatile)
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


class PrimaryController(StreamWatch, ControllerLifecycle, LifecycleNode):
    """ROS shell: parameters, the plan services, the stream process and its watchdog."""

    model = property(lambda self: self.session.model, doc='the model in use (payload too)')
    rows = property(lambda self: self.session.rows, doc="that model's stream rows")
    lock = property(lambda self: self.session.lock, doc='guards held_q and the counters')
    held_q = property(lambda self: self.session.held_q,
                      lambda self, q: setattr(self.session, 'held_q', q),
                      doc='what the controller believes the stream holds')

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._created = time.monotonic()       # the name is looked for in the graph from here
        self.stopping = threading.Event()      # set by stop(): planning ends at its next step
        self.session = self.stream = self.measured = self._name_lock = None
        self.idle_gravity = None               # idle_effort measured_gravity (control.idle_effort)
        self.stale_watch = None                # a measured state that went stale (while active)
        self.stream_failure = None
        self._values, self._prefixed = self._declare()
        if self._values['autostart']:
            self._autostart()                  # configure + activate (controller_lifecycle)

    def _declare(self):
        """Declare the parameters (a managed node: before configure); (values, prefixed)."""
        values = declare(self, PARAMETERS, default_parameters())
        prefixed = {prefix: declare_prefixed(self, prefix, description)
                    for prefix, description in PREFIXED_PARAMETERS.items()}
        unknown = unknown_parameters(self, PARAMETERS, PREFIXED_PARAMETERS)
        if unknown:
            self.get_logger().warning(unknown)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        return values, prefixed

    def _configure_now(self):
        """Configure: the model, the name, publishers, stream, services, warm-up (see above)."""
        self._created = min(self._created, time.monotonic())
        values = self._configure()
        self._name_lock = self._claim_name(values)
        self._make_publishers(values)
        self.stream = self.session.stream = self._start_stream(values)
        # Every caller gets an answer: the default service QoS keeps the last 10 requests only.
        self.create_service(GetPlan, '~/plan_trajectory', self.on_plan, qos_profile=SERVICE_QOS)
        self.create_service(GetPlan, '~/check_trajectory', self.on_check,
                            qos_profile=SERVICE_QOS)
        self.create_service(Trigger, '~/reset', self.on_reset, qos_profile=SERVICE_QOS)
        self.create_service(Trigger, '~/stop', self.on_stop, qos_profile=SERVICE_QOS)
        self.create_timer(1.0, self.publish_status)
        self._watchdog = threading.Thread(target=self._watch, name='stream_watchdog',
                                          daemon=True)
        self._watchdog.start()
        self._warm_up()
        self._log_start()

    def _configure(self):
        """Build the model and the session from the declared parameters; return the values."""
        values, prefixed = self._values, self._prefixed
        if self.get_parameter('use_sim_time').value:
            raise ConfigError(f'parameter {SIM_TIME_REFUSED}')
        # stop_time may have been set since start (unconfigured: not checked then): its value now
        now = dict(values, stop_time=self.get_parameter('stop_time').value)
        self.config = load_config(now.__getitem__, prefixed.get)
        self.rate_hz = self.config.rate_hz
        self.period_ns = 1e9 / self.rate_hz
        self.effort_topic = values['effort_command_topic']
        self.measured = self.stale_watch = None
        if values['measured_joint_states_topic']:
            self.measured = MeasuredState(self.resolve_topic_name(
                values['measured_joint_states_topic']), self.config.model.joint_names)
            self.stale_watch = StaleWatch(
                self.measured, lambda: self.get_parameter('measured_state_max_age_s').value)
        order = self.config.command_order if self.effort_topic else None
        self.session = ControllerSession(
            self.config, lambda name: self.get_parameter(name).value,
            lambda model: StreamRows(model, self.period_ns, order),
            lambda: self.get_clock().now().nanoseconds, self.get_logger(),
            measured=self.measured, on_model=lambda model: self.topics.publish_model(model),
            on_stop=self._publish_stop,
            stall_reason=lambda: self.stall_reason(), cancelled=self.stopping.is_set,
            replaces_trajectories=bool(values['joint_trajectory_topic']))
        self.health = self.session.health     # the stream's events go there (StreamWatch)
        self.path_response = PathResponse(self.model.base_link)
        # Status names on /diagnostics: 'primary_controller: ...', 'left/primary_controller: ...'
        self.status_name = self.get_fully_qualified_name().lstrip('/')
        return values

    def _claim_name(self, values):
        """Refuse to start when a node of this name runs already: on this host, in the graph."""
        try:
            return name_claim.claim_node(self, self._created + values['name_check_wait_s'])
        except name_claim.NameTaken as exc:
            raise ConfigError(str(exc)) from None

    def _make_publishers(self, values):
        """Create the controller's publishers (`ControllerTopics`); publish the latched ones."""
        self.topics = ControllerTopics(self, self.config, self.model, values, self.measured,
                                       self._on_measured)
        self.pub_diag = self.topics.diag       # StreamWatch publishes there too

    def _log_start(self):
        """Say what was built: notes on the description, what was locked, the chain, the stream."""
        warnings, infos = self.session.start_report(self.stream.pid,
                                                    self.stream.ready['realtime'])
        for text in warnings:
            self.get_logger().warning(text)
        for text in infos:
            self.get_logger().info(text)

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
                log_level=_log_level(self.get_logger()), effort_enabled=False,
                idle_effort=self.config.idle_effort == 'measured_gravity')
            link = StreamLink(config, self._on_stream_lost, self._on_stream_event)
        except (StreamLost, ProtocolError) as exc:
            raise StreamStartError(str(exc)) from None
        if link.idle_effort is not None:
            self.idle_gravity = IdleGravity(
                link.idle_effort, self.measured, lambda: self.session.model,
                lambda G: self.rows.effort_row(G), self.session.parameter)
        return link

    def _on_measured(self):
        """After a measured state was taken: idle_effort measured_gravity's G to the stream."""
        if self.idle_gravity is None:
            return
        try:
            self.idle_gravity.take()
        except Exception as exc:  # noqa: B902 -- the subscription's callback must not end spin
            self.get_logger().error(f'idle_effort measured_gravity: G not written: {exc}')

    def _warm_up(self):
        """Plan a zero-length line and serialize its answer once: the first request is fast."""
        try:
            outcome = self.session.warm_up()
        except PlanRejected as exc:   # e.g. initial_positions at a singularity: say so
            self.get_logger().warning(f'warm-up plan at initial_positions rejected: {exc}')
            return
        # rclpy loads the conversion functions of Path's nested types on first use (~25 ms).
        serialize_message(GetPlan.Response(plan=self._path(outcome)))

    # ---------------------------------------------------------------- services
    def on_plan(self, request, response):
        """Handle ~/plan_trajectory (nav_msgs/srv/GetPlan); see the README for the contract."""
        return self._answer('plan_trajectory', True, request, response)

    def on_check(self, request, response):
        """Handle ~/check_trajectory: plan and check as ~/plan_trajectory, never execute."""
        return self._answer('check_trajectory', False, request, response)

    def _answer(self, service, execute, request, response):
        """
        Plan a request (execute: hand it to the stream); a failure is an empty plan, a reason.

        No request ends the process: MemoryError and errors of the code itself are answered
        too (and logged with their traceback at debug level).
        """
        self.session.begin()
        try:
            outcome = self.session.plan(self.session.parse(request), execute)
            if execute:
                self.topics.publish_plan(outcome)
            response.plan = self._path(outcome)
            if not execute:      # the check's motor sizing: JOINT.FIGURE values
                self._status(DiagnosticStatus.OK, service, self.session.check_summary(outcome),
                             self.session.sizing_values(outcome))
            self.get_logger().info(self.session.outcome_text(outcome))
            return response
        except Exception as exc:  # noqa: B902 -- a bug too: say it, keep streaming and serving
            if not isinstance(exc, (PlanRejected, MemoryError)):
                self.get_logger().debug(traceback.format_exc())
            reason = self.session.refusal(exc)
        finally:
            # The response is sent after this returns: memory is handed back at the next status.
            self.session.end()
        self._reject(reason, service)
        response.plan = Path()
        return response

    def _path(self, outcome):
        """Return the answer's nav_msgs/Path of an outcome (stopped by stop())."""
        return self.path_response.message(outcome.motion.plan.x, outcome.motion.quaternions,
                                          outcome.stamps, self.stopping.is_set)

    def _status(self, level, what, message, values=()):
        """Publish a '<node>: what' status on /diagnostics with (key, text) values."""
        self._publish_diag(DiagnosticStatus(
            level=level, name=f'{self.status_name}: {what}', message=message,
            hardware_id=self.model.name, values=[KeyValue(key=k, value=v) for k, v in values]))

    def _on_set_parameters(self, parameters):
        """Refuse use_sim_time=true, a bodiless payload, a short stop_time: before any is set."""
        tip = (self.session.config.model.tip_link if self.session is not None
               else self.get_parameter('tip_link').value or 'tip_link')
        check = self.session.stop_time_refusal if self.session is not None else None
        reason = refusal(parameters, lambda name: self.get_parameter(name).value, tip, check)
        return SetParametersResult(successful=not reason, reason=reason)

    def _reject(self, reason, service='plan_trajectory'):
        self.get_logger().error(f'{service} rejected: {reason}')
        self.session.rejected()
        self._status(DiagnosticStatus.ERROR, service, reason)

    def _header_now(self):
        msg = DiagnosticArray().header
        msg.stamp = self.get_clock().now().to_msg()
        return msg

    def on_reset(self, request, response):
        """Handle ~/reset (std_srvs/srv/Trigger): when idle, hold initial_positions (measured)."""
        busy, response.message = self.session.reset()
        response.success = not busy
        # rclpy ties a severity to a call site: one call per severity.
        if busy:
            self.get_logger().warning(f'reset refused: {response.message}')
        else:
            self.get_logger().info(f'reset: {response.message}')
        return response

    def on_stop(self, request, response):
        """Handle ~/stop (std_srvs/srv/Trigger): a running motion to rest, the queue withdrawn."""
        try:
            _, response.message = self.session.stop()
            response.success = True
            self.get_logger().info(f'stop: {response.message}')
        except PlanRejected as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(response.message)
        return response

    def _publish_stop(self, record):
        """Publish a stop's record on ~/stops; a context already down (shut down): a WARN."""
        try:
            self.topics.publish_stop(record)
        except Exception as exc:  # noqa: B902 -- RCLError: the context is gone; stop anyway
            self.get_logger().warning(f'the stop is not announced on ~/stops (the recorder '
                                      f'keeps its run to the planned end): {exc}')

    def publish_status(self):
        """Publish the 1 Hz controller status on /diagnostics (and free a long plan's memory)."""
        message, values = self.session.status()
        idle = self.idle_gravity
        stale = self.stale_watch is not None and self.stale_watch.stale
        level = (DiagnosticStatus.WARN if stale or (idle and idle.falling_back())
                 else DiagnosticStatus.OK)
        self._status(level, 'controller', message, values + [
            ('lifecycle_state', self._lifecycle_label()), ('stream_pid', str(self.stream.pid)),
            ('idle_effort', idle.status() if idle else self.config.idle_effort),
            ('stream_scheduling', self.stream.ready['realtime'])])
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
            self._stop_motion()
        self._release()

    def _release(self):
        """End the stream process (bounded) and free the name: what configure took."""
        if getattr(self, 'stream', None) is not None and not self.stream.stopping:
            self.stream.stop()
            if self.stream.stop_note:
                self.get_logger().warning(self.stream.stop_note)
        if getattr(self, '_name_lock', None) is not None:
            self._name_lock.close()       # the name is free again (flock ends with the file)
            self._name_lock = None

    def _stop_motion(self):
        """Before the stream ends mid-motion: ~/stop's deceleration, waited for (stop_time)."""
        session = getattr(self, 'session', None)
        now = time.time_ns()
        if (session is None or self.stream.closed or self.stall_reason()
                or self.stream.status.active_end_ns() <= now):
            return          # idle, or a stream that would not take it: it ends as it is
        try:
            rest_ns, text = session.stop(EXIT_STOP_REPLY_S)
        except PlanRejected as exc:
            self.get_logger().error(f'stopping mid-motion: {exc}')
            return
        self.get_logger().info(f'stopping mid-motion: {text}')
        # The rest held STOP_SETTLE_NS too: a consumer reading the latest command (an effort
        # controller) gets the rest torque many times, not one sample before the stream ends.
        left = rest_ns + STOP_SETTLE_NS - time.time_ns()
        time.sleep(max(0.0, min(left, STOP_WAIT_MAX_NS) * 1e-9))


def _log_level(logger):
    level = logger.get_effective_level()
    names = {10: 'debug', 20: 'info', 30: 'warn', 40: 'error', 50: 'fatal'}
    return names.get(int(level), 'info')


def main(args=None):
    """Run the node: `ros2 run primary_controller controller_node [--ros-args ...]`."""
    code, node = spin_node(NODE_NAME, PrimaryController, lambda: MultiThreadedExecutor(2), args,
                           errors=((ConfigError, 2, 'bad parameter: '),
                                   (StreamStartError, 1, 'cannot start the stream: ')),
                           stop_with_context_up=True)
    if code is not None:
        return code
    return 1 if node is not None and node.stream_failure else 0


if __name__ == '__main__':
    sys.exit(main())
