# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What the controller decides: the hold it plans from, when a plan is taken, what it logs.

No rclpy, no ROS messages and no clock of its own, as `stream.StreamScheduler`: the node
(`ros.controller_node`) hands in its parameter reads (parameter(name) -> value), its clock
(ROS time, ns), the stream link (`stream_link.StreamLink`: status, offer, reset), the rows
factory (`ros.stream_rows.StreamRows`: a model's serialized samples) and a logger, and
translates requests and answers. A `ControllerSession` keeps:

- what the stream holds as the controller believes it (held_q) and the command whose hold the
  stream should report (expected_generation): an idle plan starts from the stream's own report
  (`StreamHealth.held`), a WARN when the belief differed;
- the start state: behind a queued or running motion its goal (the measured state, if any,
  must still be fresh), idle what the stream holds or the measured state, refused when they
  differ by more than start_tolerance (`measured_state.check_start`);
- the busy and queue rules (`stream.queue_refusal`; none with joint_trajectory_topic, whose
  controller replaces its trajectory) and the grace a request gives a stalled stream;
- the payload: a changed payload.* rebuilds the model and its rows at the next request;
- the planner settings of the run-time parameters, the accepted and rejected counts, the
  texts of the log lines and the status, and when a long plan's memory is handed back.
"""
import ctypes
import gc
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..core.errors import ModelError, PlanRejected, stop_if
from ..core.inverse_geometry import structural_rank
from ..core.payload import with_payload
from ..core.planner import holding_torque, Motion, plan_motion, PlannerSettings, tip_pose
from ..core.stopping import first_rate_violation
from ..core.trajectory import sample_count
from ..core.urdf_reduction import describe_reduction
from ..stamps import format_ns
from .measured_state import check_start
from .parameters import ConfigError
from .plan_request import clip, numbers_text, orientations, parse_request
from .run_time_parameters import payload_values
from .stop import (Accepted, already_stopping, cut_point, effort_note, live, stop_record,
                   stop_samples, stop_time_refusal, withdrawn_text)
from .stream import busy_message, queue_refusal
from .stream_health import StreamHealth

BIG_PLAN = 100_000    # samples: after a request this long, memory is handed back to the OS
RESPONSE_BYTES_PER_POSE = 500   # a PoseStamped of the response, in Python and converted
HOLD_REPORT_WAIT_S = 0.5        # a plan's hold is reported a period after its last sample
STALL_GRACE_S = 0.25            # a request that finds the stream stalled waits this long
STOP_LEAD_S = (0.02, 0.05, 0.2)  # a stop takes effect this long after it is asked (retries)
# ~/stop: the stream's answer awaited this long (the Cut's deadline): with the link's grace and
# its withdrawal's wait (`stream_link.request`), a frozen stream's refusal is answered in ~1.2 s.
STOP_REPLY_S = 0.5
QUEUED_START = 'the goal of the motion it is queued behind'
NOT_QUEUED_WITH_JTC = ('motions are not queued with joint_trajectory_topic set '
                       '(joint_trajectory_controller replaces the trajectory it runs with each '
                       'new one)')


@dataclass(frozen=True)
class Outcome:
    """A plan accepted (command > 0) or checked (command 0), and when its steps ended."""

    motion: Motion
    rel: np.ndarray        # (N,) ns from the start, on the rate grid
    t_start: int           # ns, ROS time
    command: int           # the stream's id of the plan (0: checked, not executed)
    timings: tuple         # perf_counter s: started, planned, handed over

    @property
    def stamps(self):
        """Return the sample times (N,) ns: t_start + rel."""
        return self.t_start + self.rel


def trajectory_samples(count, stride):
    """Return the indices of a trajectory's points: every stride-th of count samples, the last."""
    keep = np.arange(0, count, stride)
    if keep[-1] != count - 1:
        keep = np.append(keep, count - 1)
    return keep


def release_memory():
    """Hand freed memory back to the OS after a long request (glibc keeps it otherwise)."""
    gc.collect()
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):   # not glibc
        pass


