# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Offline comparison of a recorded run with an independent reference (numpy; Pinocchio's route).

The reference for the same plan, never from the recorded joint values (the recorded q at
t_start only picks the inverse-geometry branch, as the paper's "a solution of the inverse
geometric model"), by one of `ROUTES`:

- 'independent' (compare_run's default): for the paper's robot the closed forms of eq. (20)-(24)
  with the closed-form 2R inverse geometry on eq. (14)-(15); for any other robot the line of
  eq. (14)-(15) rebuilt from the recorded plan (its first and last poses and its duration) and
  Q by the matrix route of eq. (7)-(13), `core.dynamics.generalized_forces` (A, the exact dA/dq,
  B, C, G: no code of the fast kernels `core.fast.dynamics` that the controller streams);
- 'matrix': the matrix route for the paper's robot too;
- 'pinocchio': Pinocchio's rnea of the recorded URDF on the same motion (`pinocchio_reference`).

The motion of the line (q, q', q'' from the plan) is `core.planner.line_motion` in every
route but the paper's closed forms: the controller's own inverse geometry and joint rates
(their fast kinematics kernels included), so the routes check the dynamics, not those. What
checks the recorded positions instead is `tip_deviations`: the forward kinematics of eq. (1)-(3)
by `core.kinematics` (numpy, not the fast kernels) of every recorded q against the line of
eq. (14) (position, and orientation for a pose task), within `TIP_TOLERANCE_M` and
`TIP_TOLERANCE_RAD`: a wrong kinematics kernel streams joint positions that are off the line.
"""
from dataclasses import dataclass

import numpy as np

from ..core import paper_2dof
from ..core.dynamics import generalized_forces
from ..core.inverse_geometry import inverse_geometry
from ..core.kinematics import tip_frame
from ..core.planner import line_motion
from ..core.sizing import motor_sizing
from ..recording.run_checks import find_jumps, Hole, hole_stall
from .pinocchio_reference import recorded_chain
from .tracking import rotation_angle

ROUTES = ('independent', 'matrix', 'pinocchio')
PAPER_ROUTE = 'paper closed forms'
MATRIX_ROUTE = 'core.dynamics matrix route eq. (7)-(13)'
# Samples per call of the matrix route: its dA/dq arrays hold 3 n^3 doubles a sample (8 MB a
# chunk for 7 joints), so that a long run needs no more memory than a short one.
MATRIX_CHUNK = 1000
# How far the recorded q may put the tip from the line of eq. (14): the inverse geometry
# converges to 1e-12 and accepts 1e-9, so a micrometre (a microradian) is a defect, not rounding.
TIP_TOLERANCE_M = 1e-6
TIP_TOLERANCE_RAD = 1e-6


@dataclass(frozen=True)
class RecordedRun:
    """A run as decoded from its file: plan, samples (by stamp) and their receive times."""

    robot: str
    model: object            # ChainModel from the recorded URDF + model parameters
    rate_hz: float
    plan_t_ns: np.ndarray    # (K,) stamps of the planned poses
    plan_x: np.ndarray       # (K, 3) planned positions, m
    plan_R: np.ndarray       # (K, 3, 3) planned orientations
    stamps_ns: np.ndarray    # (M,) JointState stamps within [t_start, t_end]
    receive_ns: np.ndarray   # (M,) their log (receive) times
    q: np.ndarray            # (M, n) recorded positions
    dq: np.ndarray           # (M, n)
    Q: np.ndarray            # (M, n) recorded efforts
    ddq: np.ndarray = None           # (M', n) from the dynamics topic (may be empty)
    terms: np.ndarray = None         # (M', 4, n) inertial, Coriolis, centrifugal, gravity
    terms_stamps_ns: np.ndarray = None
    dynamics: np.ndarray = None      # (M', 8, n) q, q', q'', Q, the four terms (NaN: absent)
    namespace: str = '/'             # of the robot in the file
    before: tuple = None             # (stamp ns, receive ns, q (n,), q' (n,)) of the last
    #                                  sample before t_start, if any (the recorder's pre-roll)
    after: tuple = None              # (stamp ns, receive ns) of the first sample after t_end
    skips: tuple = ()                # `StreamSkip`s the controller reported on /diagnostics
    run_index: int = 0               # which run of the file it is (0: the first)
    runs_in_file: int = 1            # how many runs of the robot the file holds
    stop: object = None              # `recording.stops.StopRecord` of a stop that cut it

    @property
    def grid_ns(self):
        """Return the stamps of the run's samples: the plan's, or to the cut then the stop's."""
        if self.stop is None:
            return self.plan_t_ns
        k_cut = int(np.searchsorted(self.plan_t_ns, self.stop.cut_ns))
        period_ns = 1e9 / self.rate_hz
        count = int(round((self.stop.rest_ns - self.stop.cut_ns) / period_ns))
        return np.concatenate([self.plan_t_ns[:k_cut + 1], self.stop.cut_ns + np.round(
            np.arange(1, count + 1) * period_ns).astype(np.int64)])


@dataclass(frozen=True)
class StreamSkip:
    """Samples the controller's stream skipped after a stall (its /diagnostics status)."""

    first_ns: int            # stamp of the first skipped sample
    last_ns: int             # ... and of the last
    samples: int
    stall_ms: float
    message: str             # the status message


@dataclass(frozen=True)
class Reference:
    """The independent reference on the plan's grid: t (K,) s, q, dq, ddq, Q (K, n)."""

    kind: str                # what it is, in words (compare_run's "reference: ...")
    t: np.ndarray
    x: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    Q: np.ndarray
    path_deviation: float    # max |recorded plan position - eq. (14)| over the samples, m
    route: str = ''          # which dynamics: PAPER_ROUTE, MATRIX_ROUTE or 'pinocchio rnea V'
    R: np.ndarray = None     # (K, 3, 3) orientations of eq. (14) for a pose task, else None


def is_paper_robot(model, atol=1e-12):
    """Return True when the model is the paper's arm (fig. 2 data, G = 0, its motor inertias)."""
    a = paper_2dof.PAPER
    if model.n != 2 or np.any(model.sigma != 0.0) or np.any(model.gravity != 0.0):
        return False
    if not np.allclose(model.axes, [[0, 0, 1], [0, 0, 1]], atol=atol):
        return False
    m2 = a.m2 + a.m_s
    expected = {
        'masses': [a.m1, m2],
        'coms': [[a.x_C1, 0, 0], [(a.m2 * a.x_C2 + a.m_s * a.l2) / m2, 0, 0]],
        'motor_inertias': [a.I_m1, a.I_m2],
        'origin2': [a.l1, 0, 0],
        'tip': [a.l2, 0, 0],
        'Izz1': a.I_z1,
        'Izz2': (a.I_z2 + a.I_zs + a.m2 * (a.x_C2 - (a.m2 * a.x_C2 + a.m_s * a.l2) / m2) ** 2
                 + a.m_s * (a.l2 - (a.m2 * a.x_C2 + a.m_s * a.l2) / m2) ** 2),
    }
    got = {
        'masses': model.masses, 'coms': model.coms, 'motor_inertias': model.motor_inertias,
        'origin2': model.joint_origins[1][:3, 3], 'tip': model.tip_offset[:3, 3],
        'Izz1': model.inertias[0][2, 2], 'Izz2': model.inertias[1][2, 2],
    }
    return (all(np.allclose(got[k], v, atol=1e-9) for k, v in expected.items())
            and np.allclose(model.joint_origins[0], np.eye(4), atol=atol))


def matrix_forces(model, q, dq, ddq, chunk=MATRIX_CHUNK):
    """Return Q (N, n) of eq. (7)-(13) by the matrix route, `MATRIX_CHUNK` samples a call."""
    out = np.empty(np.shape(q))
    for k in range(0, len(q), chunk):
        part = slice(k, k + chunk)
        out[part] = generalized_forces(model, q[part], dq[part], ddq[part]).Q
    return out


def tip_deviations(model, q, x, R=None, chunk=10 * MATRIX_CHUNK):
    """
    Return (|tip - x| (N,) m, rotation angle of R^T R_tip (N,) rad or None) at q (N, n).

    The tip by the forward kinematics of eq. (1)-(3), `core.kinematics.tip_frame` (numpy);
    x (N, 3) and R (N, 3, 3) (None: position task) the line of eq. (14) at the same samples.
    """
    distance = np.empty(len(q))
    angle = None if R is None else np.empty(len(q))
    for k in range(0, len(q), chunk):
        part = slice(k, k + chunk)
        frames = tip_frame(model, q[part])
        distance[part] = np.linalg.norm(frames[:, :3, 3] - x[part], axis=1)
        if R is not None:
            angle[part] = rotation_angle(R[part], frames[:, :3, :3])
    return distance, angle


def _paper_motion(run, start, goal, t_f):
    """Return (t, x, q, dq, ddq, Q) of the paper's closed forms, eq. (14)-(24)."""
    elbow = 1 if run.q.size == 0 or run.q[0, 1] >= 0 else -1
    t, q, dq, ddq, Q = paper_2dof.paper_case(run.rate_hz, tuple(start[:2]), tuple(goal[:2]),
                                             t_f, elbow)
    x = np.column_stack(paper_2dof.forward_geometry_2r(q[:, 0], q[:, 1], paper_2dof.PAPER.l1,
                                                       paper_2dof.PAPER.l2))
    return t, np.column_stack([x, np.zeros(len(x))]), q, dq, ddq, Q


def _line_motion(run, start, goal, t_f):
    """Return (t, x, R or None, q, dq, ddq) of the line of eq. (14)-(15) from the plan."""
    model = run.model
    six = model.task_dim == 6
    R_start, R_goal = (run.plan_R[0], run.plan_R[-1]) if six else (None, None)
    seed = run.q[0] if run.q.size else np.zeros(model.n)
    q0 = inverse_geometry(model, start[None], seed, None if R_start is None
                          else R_start[None])[0]
    path, q, dq, ddq = line_motion(model, q0, start, goal, t_f, run.rate_hz, R_start, R_goal)
    return path.t, path.x, path.R if six else None, q, dq, ddq


def _pinocchio_forces(model, q, dq, ddq):
    """Return (Q (N, n) by Pinocchio's rnea of the recorded robot, its route, its words)."""
    chain = recorded_chain(model)
    route = f'pinocchio rnea {chain.version}'
    return chain.rnea(q, dq, ddq), route, (
        f'{route} of the recorded URDF ({chain.count_locked} joint(s) locked, armature = motor '
        'inertias)')


def reference(run, route='independent'):
    """Return the `Reference` of the recorded plan by route, one of `ROUTES` (module doc)."""
    if route not in ROUTES:
        raise ValueError(f'reference {route!r}: expected one of {", ".join(ROUTES)}')
    K = len(run.plan_t_ns)
    t_f = (run.plan_t_ns[-1] - run.plan_t_ns[0]) * 1e-9
    start, goal = run.plan_x[0], run.plan_x[-1]
    if K < 2:
        raise ValueError('the recorded plan has fewer than 2 samples')
    if is_paper_robot(run.model) and route != 'matrix':
        t, x, q, dq, ddq, Q = _paper_motion(run, start, goal, t_f)
        R = None
        name, words = PAPER_ROUTE, 'closed form eq. (20)-(24), closed-form 2R inverse geometry'
        motion = 'the closed-form 2R inverse geometry'
    else:
        t, x, R, q, dq, ddq = _line_motion(run, start, goal, t_f)
        motion = 'eq. (14)-(15) from the recorded plan'
        name, words = MATRIX_ROUTE, f'{MATRIX_ROUTE} on {motion}'
        Q = None if route == 'pinocchio' else matrix_forces(run.model, q, dq, ddq)
    if route == 'pinocchio':
        Q, name, words = _pinocchio_forces(run.model, q, dq, ddq)
        words = f'{words} on {motion}'
    if len(t) != K:
        raise ValueError(f'the recorded plan has {K} samples, the reference {len(t)}: rate '
                         f'{run.rate_hz:g} Hz and duration {t_f:.9g} s disagree')
    deviation = float(np.max(np.linalg.norm(run.plan_x - x, axis=1)))
    return Reference(words, t, x, q, dq, ddq, Q, deviation, name, R)


def first_of_each(sorted_keys):
    """Return the mask of the first of each run of equal values in a sorted array (any size)."""
    return np.diff(sorted_keys, prepend=sorted_keys[:1] - 1) > 0


def grid_indices(run):
    """
    Return (index on the run's grid per recorded sample, off-grid mask) for the stamps.

    The plan's grid t_start + round(k period); after a stop's cut the stop's, cut + round(j
    period) (`RecordedRun.grid_ns`).
    """
    period_ns = 1e9 / run.rate_hz
    rel = run.stamps_ns - run.plan_t_ns[0]
    k = np.round(rel / period_ns).astype(np.int64)
    off = np.abs(rel - np.round(k * period_ns)) > 0.5
    if run.stop is not None:
        after = run.stamps_ns > run.stop.cut_ns
        k_cut = int(round((run.stop.cut_ns - run.plan_t_ns[0]) / period_ns))
        rel = run.stamps_ns[after] - run.stop.cut_ns
        j = np.round(rel / period_ns).astype(np.int64)
        k[after], off[after] = k_cut + j, np.abs(rel - np.round(j * period_ns)) > 0.5
    return k, off


def _unique_samples(run):
    """Return the positions of the recorded samples sorted by stamp, each stamp once."""
    order = np.argsort(run.stamps_ns, kind='stable')
    return order[first_of_each(run.stamps_ns[order])]


def _explained(hole, run, period_ns):
    """Return the hole with what the controller's /diagnostics say of it, if any status does."""
    t0 = int(run.plan_t_ns[0])
    first = t0 + round(hole.first * period_ns)
    last = t0 + round((hole.first + hole.count - 1) * period_ns)
    for skip in run.skips:
        if skip.first_ns <= last and skip.last_ns >= first:
            stall = int(round(skip.stall_ms * 1e6)) or hole.stall_ns or 1
            return Hole(hole.first, hole.count, stall, skip.message)
    return hole


def run_holes(run):
    """
    Return the `Hole`s of the plan's grid between recorded samples (before and after it too).

    The samples bounding a hole: the recorded ones on the grid, the last one before t_start
    and the first one after t_end (if the file holds them). A hole is skipped after a stall
    when its samples' receive times say so (`run_checks.hole_stall`; the file has no
    publication sequence numbers) or when a /diagnostics skip status of the controller covers
    it (its stall and message then), else lost.
    """
    K = len(run.grid_ns)
    t0 = int(run.plan_t_ns[0])
    period_ns = 1e9 / run.rate_hz
    k, off = grid_indices(run)
    valid = np.flatnonzero(~off & (k >= 0) & (k < K))
    order = valid[np.argsort(k[valid], kind='stable')]
    order = order[first_of_each(k[order])]
    stamps = [int(v) for v in run.stamps_ns[order]]
    received = [int(v) for v in run.receive_ns[order]]
    if run.before is not None:
        stamps, received = [run.before[0]] + stamps, [run.before[1]] + received
    if run.after is not None:
        stamps, received = stamps + [run.after[0]], received + [run.after[1]]
    holes = [] if run.before is not None else _skipped_head(run, stamps, period_ns)
    for i in range(len(stamps) - 1):
        first = max(int(np.floor((stamps[i] - t0) / period_ns + 1e-6)) + 1, 0)
        last = min(int(np.ceil((stamps[i + 1] - t0) / period_ns - 1e-6)) - 1, K - 1)
        if last >= first:
            stall = hole_stall(last - first + 1, stamps[i + 1] - stamps[i],
                               received[i + 1] - received[i], period_ns)
            holes.append(_explained(Hole(first, last - first + 1, stall), run, period_ns))
    return holes


def _skipped_head(run, stamps, period_ns):
    """
    Return [the `Hole` of the samples before the first recorded one] if /diagnostics skipped them.

    With no sample before t_start in the file, nothing in the data bounds them: only a skip
    status of the controller that covers them says the stream skipped them (else []).
    """
    K, t0 = len(run.grid_ns), int(run.plan_t_ns[0])
    count = K if not stamps else min(int(round((stamps[0] - t0) / period_ns)), K)
    if count <= 0:
        return []
    hole = _explained(Hole(0, count), run, period_ns)
    return [hole] if hole.note else []


def run_jumps(run):
    """
    Return (samples with a position jump, the first `run_checks.Jump` or None) of the run.

    Its recorded samples by stamp (each once), after the last one before t_start if the file
    holds it: consecutive ones are judged by `run_checks.find_jumps`.
    """
    first = _unique_samples(run)
    t, q, dq = run.stamps_ns[first], run.q[first], run.dq[first]
    if run.before is not None:
        stamp, _, q0, dq0 = run.before
        t, q, dq = np.r_[stamp, t], np.vstack([q0, q]), np.vstack([dq0, dq])
    return find_jumps(t, q, dq, 1e9 / run.rate_hz, int(run.plan_t_ns[0]),
                      int(run.grid_ns[-1]), run.model.joint_names)


def joint_unit(model, name):
    """Return the unit of a joint's position: 'm' (prismatic) or 'rad'."""
    return 'm' if model.sigma[list(model.joint_names).index(name)] else 'rad'


@dataclass(frozen=True)
class JointReport:
    name: str
    peak: float
    peak_t: float
    minimum: float
    minimum_t: float
    max_error: float
    max_error_t: float
    max_error_sample: int
    rms_error: float


def compare(run, ref):
    """Return (facts dict, [JointReport]) comparing recorded efforts with the reference."""
    K = len(ref.t)
    k, off = grid_indices(run)
    valid = (k >= 0) & (k < K) & ~off
    counts = np.bincount(k[valid], minlength=K)
    missing = np.flatnonzero(counts == 0)
    duplicated = np.flatnonzero(counts > 1)
    # One recorded sample per grid index (the first) for the error.
    order = np.argsort(k[valid], kind='stable')
    kv = k[valid][order]
    first = first_of_each(kv)
    idx = kv[first]
    chosen = np.flatnonzero(valid)[order][first]     # those samples, in the recorded arrays
    err = run.Q[chosen] - ref.Q[idx]
    distance, angle = tip_deviations(run.model, run.q[chosen], ref.x[idx],
                                     None if ref.R is None else ref.R[idx])
    t_rel = (run.stamps_ns - run.plan_t_ns[0]) * 1e-9
    period = 1.0 / run.rate_hz
    recv = np.sort(run.receive_ns) * 1e-9
    period_err = float(np.max(np.abs(np.diff(recv) - period))) if len(recv) > 1 else 0.0
    joints = []
    for j, name in enumerate(run.model.joint_names):
        if len(idx):
            e = np.abs(err[:, j])
            w = int(np.argmax(e))
            pk, mn = int(np.argmax(run.Q[:, j])), int(np.argmin(run.Q[:, j]))
            joints.append(JointReport(name, float(run.Q[pk, j]), float(t_rel[pk]),
                                      float(run.Q[mn, j]), float(t_rel[mn]), float(e[w]),
                                      float(ref.t[idx[w]]), int(idx[w]),
                                      float(np.sqrt(np.mean(err[:, j] ** 2)))))
        else:
            joints.append(JointReport(name, *([float('nan')] * 6), -1, float('nan')))
    facts = {
        'robot': run.robot,
        'reference': ref.kind,
        'reference_route': ref.route,
        'duration_s': float(ref.t[-1]),
        'rate_hz': float(run.rate_hz),
        'samples_expected': int(K),
        'samples_recorded': int(len(run.stamps_ns)),
        'missing_samples': [int(v) for v in missing],
        'duplicated_samples': [int(v) for v in duplicated],
        'off_grid_samples': int(np.count_nonzero(off)),
        'largest_period_error_s': period_err,
        'plan_path_deviation_m': ref.path_deviation,
        'run_index': int(run.run_index),
        'runs_in_file': int(run.runs_in_file),
    }
    facts.update(_tip_facts(distance, angle, idx))
    facts.update(check_facts(run))
    return facts, joints


def _tip_facts(distance, angle, idx):
    """Return the facts of `tip_deviations` at the grid indices idx: largest, where."""
    def largest(values):
        if values is None or not len(values):
            return None, None
        w = int(np.argmax(values))
        return float(values[w]), int(idx[w])
    (m, m_at), (rad, rad_at) = largest(distance), largest(angle)
    return {'tip_deviation_m': m, 'tip_deviation_sample': m_at,
            'tip_rotation_deviation_rad': rad, 'tip_rotation_deviation_sample': rad_at}


def check_facts(run):
    """Return the facts of the holes (`run_holes`) and the position jumps (`run_jumps`)."""
    holes = run_holes(run)
    jumps, jump = run_jumps(run)
    return {
        'holes': [{'first_sample': h.first, 'samples': h.count,
                   'kind': 'skipped' if h.skipped else 'lost',
                   'stall_ms': h.stall_ns / 1e6 if h.skipped else None,
                   'diagnostics': h.note or None} for h in holes],
        'samples_skipped': sum(h.count for h in holes if h.skipped),
        'samples_lost': sum(h.count for h in holes if not h.skipped),
        'position_jumps': jumps,
        'first_position_jump': None if jump is None else dict(
            jump.__dict__, unit=joint_unit(run.model, jump.joint), allowed=jump.allowed,
            tolerance=jump.tolerance,
            text=jump.describe(joint_unit(run.model, jump.joint))),
    }


def verdict(facts, joints, tolerance):
    """Return (ok, reason): max error <= tolerance and no missing/duplicated/off-grid sample."""
    reasons = []
    if facts['missing_samples']:
        k = facts['missing_samples'][0]
        reasons.append(f'{len(facts["missing_samples"])} sample(s) missing, first: sample {k} '
                       f'(t = {k / facts["rate_hz"]:.6f} s)')
    if facts['duplicated_samples']:
        k = facts['duplicated_samples'][0]
        reasons.append(f'{len(facts["duplicated_samples"])} sample(s) duplicated, first: '
                       f'sample {k} (t = {k / facts["rate_hz"]:.6f} s)')
    if facts['off_grid_samples']:
        reasons.append(f'{facts["off_grid_samples"]} sample(s) stamped off the grid')
    jump = facts.get('first_position_jump')
    if jump is not None:
        more = (f' ({facts["position_jumps"]} samples with a position jump)'
                if facts['position_jumps'] > 1 else '')
        reasons.append(jump['text'] + more)
    reasons += _tip_reasons(facts)
    for jr in joints:
        if not jr.max_error <= tolerance:
            reasons.append(f'joint {jr.name!r}: |recorded - reference| = {jr.max_error:.3g} N m '
                           f'> tolerance {tolerance:g} at t = {jr.max_error_t:.6f} s '
                           f'(sample {jr.max_error_sample})')
    return (not reasons), '; '.join(reasons)


def _tip_reasons(facts):
    """Return the reasons of a recorded q whose tip is off the line (`tip_deviations`)."""
    reasons = []
    where = ' (forward kinematics eq. (1)-(3) of the recorded q against eq. (14))'
    m, rad = facts.get('tip_deviation_m'), facts.get('tip_rotation_deviation_rad')
    if m is not None and not m <= TIP_TOLERANCE_M:
        reasons.append(f'the recorded joint positions put the tip {m:.3g} m from the line at '
                       f'sample {facts["tip_deviation_sample"]} (tolerance {TIP_TOLERANCE_M:g} '
                       f'm){where}')
    if rad is not None and not rad <= TIP_TOLERANCE_RAD:
        reasons.append(f'the recorded joint positions turn the tip {rad:.3g} rad from the '
                       f'line at sample {facts["tip_rotation_deviation_sample"]} (tolerance '
                       f'{TIP_TOLERANCE_RAD:g} rad){where}')
    return reasons


def run_sizing(run):
    """
    Return (MotorSizing, samples) of the recorded joint_states samples, or (None, 0) if none.

    The samples by stamp, each stamp once (the first recorded), t = stamp - t_start in s; their
    q' and Q: `core.sizing.motor_sizing` (peaks, RMS and energies by the trapezoid rule over the
    recorded samples: a missing sample widens one step).
    """
    if not len(run.stamps_ns):
        return None, 0
    first = _unique_samples(run)
    t = (run.stamps_ns[first] - run.plan_t_ns[0]) / 1e9
    return motor_sizing(t, run.dq[first], run.Q[first]), len(first)


def sizing_units(model, j):
    """Return the units of the sizing figures of joint j (prismatic: N and m/s)."""
    force, speed = ('N', 'm/s') if model.sigma[j] else ('N m', 'rad/s')
    return {'peak_torque': force, 'rms_torque': force, 'peak_speed': speed, 'peak_power': 'W',
            'positive_energy': 'J', 'regenerated_energy': 'J'}


def sizing_rows(run, sizing):
    """Return one dict per joint: name, the six figures of `MotorSizing.rows` and their units."""
    rows = sizing.rows(run.model.joint_names)
    for j, row in enumerate(rows):
        row['units'] = sizing_units(run.model, j)
    return rows
