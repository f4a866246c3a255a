# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Tracking of a plan by the plant (pure numpy; the figure with matplotlib, Agg).

From the planned samples (stamps, tip positions, q) and the plant's samples (stamps, q, tip
positions; `/plant/joint_states` and `/plant/tip_pose`, or `sim.simulate`), matched by their
exact stamps (the plant stamps each output with the sample it simulated to): per joint the max
and RMS of q_plant - q_plan, the tip's distance from the planned line (the segment from the
first to the last planned position, eq. (14)), the tip error at the same stamp
|x_plant - x_plan|, and the errors at the last planned sample.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Tracking:
    """
    The tracking figures of one plan; distances in m, joint errors in rad or m.

    t (K,) s from the first planned stamp, of the K matched samples; joint_error (K', n)
    q_plant - q_plan at joint_t (K',) s (empty without q); line_deviation (K,) tip distance
    from the planned line; tip_error (K,) |x_plant - x_plan|; planned_x, plant_x (K, 3);
    orientation_error (K,) rad (empty without rotations). Maxima come with their time (s);
    final_*: at the last planned stamp (nan when the plant has no sample there).
    """

    joint_names: tuple
    planned_samples: int
    matched_samples: int
    t: np.ndarray
    planned_x: np.ndarray
    plant_x: np.ndarray
    joint_t: np.ndarray
    joint_error: np.ndarray
    max_joint_error: np.ndarray
    max_joint_error_t: np.ndarray
    rms_joint_error: np.ndarray
    line_deviation: np.ndarray
    max_line_deviation: float
    max_line_deviation_t: float
    tip_error: np.ndarray
    max_tip_error: float
    rms_tip_error: float
    final_position_error: float
    final_joint_error: np.ndarray
    orientation_error: np.ndarray
    max_orientation_error: float

    @property
    def missing_samples(self):
        """Return the number of planned samples the plant has no sample for."""
        return self.planned_samples - self.matched_samples


