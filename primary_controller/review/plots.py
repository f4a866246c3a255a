# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""PNG figures of a compared run (matplotlib, Agg): the paper's figures 3 and 4, and more."""
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .comparison import is_paper_robot  # noqa: E402
from ..core.kinematics import forward_kinematics  # noqa: E402

TERM_NAMES = ("inertial A q''", 'Coriolis B P', 'centrifugal C R', 'gravity G')


def _unit(model, j):
    """Return the unit of Q of joint j: N (prismatic) or N·m."""
    return 'N' if model.sigma[j] else 'N·m'


def write_figures(run, ref, out_dir):
    """Write the figures into out_dir and return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / name) for fig, name in _figures(run, ref)]


def _figures(run, ref):
    """Yield (Figure, file name) of each figure of a compared run, one after the other."""
    t_rec = _since_start(run, run.stamps_ns)
    paper = is_paper_robot(run.model)
    for j in range(run.model.n):
        yield _torque_figure(run, ref, j, t_rec, paper)
    if run.terms is not None and len(run.terms):
        yield _terms_figure(run)
    yield _joint_motion_figure(run, ref, t_rec)
    yield _path_figure(run, ref, paper)


def _since_start(run, stamps_ns):
    """Return stamps (M,) ns as times (M,) s from the plan's first stamp."""
    return (stamps_ns - run.plan_t_ns[0]) * 1e-9


def _torque_figure(run, ref, j, t_rec, paper):
    """Return (Figure, name) of joint j's Q (t), recorded at t_rec (M,) s over the reference."""
    model, name = run.model, run.model.joint_names[j]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ref.t, ref.Q[:, j], color='0.6', lw=3.0, label=f'reference ({ref.kind})')
    ax.plot(t_rec, run.Q[:, j], color='C0', lw=1.2, label='recorded (joint_states effort)')
    if paper and j < 2:
        title = (f'Fig. {3 + j}: the variation of the {("first", "second")[j]} operating '
                 f'moment M_{j + 1}m')
        fname = f'fig{3 + j}_M{j + 1}m.png'
        ylabel = f'M_{j + 1}m [N·m]'
    else:
        title = f'Q of joint {name}'
        fname = f'torque_{name}.png'
        ylabel = f'Q_{j + 1} [{_unit(model, j)}]'
    ax.set(title=title, xlabel='t [s]', ylabel=ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, fname


def _terms_figure(run):
    """Return (Figure, name) of the four recorded torque terms (M', 4, n) per joint and Q."""
    model = run.model
    t_terms = _since_start(run, run.terms_stamps_ns)
    fig, axes = plt.subplots(model.n, 1, figsize=(7, 2.6 * model.n), sharex=True, squeeze=False)
    for j, name in enumerate(model.joint_names):
        ax = axes[j, 0]
        for i, label in enumerate(TERM_NAMES):
            ax.plot(t_terms, run.terms[:, i, j], lw=1.2, label=label)
        ax.plot(t_terms, run.terms[:, :, j].sum(axis=1), 'k--', lw=1.0, label='Q (sum)')
        ax.set(ylabel=f'{name} [{_unit(model, j)}]')
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("Torque terms per joint, eq. (7)-(8): Q = A q'' + B P + C R + G")
    axes[0, 0].legend(fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel('t [s]')
    fig.tight_layout()
    return fig, 'torque_terms.png'


def _joint_motion_figure(run, ref, t_rec):
    """Return (Figure, name) of q, q', q'' (K, n) of the reference, recorded ones dotted."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for j, name in enumerate(run.model.joint_names):
        axes[0].plot(ref.t, ref.q[:, j], lw=1.2, label=name)
        axes[0].plot(t_rec, run.q[:, j], 'k:', lw=0.8)
        axes[1].plot(ref.t, ref.dq[:, j], lw=1.2, label=name)
        axes[1].plot(t_rec, run.dq[:, j], 'k:', lw=0.8)
        axes[2].plot(ref.t, ref.ddq[:, j], lw=1.2, label=name)
    if run.ddq is not None and len(run.ddq):
        t_terms = _since_start(run, run.terms_stamps_ns)
        for j in range(run.model.n):
            axes[2].plot(t_terms, run.ddq[:, j], 'k:', lw=0.8)
    axes[0].set(title='Joint motion (lines: reference; dotted: recorded)',
                ylabel='q [rad | m]')
    axes[1].set(ylabel='dq/dt [rad/s | m/s]')
    axes[2].set(ylabel='d2q/dt2 [rad/s² | m/s²]', xlabel='t [s]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, 'joint_motion.png'


def _path_figure(run, ref, paper):
    """Return (Figure, name) of the tip path (xy, m) over the workspace: line, plan, ends."""
    fig, ax = plt.subplots(figsize=(6, 6))
    _workspace(ax, run.model, paper)
    ax.plot(ref.x[:, 0], ref.x[:, 1], color='C1', lw=3, label='eq. (14) line')
    ax.plot(run.plan_x[:, 0], run.plan_x[:, 1], 'k--', lw=1, label='recorded plan')
    ax.plot(*run.plan_x[0, :2], 'go', label='O_si')
    ax.plot(*run.plan_x[-1, :2], 'rs', label='O_sf')
    ax.set(title='End-effector path in the base xy plane', xlabel='x [m]', ylabel='y [m]',
           aspect='equal')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc='lower left')
    fig.tight_layout()
    return fig, 'path.png'


def _workspace(ax, model, paper):
    """Draw the workspace: the paper arm's boundary circles, else sampled tip positions (xy)."""
    if paper:
        l1 = np.linalg.norm(model.joint_origins[1][:3, 3])
        l2 = np.linalg.norm(model.tip_offset[:3, 3])
        a = np.linspace(0, 2 * np.pi, 400)
        for r, label in ((l1 + l2, 'workspace boundary r = l1 + l2'),
                         (abs(l1 - l2), 'workspace boundary r = |l1 - l2|')):
            ax.plot(r * np.cos(a), r * np.sin(a), color='0.5', lw=1.0, label=label)
        return
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, np.pi)
    cloud = forward_kinematics(model, lo + (hi - lo) * rng.random((4000, model.n)))
    ax.scatter(cloud[:, 0], cloud[:, 1], s=1, color='0.85',
               label='reachable workspace (sampled, xy projection)')


def _save(fig, path):
    """Write fig as PNG (110 dpi) to path, close it; return path."""
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