class ControllerSession:
    """
    The controller's decisions on one model (see the module docstring).

    config: `controller_config.Config`; parameter(name) -> the parameter's value now;
    rows_factory(model) -> its stream rows; clock_ns() -> ROS time, ns; stream: the link
    (set once started); measured: a `MeasuredState` or None; log: .info(text), .warning(text);
    on_model(model): a payload rebuilt the model; on_stop(record): a stop cut a motion or
    withdrew queued ones (`recording.stops.StopRecord`: the node publishes it on ~/stops);
    stall_reason() -> '' or why the stream is stalled; cancelled() -> True once the node
    stops; replaces_trajectories: motions are not queued (joint_trajectory_topic set).
    """

    def __init__(self, config, parameter, rows_factory, clock_ns, log, stream=None,
                 measured=None, on_model=lambda model: None, on_stop=lambda record: None,
                 stall_reason=lambda: '', cancelled=lambda: False, replaces_trajectories=False,
                 monotonic=time.monotonic, sleep=time.sleep, perf_counter=time.perf_counter):
        self.config, self.parameter, self.rows_factory = config, parameter, rows_factory
        self.clock_ns, self.log, self.stream, self.measured = clock_ns, log, stream, measured
        self.on_model, self.stall_reason, self.cancelled = on_model, stall_reason, cancelled
        self.on_stop = on_stop
        self.replaces_trajectories = replaces_trajectories
        self.monotonic, self.sleep, self.perf_counter = monotonic, sleep, perf_counter
        self.rate_hz = config.rate_hz
        self.period_ns = 1e9 / self.rate_hz
        self.payload = payload_values(parameter)
        try:
            self.model = with_payload(config.model, *self.payload)
        except ModelError as exc:
            raise ConfigError(f'parameter {exc}') from None
        self.rank = structural_rank(self.model)
        self.rows = rows_factory(self.model)
        self.max_queued_motions = parameter('max_queued_motions')
        self.hold_wait_s = HOLD_REPORT_WAIT_S
        self.lock = threading.Lock()   # the held configuration and the counters
        self.held_q = config.initial_positions.copy()   # what the controller believes
        self.held_G = holding_torque(self.model, self.held_q)   # the torque it holds with
        self.expected_generation = 0   # the command whose hold the stream should report
        self.health = StreamHealth(int(parameter('stream_stall_s') * 1e9), self.held_q.copy())
        self.counts = {'accepted': 0, 'rejected': 0}
        self.active = False   # effort commands on (`activate`): lifecycle, measured state
        self.accepted = []             # `stop.Accepted` motions not finished (for ~/stop)
        self.request_samples = 0       # of the request being answered (one at a time)
        self.memory_to_release = False

    # ------------------------------------------------------------ the model
    def bytes_per_sample(self):
        """
        Return what the node keeps per planned sample besides the planner's arrays, bytes.

        The value rows, their serialized rows and the response's pose (a 120 s check of the
        paper arm peaked at ~1.5 kB per sample in all, planner included).
        """
        return 88 * self.model.n + self.rows.bytes_per_sample() + RESPONSE_BYTES_PER_POSE

    def take_payload(self):
        """Rebuild the model when the payload parameters changed (at a request): ModelError."""
        payload = payload_values(self.parameter)
        if payload == self.payload:
            return
        model = with_payload(self.config.model, *payload)
        self.model, self.payload = model, payload
        self.rows = self.rows_factory(model)
        self.on_model(model)
        self.log.info(f'payload {payload[0]:g} kg at {list(payload[1])} m in {model.tip_link} '
                      f'(inertia {list(payload[2])} kg m^2): the model from this request on')

    def settings(self):
        """Return the `PlannerSettings` of the run-time parameters."""
        p = self.parameter
        return PlannerSettings(
            rate_hz=self.rate_hz, start_tolerance=p('start_tolerance'),
            max_duration=p('max_duration'), singularity_threshold=p('singularity_threshold'),
            max_memory_bytes=p('max_plan_memory_mb') * 2 ** 20,
            extra_bytes_per_sample=self.bytes_per_sample(), cancelled=self.cancelled)

    # ------------------------------------------------------------ when a plan is taken
    def busy_reason(self, start_ns=0, execute=True):
        """
        Return why a plan starting at start_ns (0: now) cannot be taken ('' when it can).

        Not active (execute only: a check is answered when configured); a stall; or a motion
        queued or running that it would overlap: a plan whose start stamp is at or after the
        end of the last accepted one is queued (the stream checks the bound).
        """
        if execute and not self.active:
            return self.inactive_reason()
        stalled = self._stalled_after_grace()
        if stalled:
            return stalled
        status = self.stream.status
        end_ns = status.active_end_ns()
        if start_ns and end_ns and self.replaces_trajectories:
            return f'{busy_message(end_ns)}; {NOT_QUEUED_WITH_JTC}'
        return queue_refusal(start_ns, end_ns, status.queued_motions(), self.max_queued_motions)

    def inactive_reason(self):
        """Return why nothing is executed while inactive (lifecycle; a measured state wanted)."""
        if self.measured is None:
            return ('inactive: the controller is not active (lifecycle: activate it); plans '
                    'are refused and no effort command is sent until it is')
        return (f'inactive: no measured state on {self.measured.topic} held yet '
                '(measured_joint_states_topic): plans are refused and no effort command is '
                'sent until one is (activation holds the first fresh one)')

    def _stalled_after_grace(self):
        """
        Return the stall reason if the stream is still stalled STALL_GRACE_S from now, else ''.

        A request that meets a hiccup of a few tens of ms (a loaded machine, a VM's steal time)
        waits for the next tick rather than being refused; a real stall is refused after it.
        """
        deadline = self.monotonic() + STALL_GRACE_S
        stalled = self.stall_reason()
        while stalled and self.monotonic() < deadline and not self.cancelled():
            self.sleep(0.01)
            stalled = self.stall_reason()
        return stalled

    def _stream_holds(self):
        """
        Return the configuration the stream holds (its own report): the one truth to plan from.

        When the controller believed another, the stream's wins and a WARN says so.
        """
        q, generation = self.health.held(self.expected_generation, self.hold_wait_s)
        if generation < self.expected_generation:
            raise PlanRejected('the stream has not reported what it holds since the last '
                               f'command (command {self.expected_generation}, reported '
                               f'{generation}): try again')
        with self.lock:
            believed, self.held_q = self.held_q, q.copy()
        if not np.allclose(believed, q, rtol=0.0, atol=1e-12):
            self.log.warning(f'the stream holds q = {numbers_text(q)}, the controller believed '
                             f'{numbers_text(believed)}: planning from what the stream holds')
        return q

    def measured_q(self):
        """Return the measured state (n,), fresh and well stamped, or raise PlanRejected."""
        p = self.parameter
        return self.measured.positions(p('measured_state_max_age_s'), self.clock_ns(),
                                       p('measured_stamp_tolerance_s'))

    def start_state(self):
        """
        Return (the configuration the next plan starts from, what it is for a refusal).

        Behind a queued or running motion: its goal (a measured state must still be fresh).
        Idle: what the stream holds, or with a measured state, the robot's (refused when the
        stream holds another: start_tolerance).
        """
        if self.stream.status.active_end_ns():
            if self.measured is not None:
                self.measured_q()
            with self.lock:
                return self.held_q.copy(), QUEUED_START
        held = self._stream_holds()
        if self.measured is None:
            return held, None
        q = self.measured_q()
        check_start(q, held, tip_pose(self.model, q)[0], tip_pose(self.model, held)[0],
                    self.parameter('start_tolerance'))
        return q, None

    # ------------------------------------------------------------ requests
    def parse(self, request):
        """Return the `LineRequest` of a GetPlan request (its fields), or raise PlanRejected."""
        return parse_request(request, self.model.base_link, self.clock_ns(),
                             self.parameter('max_start_delay'))

    def begin(self):
        """Begin a request: nothing planned for it yet."""
        self.request_samples = 0

    def end(self):
        """End a request: after a long one, hand its memory back at the next status."""
        self.memory_to_release |= self.request_samples >= BIG_PLAN

    def plan(self, line, execute=True):
        """
        Return the `Outcome` of a `LineRequest`: planned, and with execute handed to the stream.

        PlanRejected with the reason when the stream is busy or stalled, the start state is
        refused or the planner rejects the line. A check does the same work (the stream's rows
        are built and dropped) and leaves the stream and the held state alone.
        """
        t0 = self.perf_counter()
        busy = self.busy_reason(line.start_ns, execute)
        if busy:
            raise PlanRejected(busy)
        self.request_samples = sample_count(line.duration, self.rate_hz)
        self.take_payload()
        q_now, start_is = self.start_state()
        R0 = R1 = None
        if self.model.task_dim == 6:
            R0, R1 = orientations(line, tip_pose(self.model, q_now)[1])
        motion = plan_motion(self.model, q_now, line.start, line.goal, line.duration,
                             self.settings(), R0, R1, self.rank, start_is)
        t1 = self.perf_counter()
        plan = motion.plan
        with self.lock:
            before_G = self.held_G.copy()
        stop_if(self.cancelled)            # each stage of a long plan is ~1 s: stop between
        self.check_effort_rate(plan.terms.Q, before_G)
        rel = self.rows.offsets_ns(len(plan.t))
        if not execute:
            self.rows.plan_rows(plan, rel, shared=False, cancelled=self.cancelled)   # dropped
            return Outcome(motion, rel, line.start_ns or self.clock_ns(), 0, (t0, t1, t1))
        lead_ns = int(self.parameter('start_delay') * 1e9)
        t_start, command = self.stream.offer(self.rows.plan_rows(plan, rel), line.start_ns,
                                             lead_ns,
                                             self.rows.hold_rows(motion.goal_q,
                                                                 motion.holding_torque),
                                             motion.goal_q)
        with self.lock:
            before = (self.expected_generation, self.held_q.copy(), self.held_G.copy())
            self.accepted = live(self.accepted, self.clock_ns(), self.period_ns) + [
                Accepted(t_start, command, plan.q, plan.dq, plan.ddq, before)]
            self.held_q = motion.goal_q.copy()
            self.held_G = np.asarray(motion.holding_torque, dtype=float).copy()
            self.expected_generation = command
            self.counts['accepted'] += 1
        return Outcome(motion, rel, t_start, command, (t0, t1, self.perf_counter()))

    def stop(self, reply_timeout_s=STOP_REPLY_S):
        """
        Stop the running motion, withdraw every queued one: (at rest ns or 0, the answer text).

        From the state of the first sample not out STOP_LEAD_S from now, a deceleration to rest
        within stop_time (`stop.stop_samples`, eq. S1-S2), then the hold of the rest state;
        idle, the queued motions are withdrawn and the answer says "already at rest".
        PlanRejected when the stream refuses it (stalled, gone), after the retries;
        reply_timeout_s: how long the stream may take to answer (shorter when the node exits).
        A stop that cut or withdrew a motion is handed to on_stop (its `StopRecord`).
        """
        reason = ''
        for lead_s in STOP_LEAD_S:
            with self.lock:
                accepted = live(self.accepted, self.clock_ns(), self.period_ns)
            at_ns = self.clock_ns() + int(lead_s * 1e9)
            try:
                rest_ns, text, record = self._stop_at(accepted, at_ns, reply_timeout_s)
            except PlanRejected as exc:
                reason = str(exc)
                if not reason.startswith(('too late', 'a motion started meanwhile')):
                    break
                continue
            if record.cut or record.withdrawn:
                self.on_stop(record)
            return rest_ns, text
        raise PlanRejected(f'stop refused: {reason}')

    def _stop_at(self, accepted, at_ns, timeout_s):
        """Send the stop that takes effect at at_ns (see `stop`): (rest ns, text, StopRecord)."""
        point = cut_point(accepted, at_ns, self.period_ns)
        stop_time = self.parameter('stop_time')
        if point is None:
            queued = [a for a in accepted if a.t_start > at_ns]
            _, withdrawn, _ = self.stream.cut(None, 0, 0, (), (), timeout_s)
            with self.lock:
                if queued:     # the stream holds what it held before the first of them
                    self.expected_generation, self.held_q, self.held_G = queued[0].before
                self.accepted = []
            return 0, 'already at rest' + withdrawn_text(withdrawn), stop_record(
                None, 0, None, 0, stop_time, self.rate_hz, queued if withdrawn else ())
        motion, k = point
        behind = [a for a in accepted if a.t_start > motion.t_start]   # queued after it
        if motion.is_stop and not behind:
            return already_stopping(motion, self.period_ns, stop_time, self.rate_hz)
        stop = stop_samples(self.model, motion.q[k], motion.dq[k], motion.ddq[k], stop_time,
                            self.rate_hz)
        q_rest, at = stop.q[-1], motion.tick_ns(k, self.period_ns)
        rows = self.rows.plan_rows(stop, self.rows.offsets_ns(len(stop.t)))
        _, withdrawn, command = self.stream.cut(
            rows, at, motion.t_start, self.rows.hold_rows(q_rest, stop.terms.gravity[-1]),
            q_rest, timeout_s)
        rest_ns = at + int(round((len(stop.t) - 1) * self.period_ns))
        record = stop_record(motion, k, stop, rest_ns, stop_time, self.rate_hz,
                             behind if withdrawn else ())
        with self.lock:
            self.held_q, self.expected_generation = q_rest.copy(), command
            self.held_G = stop.terms.gravity[-1].copy()
            self.accepted = [Accepted(at, command, stop.q, stop.dq, stop.ddq,
                                      (motion.command, stop.q[0], stop.terms.gravity[0]), True)]
        notes = ''.join(f'; {note}' for note in stop.notes) + effort_note(self.model, stop)
        try:
            self.check_effort_rate(stop.terms.Q, None)
        except PlanRejected as exc:   # a stop is never refused for it: it is said
            notes += f'; {str(exc).replace("plan", "stop")}'
        return rest_ns, (f'stopping from {format_ns(at)} s: at rest at {format_ns(rest_ns)} s '
                         f'at q = {numbers_text(q_rest)}' + withdrawn_text(withdrawn)
                         + notes), record

    def stop_time_refusal(self, stop_time):
        """Return why stop_time s is too short for the effort limits at the held q ('' if not)."""
        return stop_time_refusal(self.model, self.held_q.copy(), stop_time, self.rate_hz,
                                 'the held state')

    def check_effort_rate(self, Q, before):
        """
        Refuse torques Q (N, n) whose change exceeds max_effort_rate (PlanRejected naming it).

        before (n,): the torque commanded just before Q[0] (the seam), None: Q alone.
        """
        bound = self.config.max_effort_rate
        if bound is None:
            return
        over = first_rate_violation(Q, self.rate_hz, bound, before)
        if over is None:
            return
        k, j, rate = over
        where = ('at its start, from the torque held before it' if k == 0 and before is not None
                 else f'at t = {k / self.rate_hz:.6g} s (sample {k})')
        raise PlanRejected(f'max_effort_rate: the plan would change the torque of joint '
                           f'{self.model.joint_names[j]!r} at {rate:.6g} N m/s {where}, over '
                           f'its bound {bound[j]:g} N m/s')

    def refusal(self, exc):
        """Return the reason a request failed with exc (PlanRejected, MemoryError, a bug)."""
        if isinstance(exc, PlanRejected):
            return str(exc)
        if isinstance(exc, MemoryError):
            return ('out of memory while planning: lower max_plan_memory_mb, shorten the '
                    'duration or lower rate_hz')
        return f'internal error: {type(exc).__name__}: {clip(str(exc), 200)}'

    def rejected(self):
        """Count a rejected request."""
        with self.lock:
            self.counts['rejected'] += 1

    def reset(self):
        """
        Hold initial_positions (the measured state, if any) when idle: ('' or why not, text).

        The stream switches to it at its next tick (no stamp twice).
        """
        q, what = self.config.initial_positions, 'initial_positions'
        busy = self.busy_reason()
        if not busy:
            try:
                self.take_payload()
                if self.measured is not None:
                    q = self.measured_q()
                    what = f'the state measured on {self.measured.topic}'
            except (PlanRejected, ModelError) as exc:
                busy = str(exc)
        G = holding_torque(self.model, np.asarray(q, dtype=float))
        if not busy:
            with self.lock:
                before_G = self.held_G.copy()
            try:
                self.check_effort_rate(G[None], before_G)
            except PlanRejected as exc:
                busy = str(exc).replace('the plan', 'the reset')
        if not busy:
            busy = self._hold(q, G)
        return busy, busy or f'holding {what} {q.tolist()}'

    def _hold(self, q, G, **effort):
        """
        Have the stream hold q (n,) with torque G from its next tick: '' or why not.

        The held state, its torque and the command whose hold the stream reports follow;
        effort: `StreamLink.reset`'s enable_effort or disable_effort.
        """
        busy, command = self.stream.reset(self.rows.hold_rows(q, G), q, **effort)
        if not busy:
            with self.lock:
                self.held_q, self.held_G = np.array(q, dtype=float), G
                self.expected_generation = command
        return busy

    def activate(self):
        """
        Start the effort commands: ('' or why not, text). With a measured topic, from it only.

        The stream holds the measured state (fresh and well stamped) from its next tick and
        its first effort command is that hold's, G(q_measured); without one, the state it holds.
        """
        if self.active:
            return '', 'active already'
        with self.lock:
            q, what = self.held_q.copy(), 'the held state'
        if self.measured is not None:
            try:
                q, what = self.measured_q(), f'the state measured on {self.measured.topic}'
            except PlanRejected as exc:
                return str(exc), str(exc)
        busy = self._hold(q, holding_torque(self.model, q), enable_effort=True)
        if busy:
            return busy, busy
        self.active = True
        return '', f'active: holding {what} {q.tolist()}; the effort commands start with it'

    def deactivate(self):
        """
        Stop the effort commands (the node stopped any motion first): ('' or why not, text).

        The stream's next sample sends the last command (effort_stop_command) instead.
        """
        if not self.active:
            return '', 'inactive already'
        busy = self.busy_reason()
        if busy:
            return busy, busy
        with self.lock:
            q, G = self.held_q.copy(), self.held_G.copy()
        busy = self._hold(q, G, disable_effort=True)
        if busy:
            return busy, busy
        self.active = False
        return '', (f'inactive: holding {q.tolist()}; the effort commands stopped (last '
                    f'command: {self.config.stop_command})')

    # ------------------------------------------------------------ texts
    def peaks(self, sizing):
        """Return the peaks of a motion for a log line: |Q|, |q'|, |Q q'| per joint."""
        names = self.model.joint_names
        return '; '.join(
            f'{label} = ' + ', '.join(f'{name} {v:.6g}' for name, v in zip(names, values))
            for label, values in (('peak |Q|', sizing.peak_torque),
                                  ("peak |q'|", sizing.peak_speed),
                                  ("peak |Q q'| (W)", sizing.peak_power)))

    @staticmethod
    def check_summary(outcome):
        """Return the message of a passed check (its /diagnostics status)."""
        plan = outcome.motion.plan
        return f'check passed: {len(plan.t)} samples, {plan.duration:.6g} s'

    def sizing_values(self, outcome):
        """Return a check's motor sizing as (JOINT.FIGURE, text) pairs for /diagnostics."""
        return [(f'{row["joint"]}.{key}', f'{value:.6g}')
                for row in outcome.motion.sizing.rows(self.model.joint_names)
                for key, value in row.items() if key != 'joint']

    def outcome_text(self, outcome):
        """Return the log line of an accepted or checked plan, timed up to now."""
        plan = outcome.motion.plan
        t0, t1, t2 = outcome.timings
        notes = ''.join(f'; {note}' for note in plan.notes)
        answered = f'answered after {(self.perf_counter() - t0) * 1e3:.1f} ms'
        planned = f'planned in {(t1 - t0) * 1e3:.1f} ms'
        peaks = self.peaks(outcome.motion.sizing)
        if not outcome.command:
            return f'{self.check_summary(outcome)}; {peaks}{notes}; {planned}, {answered}'
        return (f'accepted: {len(plan.t)} samples at {self.rate_hz:g} Hz, '
                f'{plan.duration:.6g} s from t_start = {format_ns(outcome.t_start)} s (ROS '
                f'time); {peaks}{notes}; {planned}, handed over in {(t2 - t1) * 1e3:.1f} ms, '
                f'{answered}')

    def start_report(self, stream_pid, scheduling):
        """Return (warnings, infos) of the start-up log: the description, the chain, stream."""
        warnings = [f'robot description: {note}' for note in self.model.notes]
        infos = [describe_reduction(self.model)]
        x, _ = tip_pose(self.model, self.config.initial_positions)
        model = self.model
        infos.append(
            f'{model.name}: {model.n} joints {list(model.joint_names)}, {model.base_link} -> '
            f'{model.tip_link}, {self.rate_hz:g} Hz; gravity {numbers_text(model.gravity)} '
            f'm/s^2 in {model.base_link} ({self.config.gravity_note}); end effector at '
            f'({x[0]:.6g}, {x[1]:.6g}, {x[2]:.6g}) m; stream process pid {stream_pid} '
            f'({scheduling})')
        return warnings, [text for text in infos if text]

    def status(self):
        """
        Return the controller status: (message, [(key, text)]) (moving or what it holds).

        A long request's memory is handed back here, after its answer was sent.
        """
        if self.memory_to_release:
            self.memory_to_release = False
            release_memory()
        stats = self.stream.status.snapshot()
        end_ns = self.stream.status.active_end_ns()
        with self.lock:
            stats.update(self.counts)
            q = self.held_q.copy()
        if not self.active:
            message = ('inactive: waiting for a measured state on ' + self.measured.topic
                       if self.measured is not None else 'inactive')
        elif end_ns:
            message = f'moving until {format_ns(end_ns)} s'
        else:
            message = 'idle, holding ' + ', '.join(f'{v:.6g}' for v in q)
        values = [(k, f'{v:.6g}' if isinstance(v, float) else str(v)) for k, v in stats.items()]
        return message, values + [('rate_hz', f'{self.rate_hz:g}'),
                                  ('active', str(self.active).lower())]

    def warm_up(self):
        """
        Plan a zero-length line at initial_positions once and build its rows: its `Outcome`.

        So that the first request finds the kernels compiled (a few ms for 2 joints, ~0.1 s
        for 6). PlanRejected, e.g. initial_positions at a singularity.
        """
        q = self.config.initial_positions
        x, R = tip_pose(self.model, q)
        motion = plan_motion(self.model, q, x, x, 10.0 / self.rate_hz,
                             PlannerSettings(rate_hz=self.rate_hz), R, R, self.rank)
        rel = self.rows.offsets_ns(len(motion.plan.t))
        self.rows.plan_rows(motion.plan, rel, shared=False)
        return Outcome(motion, rel, 0, 0, (0.0, 0.0, 0.0))