def line_distance(x, start, goal):
    """Return the distances (K,) m of points x (K, 3) from the segment start -> goal (3,)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    a = np.asarray(start, dtype=float)
    d = np.asarray(goal, dtype=float) - a
    length2 = float(d @ d)
    s = np.zeros(len(x)) if length2 == 0.0 else np.clip((x - a) @ d / length2, 0.0, 1.0)
    return np.linalg.norm(x - (a + s[:, None] * d), axis=1)


def rotation_angle(R_a, R_b):
    """Return the angles (K,) rad of the rotations R_a^T R_b, R_a and R_b (K, 3, 3)."""
    D = np.einsum('kji,kjl->kil', np.asarray(R_a, dtype=float), np.asarray(R_b, dtype=float))
    skew = np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]],
                    axis=1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1),
                      0.5 * (np.trace(D, axis1=1, axis2=2) - 1.0))


def _matched(plan_t_ns, other_t_ns):
    """Return (indices into plan, indices into other) of the stamps both have."""
    _, i, j = np.intersect1d(np.asarray(plan_t_ns, dtype=np.int64),
                             np.asarray(other_t_ns, dtype=np.int64), return_indices=True)
    return i, j


def tracking(plan_t_ns, plan_x, plan_q, plant_t_ns, plant_q, plant_x, joint_names=None,
             plan_q_t_ns=None, plan_R=None, plant_R=None):
    """
    Return the `Tracking` of a plan (N samples) by the plant (M samples), matched by stamp.

    plan_t_ns (N,) int ns, plan_x (N, 3) m, plan_q (N', n) or None, at plan_q_t_ns (N',)
    (default plan_t_ns: e.g. the recorded /joint_states positions and their stamps);
    plant_t_ns (M,), plant_q (M, n) or None, plant_x (M, 3); plan_R (N, 3, 3), plant_R
    (M, 3, 3) optional rotations. The planned line runs from plan_x[0] to plan_x[-1].
    """
    plan_t_ns = np.asarray(plan_t_ns, dtype=np.int64)
    plan_x = np.asarray(plan_x, dtype=float).reshape(-1, 3)
    plant_t_ns = np.asarray(plant_t_ns, dtype=np.int64)
    plant_x = np.asarray(plant_x, dtype=float).reshape(-1, 3)
    if len(plan_t_ns) == 0 or len(plan_x) != len(plan_t_ns) or len(plant_x) != len(plant_t_ns):
        raise ValueError(f'tracking: {len(plan_t_ns)} planned stamps, {len(plan_x)} planned '
                         f'positions, {len(plant_t_ns)} plant stamps, {len(plant_x)} plant '
                         'positions: expected a non-empty plan and one position per stamp')
    i, j = _matched(plan_t_ns, plant_t_ns)
    t = (plan_t_ns[i] - plan_t_ns[0]) * 1e-9
    line = line_distance(plant_x[j], plan_x[0], plan_x[-1])
    tip = np.linalg.norm(plant_x[j] - plan_x[i], axis=1)
    n = 0 if plan_q is None else np.asarray(plan_q).shape[1]
    names = tuple(f'joint{k + 1}' for k in range(n)) if joint_names is None else \
        tuple(joint_names)[:n]
    joint_error = np.zeros((0, n))
    final_joint = np.full(n, np.nan)
    if plan_q is not None and plant_q is not None:
        q_t = plan_t_ns if plan_q_t_ns is None else np.asarray(plan_q_t_ns, dtype=np.int64)
        a, b = _matched(q_t, plant_t_ns[j])
        plant_q = np.asarray(plant_q, dtype=float)[j]
        joint_error = plant_q[b] - np.asarray(plan_q, dtype=float)[a]
        last = np.flatnonzero(q_t[a] == plan_t_ns[-1])
        if last.size:
            final_joint = joint_error[last[0]]
        t_q = (q_t[a] - plan_t_ns[0]) * 1e-9
    else:
        t_q = np.zeros(0)
    abs_err = np.abs(joint_error)
    worst = np.argmax(abs_err, axis=0) if len(abs_err) else np.zeros(n, dtype=int)
    orientation = np.zeros(0)
    if plan_R is not None and plant_R is not None and len(i):
        orientation = rotation_angle(np.asarray(plan_R)[i], np.asarray(plant_R)[j])
    final = np.flatnonzero(plan_t_ns[i] == plan_t_ns[-1])
    k_line = int(np.argmax(line)) if len(line) else 0
    return Tracking(
        joint_names=names, planned_samples=len(plan_t_ns), matched_samples=len(i), t=t,
        planned_x=plan_x[i], plant_x=plant_x[j], joint_t=t_q, joint_error=joint_error,
        max_joint_error=abs_err.max(axis=0) if len(abs_err) else np.full(n, np.nan),
        max_joint_error_t=t_q[worst] if len(abs_err) else np.full(n, np.nan),
        rms_joint_error=np.sqrt(np.mean(joint_error ** 2, axis=0)) if len(abs_err)
        else np.full(n, np.nan),
        line_deviation=line, max_line_deviation=float(line.max()) if len(line) else np.nan,
        max_line_deviation_t=float(t[k_line]) if len(line) else np.nan,
        tip_error=tip, max_tip_error=float(tip.max()) if len(tip) else np.nan,
        rms_tip_error=float(np.sqrt(np.mean(tip ** 2))) if len(tip) else np.nan,
        final_position_error=float(tip[final[0]]) if final.size else np.nan,
        final_joint_error=final_joint, orientation_error=orientation,
        max_orientation_error=float(orientation.max()) if len(orientation) else np.nan)


def format_tracking(report, bound_m=None):
    """Return the printed tracking table (per joint) and tip figures; bound_m: the verdict."""
    lines = [f'{"joint":<10}{"max |err|":>14}{"at t s":>10}{"RMS err":>14}{"final err":>14}'
             '   (rad or m)']
    for k, name in enumerate(report.joint_names):
        lines.append(f'{name:<10}{report.max_joint_error[k]:>14.3e}'
                     f'{report.max_joint_error_t[k]:>10.4f}{report.rms_joint_error[k]:>14.3e}'
                     f'{report.final_joint_error[k]:>14.3e}')
    lines.append('')
    lines.append(f'plant samples at {report.matched_samples} of {report.planned_samples} planned '
                 f'stamps ({report.missing_samples} missing)')
    lines.append(f'max tip deviation from the planned line: '
                 f'{report.max_line_deviation * 1e3:.6f} mm at t = '
                 f'{report.max_line_deviation_t:.4f} s')
    lines.append(f'tip error at the same stamp: max {report.max_tip_error * 1e3:.6f} mm, RMS '
                 f'{report.rms_tip_error * 1e3:.6f} mm; final position error '
                 f'{report.final_position_error * 1e3:.6f} mm')
    if len(report.orientation_error):
        lines.append(f'max tip orientation error: {report.max_orientation_error:.3e} rad')
    if bound_m is not None:
        ok = tracking_ok(report, bound_m)
        lines.append(f'{"PASS" if ok else "FAIL"}: max tip deviation '
                     f'{report.max_line_deviation * 1e3:.6f} mm '
                     f'{"<=" if ok else ">"} {bound_m * 1e3:g} mm'
                     + ('' if report.missing_samples == 0 else
                        f', {report.missing_samples} planned samples without a plant sample'))
    return '\n'.join(lines)


def tracking_ok(report, bound_m):
    """Return True when every planned sample was simulated and the deviation is <= bound_m."""
    return bool(report.missing_samples == 0 and report.max_line_deviation <= bound_m)


def tracking_failure(report, bound_m):
    """Return why the tracking fails the bound (m) as a verdict's reason, or None if it passes."""
    if tracking_ok(report, bound_m):
        return None
    return (f'plant tip deviation {report.max_line_deviation * 1e3:.6f} mm at t = '
            f'{report.max_line_deviation_t:.4f} s > {bound_m * 1e3:g} mm, or '
            f'{report.missing_samples} planned samples not simulated')


def tracking_figure(report, title='Plan vs plant'):
    """Return a matplotlib Figure: tip paths (xy), tip deviation, joint errors over t."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    ax.plot(report.planned_x[:, 0], report.planned_x[:, 1], color='C1', lw=3,
            label='planned (eq. (14))')
    ax.plot(report.plant_x[:, 0], report.plant_x[:, 1], 'k--', lw=1, label='plant (MuJoCo)')
    if len(report.planned_x):
        ax.plot(*report.planned_x[0, :2], 'go', label='start')
        ax.plot(*report.planned_x[-1, :2], 'rs', label='goal')
    ax.set(title=f'{title}: tip path (base xy)', xlabel='x [m]', ylabel='y [m]')
    ax.axis('equal')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.plot(report.t, report.line_deviation * 1e3, label='distance from the planned line')
    ax.plot(report.t, report.tip_error * 1e3, ':', label='|x_plant - x_plan| (same stamp)')
    ax.set(title='Tip deviation', xlabel='t [s]', ylabel='[mm]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[2]
    for k, name in enumerate(report.joint_names[:report.joint_error.shape[1]]):
        ax.plot(report.joint_t, report.joint_error[:, k], label=name)
    ax.set(title='Joint error q_plant - q_plan', xlabel='t [s]', ylabel='[rad | m]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_tracking_figure(report, path, title='Plan vs plant'):
    """Write the tracking figure as PNG to path; return the path."""
    import matplotlib.pyplot as plt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = tracking_figure(report, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
