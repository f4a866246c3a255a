# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Stopping a motion: a planned deceleration to rest from the state of one tick, and its bounds.

Not in the paper, which plans lines from rest to rest: a stop starts from whatever state the
stream is at. From (q0, q'0, q''0) at the tick the stop takes effect, each joint's velocity is the
cubic Hermite polynomial that starts with q'0 and slope q''0 and reaches rest with zero slope at T

    q'(s) = q'0 (2 s^3 - 3 s^2 + 1) + q''0 T (s^3 - 2 s^2 + s),    s = t / T        (S1)

so that q, q' and q'' are continuous at the seam and q''' is bounded: Q of eq. (7), which is
linear in q'' and smooth in q and q', changes at a bounded rate. Its integral gives the positions

    q(s) = q0 + T [q'0 (s^4/2 - s^3 + s) + q''0 T (s^4/4 - 2 s^3/3 + s^2/2)]          (S2)

at rest in q0 + T (q'0 / 2 + q''0 T / 12). The torques come from the same model as every plan
(`fast.dynamics.generalized_forces`, eq. (7)-(13)). Units: s, rad (m), rad/s, rad/s^2.
"""
from dataclasses import dataclass

import numpy as np

from .dynamics import TorqueTerms
from .errors import PlanRejected
from .fast.dynamics import generalized_forces, generalized_forces_Q


@dataclass(frozen=True)
class StopPlan:
    """A stop: samples k = 1..K at t = k / rate_hz after the stop tick, the last at rest."""

    t: np.ndarray          # (K,) s after the stop tick
    q: np.ndarray          # (K, n)
    dq: np.ndarray         # (K, n)
    ddq: np.ndarray        # (K, n)
    terms: TorqueTerms     # Q and its parts, (K, n) each
    duration: float        # s, on the sample grid (K / rate_hz)
    notes: tuple           # why the duration differs from the one asked for, if it does


def stop_motion(q0, dq0, ddq0, duration, rate_hz):
    """Return (t (K,), q, dq, ddq (K, n)) of eq. (S1)-(S2): K = ceil(duration rate_hz) samples."""
    q0, dq0, ddq0 = (np.asarray(v, dtype=float) for v in (q0, dq0, ddq0))
    K = max(1, int(np.ceil(duration * rate_hz - 1e-9)))
    T = K / rate_hz
    t = np.arange(1, K + 1) / rate_hz
    s = (t / T)[:, None]
    s2, s3, s4 = s * s, s * s * s, s * s * s * s
    dq = dq0 * (2 * s3 - 3 * s2 + 1) + ddq0 * T * (s3 - 2 * s2 + s)
    ddq = dq0 * (6 * s2 - 6 * s) / T + ddq0 * (3 * s2 - 4 * s + 1)
    q = q0 + T * (dq0 * (s4 / 2 - s3 + s) + ddq0 * T * (s4 / 4 - 2 * s3 / 3 + s2 / 2))
    return t, q, dq, ddq


def rest_position(q0, dq0, ddq0, duration):
    """Return where eq. (S2) comes to rest after `duration` s: q0 + T (q'0/2 + q''0 T/12), (n,)."""
    q0, dq0, ddq0 = (np.asarray(v, dtype=float) for v in (q0, dq0, ddq0))
    return q0 + duration * (dq0 / 2 + ddq0 * duration / 12)


def _within_position_limits(model, q):
    return bool(np.all(q >= model.lower - 1e-12) and np.all(q <= model.upper + 1e-12))


def stop_plan(model, q0, dq0, ddq0, stop_time, rate_hz):
    """
    Return the `StopPlan` from (q0, q'0, q''0) (n,) to rest within stop_time s; PlanRejected.

    When stopping in stop_time would carry a joint past its position limits, the stop is made
    shorter on the sample grid (the longest that stays within them; said in `notes`); when even
    one period does, PlanRejected names the joint.
    """
    K_asked = max(1, int(np.ceil(stop_time * rate_hz - 1e-9)))
    notes = ()
    for K in range(K_asked, 0, -1):
        t, q, dq, ddq = stop_motion(q0, dq0, ddq0, K / rate_hz, rate_hz)
        if _within_position_limits(model, q):
            break
    else:
        outside = (q < model.lower - 1e-12) | (q > model.upper + 1e-12)
        j = int(np.argmax(outside.any(axis=0)))
        raise PlanRejected(f'no stop keeps joint {model.joint_names[j]!r} within its position '
                           f'limits [{model.lower[j]:.6g}, {model.upper[j]:.6g}]')
    if K != K_asked:
        notes = (f'stop shortened to {K / rate_hz:.6g} s (asked {K_asked / rate_hz:.6g} s) to '
                 'stay within the position limits',)
    return StopPlan(t, q, dq, ddq, generalized_forces(model, q, dq, ddq), K / rate_hz, notes)


CHECK_POINTS = 200   # a stop's limits are checked at this many instants at least (not samples)


def _worst_effort(model, q0, dq0, duration, rate_hz):
    """Return (max |Q| / effort, joint, |Q| N m there) over the stop from (q0, dq0, 0) (dense)."""
    dense = max(rate_hz, CHECK_POINTS / duration)
    _, q, dq, ddq = stop_motion(q0, dq0, np.zeros_like(dq0), duration, dense)
    Q = generalized_forces_Q(model, np.vstack([q0, q]), np.vstack([dq0, dq]),
                             np.vstack([np.zeros_like(dq0), ddq]))
    ratio = np.abs(Q) / model.effort
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return float(ratio[k, j]), int(j), float(abs(Q[k, j]))


def _worst_effort_ratio(model, q0, dq0, duration, rate_hz):
    """Return max |Q| / effort limit over the stop from (q0, dq0, 0) in duration s (dense)."""
    return _worst_effort(model, q0, dq0, duration, rate_hz)[0]


def stop_cases(model, q):
    """Return the velocities the shortest stop is checked from: each joint at +-its limit, all."""
    n = model.n
    limits = np.where(np.isfinite(model.velocity), model.velocity, 0.0)
    cases = []
    for j in range(n):
        if limits[j] > 0:
            for sign in (1.0, -1.0):
                dq = np.zeros(n)
                dq[j] = sign * limits[j]
                cases.append(dq)
    if np.count_nonzero(limits) > 1:
        cases += [limits.copy(), -limits]
    return cases


def minimum_stop_time(model, q, rate_hz, max_time=60.0):
    """
    Return the shortest stop (s, on the grid) from q (n,) within the effort limits.

    Checked from every case of `stop_cases` (each joint at its velocity limit, either way, and
    all at once), q'' = 0 at the stop tick; inf when no stop up to max_time s is (gravity alone
    over a limit). Joints without a finite velocity limit are not moved.
    """
    cases = stop_cases(model, np.asarray(q, dtype=float))
    if not cases:
        return 1.0 / rate_hz

    def ok(K):
        return all(_worst_effort_ratio(model, q, dq, K / rate_hz, rate_hz) <= 1.0
                   for dq in cases)

    hi = int(np.ceil(max_time * rate_hz))
    if not ok(hi):
        return float('inf')
    lo = 1
    if ok(lo):
        return lo / rate_hz
    while hi - lo > 1:           # ok(hi), not ok(lo): |Q| falls as the stop lengthens
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi / rate_hz


@dataclass(frozen=True)
class StopShortfall:
    """A stop_time too short for the effort limits: the shortest that works and why."""

    minimum: float         # s, on the grid (minimum_stop_time)
    joint: int             # the joint over its effort limit at the asked stop_time
    torque: float          # |Q| there, N m (N)


def stop_time_shortfall(model, q, stop_time, rate_hz):
    """
    Return a `StopShortfall` when stops of stop_time s from q (n,) exceed the effort limits.

    The stops of `stop_cases` (from the velocity limits, q'' = 0) are checked; None when they
    stay within the limits, and None too when no stop up to 60 s does (the centrifugal and
    gravity torques at the velocity limits alone exceed an effort limit: no stop_time helps,
    and a plan's samples are checked against the limits themselves).
    """
    q = np.asarray(q, dtype=float)
    K = max(1, int(np.ceil(stop_time * rate_hz - 1e-9)))
    worst = max((_worst_effort(model, q, dq, K / rate_hz, rate_hz)
                 for dq in stop_cases(model, q)), default=(0.0, 0, 0.0))
    if worst[0] <= 1.0:
        return None
    minimum = minimum_stop_time(model, q, rate_hz)
    if not np.isfinite(minimum):
        return None
    return StopShortfall(minimum, worst[1], worst[2])


def first_rate_violation(Q, rate_hz, max_rate, before=None):
    """
    Return (k, j, rate) of the first torque step over max_rate (n,) N m/s, or None.

    Q (N, n) sampled at rate_hz; before (n,): the torque commanded just before Q[0] (the seam:
    k = 0 is the step before -> Q[0], k >= 1 the step Q[k-1] -> Q[k]). Unbounded joints: inf.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    rows = Q if before is None else np.vstack([before, Q])
    rate = np.abs(np.diff(rows, axis=0)) * rate_hz
    over = rate > np.asarray(max_rate, dtype=float)
    if not np.any(over):
        return None
    k, j = np.unravel_index(int(np.argmax(over)), over.shape)
    return (int(k) if before is not None else int(k) + 1), int(j), float(rate[k, j])
