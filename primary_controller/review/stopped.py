# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A run a stop cut (~/stops in the file): its reference to the cut, then the stop recomputed.

The samples up to the cut are judged against the plan's reference (`comparison.reference`) as
any run; the stop's (cut..rest) against a stop recomputed from the recorded cut state (q, q',
q'' of the stop record, which must equal the recorded cut sample: its joint_states q, q' and
its ~/dynamics q'' bit for bit) by eq. (S1)-(S2) (`core.stopping.stop_motion` with the
recorded duration and rate), its torques by the reference's own route (the paper's closed
forms eq. (20)-(24), the matrix route of eq. (7)-(13), or Pinocchio's rnea) and its tip by the
forward kinematics of eq. (1)-(3) of that q (the stop leaves the line of eq. (14)). Such a run
is never a PASS of the full line: compare_run says STOPPED when both parts match.
"""
import numpy as np

from ..core import paper_2dof
from ..core.kinematics import tip_frame
from ..core.stopping import stop_motion
from .comparison import matrix_forces, PAPER_ROUTE, Reference


def stop_reference(run, ref):
    """
    Return the `Reference` of a stopped run: ref (the plan's) to the cut, then the stop's.

    On `RecordedRun.grid_ns`; ValueError when the stop record disagrees with the grid (its
    rest is not cut + its duration on the rate grid).
    """
    stop = run.stop
    k_cut = int(np.searchsorted(run.plan_t_ns, stop.cut_ns))
    t, q, dq, ddq = stop_motion(stop.q_cut, stop.dq_cut, stop.ddq_cut, stop.duration,
                                run.rate_hz)
    grid = run.grid_ns
    if len(grid) != k_cut + 1 + len(t):
        raise ValueError(f'the stop record says {stop.duration:.9g} s from {stop.cut_ns} to '
                         f'{stop.rest_ns} ns: {len(grid) - k_cut - 1} samples at '
                         f'{run.rate_hz:g} Hz, eq. (S1)-(S2) {len(t)}')
    Q = stop_forces(run.model, q, dq, ddq, ref.route)
    frames = tip_frame(run.model, q)
    t_cut = (stop.cut_ns - int(run.plan_t_ns[0])) * 1e-9

    def joined(before, after):
        return np.concatenate([before[:k_cut + 1], after])
    return Reference(
        f'{ref.kind}; from the cut: eq. (S1)-(S2) from the recorded cut state, the same '
        'route', joined(ref.t, t_cut + t), joined(ref.x, frames[:, :3, 3]), joined(ref.q, q),
        joined(ref.dq, dq), joined(ref.ddq, ddq), joined(ref.Q, Q), ref.path_deviation,
        ref.route, None if ref.R is None else joined(ref.R, frames[:, :3, :3]))


def stop_forces(model, q, dq, ddq, route):
    """Return Q (N, n) of the stop's (q, q', q'') by the reference's route (module docstring)."""
    if route == PAPER_ROUTE:
        return paper_2dof.motor_torques(q, dq, ddq)
    if route.startswith('pinocchio'):
        from .pinocchio_reference import recorded_chain
        return recorded_chain(model).rnea(q, dq, ddq)
    return matrix_forces(model, q, dq, ddq)


def cut_reasons(run):
    """
    Return the reasons the recorded cut sample is not the stop record's cut state ([] if it is).

    Its joint_states q and q' and its ~/dynamics q'' (when recorded) against q_cut, dq_cut,
    ddq_cut, bit for bit: the stop is recomputed from the record, so it must be that sample.
    """
    stop = run.stop
    at = np.flatnonzero(run.stamps_ns == stop.cut_ns)
    if not len(at):
        return [f'the cut sample ({stop.cut_ns} ns) is not in the file']
    i = int(at[0])
    pairs = [('q', run.q[i], stop.q_cut), ("q'", run.dq[i], stop.dq_cut)]
    dyn = np.flatnonzero(run.terms_stamps_ns == stop.cut_ns) if run.ddq is not None else ()
    if len(dyn):
        pairs.append(("q''", run.ddq[int(dyn[0])], stop.ddq_cut))
    reasons = []
    for name, recorded, said in pairs:
        recorded, said = np.asarray(recorded, dtype=float), np.asarray(said, dtype=float)
        if recorded.shape != said.shape or not np.array_equal(recorded, said):
            reasons.append(f"the stop record's {name} at the cut {said.tolist()} is not the "
                           f"recorded cut sample's {recorded.tolist()}")
    return reasons


def stopped_facts(run, planned_s):
    """Return the JSON facts of the stop (`stopped_at`): stamps ns, times s from t_start."""
    stop, t0 = run.stop, int(run.plan_t_ns[0])
    return {'cut_ns': stop.cut_ns, 'rest_ns': stop.rest_ns, 't_cut_s': (stop.cut_ns - t0) / 1e9,
            't_rest_s': (stop.rest_ns - t0) / 1e9, 'planned_duration_s': planned_s,
            'duration_s': stop.duration, 'stop_time_s': stop.stop_time,
            'withdrawn': list(stop.withdrawn)}


def stopped_line(facts, joints, tolerance):
    """Return the verdict line of a stopped run whose samples match the model."""
    stop = facts['stopped_at']
    worst = max(j.max_error for j in joints)
    return (f'STOPPED at {stop["t_cut_s"]:.3f} s (of the planned {stop["planned_duration_s"]:.6g}'
            f' s; at rest at {stop["t_rest_s"]:.3f} s): the samples before the cut and the stop '
            f'segment match the model (max error {worst:.3g} N m, within {tolerance:g})')
