# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Plan a straight-line motion: eq. (14)-(15) -> inverse geometry -> Q of eq. (7), with checks.

Pure numpy. `plan_line` computes and checks the whole trajectory before anything is streamed;
a request that cannot be executed raises `PlanRejected` with a specific reason.
"""
from dataclasses import dataclass

import numpy as np

from .dynamics import TorqueTerms
from .errors import PlanRejected, stop_if, Unreachable
from .fast.dynamics import generalized_forces, generalized_forces_Q
from .inverse_geometry import inverse_geometry, singular_values, structural_rank, task_jacobian
from .joint_motion import joint_motion
from .kinematics import tip_frame
from .sizing import motor_sizing, MotorSizing
from .trajectory import matrix_quaternion, rotation_log, sample_count, sample_times, straight_line


@dataclass(frozen=True)
class PlannerSettings:
    """Checks applied to every plan (units: Hz, m, s, m/rad)."""

    rate_hz: float = 1000.0
    start_tolerance: float = 1e-3
    max_duration: float = 600.0
    singularity_threshold: float = 1e-3
    max_memory_bytes: float = float('inf')   # a plan needing more is rejected before planning
    extra_bytes_per_sample: float = 0.0      # what the caller keeps per sample (messages)
    cancelled: object = None   # () -> True to stop between steps: Interrupted (None: never)


# Peak memory of plan_line per sample, bytes: BASE + PER_JOINT n. Measured with tracemalloc on
# the paper arm and random 6R and 7R chains at 10 k and 40 k samples: ~730 (2 joints), ~2050
# (6), ~2360 (7); these constants bound them with 20-50 % margin (the inverse geometry's
# Jacobians and the kernels' work rows dominate). test_robustness holds them to a measurement.
PLAN_BYTES_BASE = 300.0
PLAN_BYTES_PER_JOINT = 400.0


def plan_memory_bytes(model, samples, extra_per_sample=0.0):
    """Return the estimated peak memory (bytes) of planning `samples` samples on model."""
    return samples * (PLAN_BYTES_BASE + PLAN_BYTES_PER_JOINT * model.n + extra_per_sample)


@dataclass(frozen=True)
class Plan:
    """An accepted trajectory: samples k = 0..K at t = k / rate_hz (relative to the start)."""

    t: np.ndarray          # (N,) s
    x: np.ndarray          # (N, 3) planned tip positions, m
    R: np.ndarray          # (N, 3, 3) planned tip orientations
    q: np.ndarray          # (N, n)
    dq: np.ndarray         # (N, n)
    ddq: np.ndarray        # (N, n)
    terms: TorqueTerms     # Q and its parts, (N, n) each
    duration: float        # s, on the sample grid
    notes: tuple           # human-readable remarks (rounded duration, ignored orientation)


def _fmt(v):
    """Return the values of v (any shape) as '(a, b, ...)', 6 significant digits each."""
    return '(' + ', '.join(f'{float(c):.6g}' for c in np.ravel(v)) + ')'


def _check_finite(name, value):
    """Reject a value (any shape) of the request named name that holds a NaN or an infinity."""
    value = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(value)):
        raise PlanRejected(f'non-finite number in {name}: {_fmt(value)}')


def tip_pose(model, q):
    """Return the tip position (3,) m and orientation (3, 3) at one configuration q (n,)."""
    T = tip_frame(model, np.atleast_2d(q))[0]
    return T[:3, 3], T[:3, :3]


def minimum_duration_for_effort(model, plan, margin=1.0):
    """
    Return the smallest duration (s) whose torques respect the effort limits, or inf.

    The geometric path q(s) is fixed; time-scaling by t_f scales q', q'' and the velocity terms
    as 1/t_f and 1/t_f^2, so Q(t_f) = D(s) / t_f^2 + G(q(s)) with D = (Q - G) t_f^2. With G = 0
    that gives t_f sqrt(max |Q| / effort) exactly; otherwise bisection on t_f.
    """
    G = plan.terms.gravity
    D = (plan.terms.Q - G) * plan.duration ** 2
    E = model.effort * margin
    if np.any(np.abs(G) > E):
        return np.inf

    def ok(T):
        return bool(np.all(np.abs(D / T ** 2 + G) <= E))

    if not np.any(G):
        return float(plan.duration * np.sqrt(np.max(np.abs(plan.terms.Q) / E)))
    lo, hi = 1e-6, max(plan.duration, 1e-3)
    while not ok(hi):
        hi *= 2.0
        if hi > 1e9:
            return np.inf
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


@dataclass(frozen=True)
class Motion:
    """What an accepted plan carries: its samples, their quaternions, its hold and its sizing."""

    plan: Plan
    quaternions: np.ndarray      # (N, 4) x y z w of plan.R
    holding_torque: np.ndarray   # (n,) G(q) of the last sample: what holds the goal at rest
    sizing: MotorSizing          # peak / RMS torque, speed, power, energy per joint

    @property
    def goal_q(self):
        """Return the configuration (n,) the motion ends at (and is then held at)."""
        return self.plan.q[-1]


def plan_motion(model, q_now, start, goal, duration, settings=PlannerSettings(),
                start_R=None, goal_R=None, rank=None, start_is=None):
    """
    Return the `Motion` of the line start -> goal: `plan_line` and what follows from it.

    One call for all a plan carries to the stream and the answer: the samples (eq. (7)), the
    orientations as quaternions, the holding torque G(q) at the goal and the motor sizing.
    """
    plan = plan_line(model, q_now, start, goal, duration, settings, start_R, goal_R, rank,
                     start_is)
    return Motion(plan, matrix_quaternion(plan.R), holding_torque(model, plan.q[-1]),
                  motor_sizing(plan.t, plan.dq, plan.terms.Q))


def plan_line(model, q_now, start, goal, duration, settings=PlannerSettings(),
              start_R=None, goal_R=None, rank=None, start_is=None):
    """
    Return the checked `Plan` of the line start -> goal (m, base frame) in duration (s).

    q_now: the current configuration (n,); the start must be its tip position within
    settings.start_tolerance. For chains with 6+ joints the orientations start_R, goal_R (3, 3) are
    tracked (start_R must be the current one within the tolerance, in rad); otherwise ignored.
    start_is: what q_now is, for a refused start (default 'the current end-effector position';
    a queued motion's: the goal of the motion before it).
    """
    q_now, start, goal, duration = _checked_request(model, q_now, start, goal, duration,
                                                    start_R, goal_R)
    _check_duration(model, duration, settings)
    t, notes = _grid_and_notes(model, duration, settings.rate_hz)
    x_now, R_now = tip_pose(model, q_now)
    rank = structural_rank(model) if rank is None else rank
    six = model.task_dim == 6
    _check_start(model, q_now, start, start_R, x_now, R_now, settings.start_tolerance, six,
                 start_is or CURRENT_POSE)
    _check_goal(model, goal, q_now, goal_R if six else None)
    # Start from the exact current pose, so the stream is continuous.
    R_start, R_goal = (R_now, goal_R) if six else (None, None)
    line = _Line(model, q_now, x_now, goal, R_start, R_goal, settings.rate_hz, rank,
                 settings.cancelled)
    stop_if(settings.cancelled)
    path, q, dq, ddq = _checked_motion(line, t[-1])
    stop_if(settings.cancelled)
    _check_path(model, path, q, dq, rank, settings.singularity_threshold)
    stop_if(settings.cancelled)
    return _within_limits(line, path, q, dq, ddq, float(t[-1]), tuple(notes))


@dataclass(frozen=True)
class _Line:
    """The line from the current pose: q_now (n,), x_now, goal (3,) m, R (3, 3) or None, Hz."""

    model: object
    q_now: np.ndarray
    x_now: np.ndarray
    goal: np.ndarray
    R_start: np.ndarray      # None: a position task
    R_goal: np.ndarray
    rate_hz: float
    rank: int
    cancelled: object = None

    def motion(self, T, path=None):
        """Return (path, q, dq, ddq) (N, n) of the line in T s, unchecked (`line_motion`)."""
        return line_motion(self.model, self.q_now, self.x_now, self.goal, T, self.rate_hz,
                           self.R_start, self.R_goal, self.rank, path, self.cancelled)

    def replan(self, T):
        """Return (q', Q) (N, n) of the same line and start in T s, unchecked (duration hints)."""
        _, q, dq, ddq = self.motion(T)
        return dq, generalized_forces_Q(self.model, q, dq, ddq)


def _checked_request(model, q_now, start, goal, duration, start_R, goal_R):
    """Return q_now (n,), start, goal (3,) m as arrays and duration (s) as a float, all finite."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    q_now = np.asarray(q_now, dtype=float)
    for name, value, shape in (('start position', start, (3,)), ('goal position', goal, (3,)),
                               ('current configuration', q_now, (model.n,))):
        if value.shape != shape:
            raise PlanRejected(f'{name} must have {shape[0]} values, got {value.size}')
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise PlanRejected(f'duration must be a number of seconds, got {duration!r}') from None
    _check_finite('current configuration', q_now)
    _check_finite('start position', start)
    _check_finite('goal position', goal)
    _check_finite('duration', duration)
    if model.task_dim == 6:
        _check_finite('start orientation', start_R)
        _check_finite('goal orientation', goal_R)
    return q_now, start, goal, duration


def _check_duration(model, duration, settings):
    """Reject a duration (s) <= 0, under two periods, over max_duration or over the memory."""
    rate = settings.rate_hz
    period = 1.0 / rate
    if not duration > 0.0:
        raise PlanRejected(f'duration must be > 0 s, got {duration:.6g} s')
    if duration < 2.0 * period:
        raise PlanRejected(f'duration {duration:.6g} s is shorter than two sample periods '
                           f'({2.0 * period:.6g} s at {rate:g} Hz)')
    if duration > settings.max_duration:
        raise PlanRejected(f'duration {duration:.6g} s exceeds max_duration '
                           f'{settings.max_duration:.6g} s')
    samples = sample_count(duration, rate)
    need = plan_memory_bytes(model, samples, settings.extra_bytes_per_sample)
    if need > settings.max_memory_bytes:
        raise PlanRejected(f'the plan needs about {need / 2 ** 20:.0f} MB ({samples} samples of '
                           f'{model.n} joints), more than max_plan_memory_mb '
                           f'{settings.max_memory_bytes / 2 ** 20:g}: shorten the duration or '
                           'lower rate_hz')


def _grid_and_notes(model, duration, rate):
    """Return the sample times (K + 1,) s of duration s at rate Hz and the plan's notes (list)."""
    notes = []
    t = sample_times(duration, rate)
    if abs(t[-1] - duration) > 1e-9:
        notes.append(f'duration rounded from {duration:.9g} s to {t[-1]:.9g} s '
                     f'(a whole number of {1.0 / rate:.6g} s periods)')
    if model.task_dim != 6:
        notes.append(f'orientation ignored: a {model.n}-joint chain tracks the position only')
    return t, notes


CURRENT_POSE = 'the current end-effector position'


def _check_start(model, q_now, start, start_R, x_now, R_now, tolerance, six, start_is):
    """Reject a start (3,) m [start_R (3, 3)] farther than tolerance (m, rad) from x_now, R_now."""
    # The line then starts at the exact current pose, reachable by definition: a start a little
    # off a planar arm's plane is fine.
    gap = np.linalg.norm(start - x_now)
    if gap > tolerance:
        try:
            inverse_geometry(model, start[None], q_now, None if not six else start_R[None])
        except Unreachable as exc:
            raise PlanRejected(f'start {_fmt(start)} m is unreachable ({exc})') from None
        raise PlanRejected(f'start {_fmt(start)} m is not {start_is} {_fmt(x_now)} m '
                           f'(distance {gap:.3g} m > start_tolerance {tolerance:g} m)')
    if six:
        angle = np.linalg.norm(rotation_log(np.asarray(start_R) @ R_now.T))
        if angle > tolerance:
            which = 'the current one' if start_is == CURRENT_POSE else f'the one at {start_is}'
            raise PlanRejected(f'start orientation differs from {which} by {angle:.3g} '
                               f'rad > start_tolerance {tolerance:g}')


def _check_goal(model, goal, q_now, goal_R):
    """Reject a goal (3,) m [with goal_R (3, 3)] that no configuration reaches."""
    unreachable = _unreachable_from_every_seed(model, goal, q_now, goal_R)
    if unreachable is not None:
        raise PlanRejected(f'goal {_fmt(goal)} m is unreachable ({unreachable})')


def _checked_motion(line, t_f):
    """Return (path, q, dq, ddq) (N, n) of the line in t_f s; reject it leaving the workspace."""
    path = straight_line(line.x_now, line.goal, t_f, line.rate_hz, line.R_start, line.R_goal)
    try:
        _, q, dq, ddq = line.motion(t_f, path)
    except Unreachable as exc:
        k = _first_unreachable(line.model, path, line.q_now, exc.index,
                               line.model.task_dim == 6)
        raise PlanRejected(f'path leaves the workspace mid-way: at t = {path.t[k]:.4g} s the '
                           f'point {_fmt(path.x[k])} m is unreachable') from None
    return path, q, dq, ddq


def _check_path(model, path, q, dq, rank, threshold):
    """Reject q, q' (N, n) passing a singularity, switching branch or leaving the limits."""
    _check_singularity(model, path, q, rank, threshold)
    _check_continuity(model, path, q, dq)
    _check_position_limits(model, path, q)


def _within_limits(line, path, q, dq, ddq, duration, notes):
    """Return the `Plan` of q, q', q'' (N, n) once within the velocity and effort limits."""
    model, period = line.model, 1.0 / line.rate_hz
    _check_velocity_limits(model, path, dq, line.replan, period)
    stop_if(line.cancelled)
    terms = generalized_forces(model, q, dq, ddq)
    plan = Plan(path.t, path.x, path.R, q, dq, ddq, terms, duration, notes)
    _check_effort_limits(model, plan, line.replan, period)
    return plan


def line_motion(model, q0, start, goal, duration, rate_hz, R_start=None, R_goal=None,
                rank=None, path=None, cancelled=None):
    """
    Return (path, q, dq, ddq) of the line of eq. (14)-(15) from q0, without any check.

    R_start, R_goal: orientations for a pose task (None: position only). Raises Unreachable
    where the inverse geometry fails. path: the same line already sampled; cancelled: as
    `PlannerSettings.cancelled`.
    """
    rank = structural_rank(model) if rank is None else rank
    if path is None:
        path = straight_line(start, goal, duration, rate_hz, R_start, R_goal)
    q, dq, ddq = joint_motion(model, path, q0, rank=rank, cancelled=cancelled)
    return path, q, dq, ddq


def _unreachable_from_every_seed(model, x, q_now, R=None, seeds=24):
    """
    Return None if some configuration reaches x (and R), else the Unreachable from q_now.

    The current configuration first, then seeds spread over the joint ranges: a goal behind
    the inner hole of a workspace is reachable although the continuation from q_now is not,
    and the path check then says where the line leaves the workspace.
    """
    try:
        inverse_geometry(model, x[None], q_now, None if R is None else R[None])
        return None
    except Unreachable as exc:
        first = exc
    lower = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    upper = np.where(np.isfinite(model.upper), model.upper, np.pi)
    for seed in np.random.default_rng(0).uniform(lower, upper, size=(seeds, model.n)):
        try:
            inverse_geometry(model, x[None], seed, None if R is None else R[None])
            return None
        except Unreachable:
            pass
    return first


def _first_unreachable(model, path, q_now, k_fail, six):
    """Return the first sample index <= k_fail that the continuation from q_now cannot reach."""
    seed = q_now
    for k in range(0, k_fail + 1):
        try:
            seed = inverse_geometry(model, path.x[k:k + 1], seed,
                                    path.R[k:k + 1] if six else None)[0]
        except Unreachable:
            return k
    return k_fail


def _check_singularity(model, path, q, rank, threshold):
    """Reject q (N, n) where the rank-th singular value of the task Jacobian is < threshold."""
    s = singular_values(task_jacobian(model, q))[:, rank - 1]
    k = int(np.argmin(s))
    if s[k] < threshold:
        raise PlanRejected(f'path passes a singular configuration: at t = {path.t[k]:.4g} s, '
                           f'x = {_fmt(path.x[k])} m, q = {_fmt(q[k])}, the smallest singular '
                           f'value of the Jacobian is {s[k]:.3g} < singularity_threshold '
                           f'{threshold:g}')


def _check_continuity(model, path, q, dq):
    """Reject q (N, n) whose steps q' (N, n) does not explain: a jump to another branch."""
    if len(q) < 2:
        return
    dt = path.t[1] - path.t[0]
    # A jump to another solution branch leaves q' (from the Jacobian) unable to explain the step;
    # the trapezoid error of a smooth motion stays a fraction of the largest step.
    step = np.diff(q, axis=0)
    jump = np.abs(step - 0.5 * dt * (dq[1:] + dq[:-1]))
    bound = 1e-6 + 0.5 * np.max(np.abs(step), axis=0)
    k, j = np.unravel_index(int(np.argmax(jump / bound)), jump.shape)
    if jump[k, j] > bound[j]:
        raise PlanRejected(f'inverse geometry switches solution branch at t = {path.t[k]:.4g} s '
                           f'(joint {model.joint_names[j]!r} jumps {jump[k, j]:.3g})')


def _check_position_limits(model, path, q):
    """Reject q (N, n) outside the joint position limits (rad or m)."""
    for j, name in enumerate(model.joint_names):
        below = q[:, j] < model.lower[j] - 1e-12
        above = q[:, j] > model.upper[j] + 1e-12
        if np.any(below | above):
            k = int(np.argmax(below | above))
            raise PlanRejected(f'joint {name!r} leaves its position limits '
                               f'[{model.lower[j]:.6g}, {model.upper[j]:.6g}]: q = {q[k, j]:.6g} '
                               f'at t = {path.t[k]:.4g} s')


def _check_velocity_limits(model, path, dq, replan, period):
    """Reject q' (N, n) over the velocity limits, naming the smallest duration (s) within them."""
    ratio = np.abs(dq) / model.velocity
    if np.max(ratio) > 1.0:
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        t_min = _verified_duration(path.t[-1] * float(np.max(ratio)), 1, replan, period,
                                   lambda dqT, QT: np.max(np.abs(dqT) / model.velocity))
        raise PlanRejected(f'joint {model.joint_names[j]!r} exceeds its velocity limit '
                           f'{model.velocity[j]:.6g}: |dq| = {abs(dq[k, j]):.6g} at t = '
                           f'{path.t[k]:.4g} s; the smallest duration that respects the velocity '
                           f'limits is {t_min:.9g} s')


def _check_effort_limits(model, plan, replan, period):
    """Reject a `Plan` whose Q (N, n) exceeds the effort limits, naming the duration (s) or why."""
    ratio = np.abs(plan.terms.Q) / model.effort
    if np.max(ratio) > 1.0:
        k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        t_min = minimum_duration_for_effort(model, plan)
        if np.isfinite(t_min):
            t_min = _verified_duration(t_min, 2, replan, period,
                                       lambda dqT, QT: np.max(np.abs(QT) / model.effort))
            hint = f'the smallest duration that respects the effort limits is {t_min:.9g} s'
        else:
            hint = 'no duration respects them: gravity alone exceeds the limit on this path'
        raise PlanRejected(f'joint {model.joint_names[j]!r} exceeds its effort limit '
                           f'{model.effort[j]:.6g}: |Q| = {abs(plan.terms.Q[k, j]):.6g} at t = '
                           f'{plan.t[k]:.4g} s; {hint}')


def _verified_duration(t_guess, power, replan, period, worst_ratio, tries=30):
    """
    Return the first duration on the sample grid whose plan has worst_ratio(q', Q) <= 1.

    From t_guess up, in steps of `period`: the scaling guess comes from the samples of the rejected
    plan, which may miss the continuous maximum; power: the ratio scales as (t_f / T)^power.
    """
    T = period * np.ceil(t_guess / period - 1e-9)
    for _ in range(tries):
        ratio = worst_ratio(*replan(T))
        if ratio <= 1.0:
            return T
        T = max(T + period, period * np.ceil(T * ratio ** (1.0 / power) / period - 1e-9))
    return T


def holding_torque(model, q):
    """Return the torque that holds q at rest, G(q), (n,)."""
    q = np.atleast_2d(q)
    zero = np.zeros_like(q)
    return generalized_forces_Q(model, q, zero, zero)[0]
