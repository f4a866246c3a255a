"""Inverse geometric model of any chain: damped least squares, and q, q', q'' along a path.

Pure numpy. The task is the tip position (3 rows) for chains of fewer than 6 joints, the tip
pose (position + orientation, 6 rows) for 6 or more. Joint velocities and accelerations come from
the Cartesian ones through the Jacobian, never from differencing samples:
q' = J+ x', q'' = J+ (x'' - J' q') + (1 - J+ J) J'^T J+^T q', the exact time derivative of the
minimum-norm velocity (the last term vanishes unless the chain is redundant).
"""
import numpy as np

from .kinematics import geometric_jacobian, geometric_jacobian_dot, tip_frame
from .trajectory import rotation_log


class Unreachable(ValueError):
    """The inverse geometric model has no solution for a target (`index`: which one)."""

    def __init__(self, message, index=0, residual=np.nan):
        super().__init__(message)
        self.index = index
        self.residual = residual


def task_dim(model):
    """Return the task dimension: 6 (pose) for chains with 6+ joints, else 3 (position)."""
    return 6 if model.n >= 6 else 3


def task_jacobian(model, q):
    """Return the task Jacobian (N, m, n): geometric Jacobian rows of the task, base frame."""
    return geometric_jacobian(model, q)[:, :task_dim(model)]


def structural_rank(model, samples=8, seed=0):
    """Return the generic rank of the task Jacobian (max over deterministic random states)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, np.pi)
    q = lo + (hi - lo) * rng.random((samples, model.n))
    s = np.linalg.svd(task_jacobian(model, q), compute_uv=False)
    return int(np.max(np.sum(s > 1e-9 * np.max(s, axis=1, keepdims=True), axis=1)))


def task_error(model, q, x, R=None):
    """Return the task error (N, m): x - p(q) and, for 6-D tasks, log(R R(q)^T) (rad)."""
    T = tip_frame(model, q)
    e = np.asarray(x, dtype=float) - T[:, :3, 3]
    if task_dim(model) == 3 or R is None:
        return e if task_dim(model) == 3 else np.concatenate([e, np.zeros_like(e)], axis=1)
    rot = rotation_log(np.broadcast_to(R, T[:, :3, :3].shape) @ np.swapaxes(T[:, :3, :3], 1, 2))
    return np.concatenate([e, rot], axis=1)


def _dls_step(J, e, damping):
    JJt = J @ np.swapaxes(J, 1, 2)
    m = J.shape[1]
    y = np.linalg.solve(JJt + damping ** 2 * np.eye(m), e[..., None])
    return (np.swapaxes(J, 1, 2) @ y)[..., 0]


def inverse_geometry(model, x, q_seed, R=None, tol=1e-12, max_iter=200, damping=1e-6,
                     max_step=0.5):
    """Return q (N, n) with tip position x (N, 3) [and orientation R (N, 3, 3)], from q_seed.

    Damped least squares, vectorised over targets, each from its own seed: the step
    J^T (J J^T + damping^2 1)^-1 e is clipped to max_step (rad or m) and halved until the error
    decreases (backtracking), so far targets are approached steadily and near ones converge
    quadratically. Raises Unreachable naming the first target whose residual stays above tol.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    N = len(x)
    q = np.array(np.broadcast_to(np.atleast_2d(q_seed), (N, model.n)), dtype=float)
    Rb = None if R is None else np.broadcast_to(R, (N, 3, 3))
    e = task_error(model, q, x, Rb)
    err = np.linalg.norm(e, axis=1)
    alpha = np.ones(N)
    for _ in range(max_iter):
        idx = np.flatnonzero((err > tol) & (alpha > 1e-6))
        if idx.size == 0:
            break
        J = task_jacobian(model, q[idx])
        step = _dls_step(J, e[idx], damping)
        norm = np.linalg.norm(step, axis=1)
        step *= (np.minimum(1.0, max_step / np.maximum(norm, 1e-300)) * alpha[idx])[:, None]
        trial = q[idx] + step
        e_trial = task_error(model, trial, x[idx], None if Rb is None else Rb[idx])
        err_trial = np.linalg.norm(e_trial, axis=1)
        better = err_trial < err[idx]
        good = idx[better]
        q[good] = trial[better]
        e[good] = e_trial[better]
        err[good] = err_trial[better]
        alpha[good] = 1.0
        alpha[idx[~better]] *= 0.5
    bad = err > max(tol, 1e-9)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise Unreachable(f'target {np.round(x[k], 9).tolist()} m is not reachable: the closest '
                          f'configuration found leaves a task error of {err[k]:.3g}', k, err[k])
    return q


def pseudo_inverse(J, rcond=1e-10):
    """Return the Moore-Penrose pseudo-inverse J+ of J (N, m, n) -> (N, n, m)."""
    return np.linalg.pinv(J, rcond=rcond)


def joint_rates(model, q, xdot, xddot):
    """Return q' = J+ x' and q'' = d/dt(J+ x'), (N, n) each, for task rates (N, m)."""
    m = task_dim(model)
    J = geometric_jacobian(model, q)[:, :m]
    Jp = pseudo_inverse(J)
    dq = np.einsum('nij,nj->ni', Jp, xdot)
    Jd = geometric_jacobian_dot(model, q, dq)[:, :m]
    ddq = np.einsum('nij,nj->ni', Jp, xddot - np.einsum('nij,nj->ni', Jd, dq))
    # Null-space term (1 - J+ J) J'^T J+^T q': zero for a chain without redundancy.
    null = np.eye(model.n) - Jp @ J
    y = np.einsum('nji,nj->ni', Jp, dq)                    # J+^T q'
    ddq += np.einsum('nij,nj->ni', null, np.einsum('nji,nj->ni', Jd, y))
    return dq, ddq


def _task_rates(model, path):
    if task_dim(model) == 6:
        return (np.concatenate([path.dx, path.w], axis=1),
                np.concatenate([path.ddx, path.dw], axis=1))
    return path.dx, path.ddx


def joint_motion(model, path, q0, rank=None, fine_path=None):
    """Return q, q', q'' (N, n) following the `CartesianPath` from q0 (its start solution).

    Non-redundant chains (task rank = n): each sample's q solved by inverse_geometry, seeded by
    continuation from q0 along the path. Redundant chains: q integrates q' = J+ x' with RK4 on the
    sample grid (fine_path: the same path sampled at twice the rate, for the mid-points), so q' and
    q'' are the exact derivatives of the returned q up to the integration error.
    """
    rank = structural_rank(model) if rank is None else rank
    q0 = np.asarray(q0, dtype=float)
    R = path.R if task_dim(model) == 6 else None
    xdot, xddot = _task_rates(model, path)
    N = len(path.t)
    if rank >= model.n:
        q = _continuation(model, path, q0, R)
    else:
        if not np.all(np.isfinite(q0)):
            raise ValueError(f'joint_motion: q0 must be finite, got {q0.tolist()}')
        if fine_path is None:
            raise ValueError('joint_motion: a redundant chain needs fine_path (twice the rate)')
        fx, _ = _task_rates(model, fine_path)
        q = np.empty((N, model.n))
        q[0] = q0
        dt = path.t[1] - path.t[0] if N > 1 else 0.0
        for k in range(N - 1):
            k1 = _min_norm_rate(model, q[k], fx[2 * k])
            k2 = _min_norm_rate(model, q[k] + 0.5 * dt * k1, fx[2 * k + 1])
            k3 = _min_norm_rate(model, q[k] + 0.5 * dt * k2, fx[2 * k + 1])
            k4 = _min_norm_rate(model, q[k] + dt * k3, fx[2 * k + 2])
            q[k + 1] = q[k] + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    dq, ddq = joint_rates(model, q, xdot, xddot)
    return q, dq, ddq


def _continuation(model, path, q0, R, spacing=64):
    """Return q (N, n) on the branch of q0: a sequential pass over every spacing-th sample seeds
    a vectorised solve of all samples; the spacing shrinks where a seed was too far off."""
    N = len(path.t)
    while True:
        coarse = np.unique(np.r_[np.arange(0, N, spacing), N - 1])
        seeds = np.empty((len(coarse), model.n))
        seed = q0
        for i, k in enumerate(coarse):
            try:
                seed = inverse_geometry(model, path.x[k:k + 1], seed,
                                        None if R is None else R[k:k + 1])[0]
            except Unreachable as exc:
                raise Unreachable(str(exc), int(k), exc.residual) from None
            seeds[i] = seed
        guess = np.stack([np.interp(np.arange(N), coarse, seeds[:, j])
                          for j in range(model.n)], axis=1)
        q = inverse_geometry(model, path.x, guess, R)
        if spacing == 1 or np.max(np.abs(q - guess)) < 0.1:
            return q
        spacing = max(1, spacing // 8)


def _min_norm_rate(model, q, xdot):
    J = task_jacobian(model, q[None])[0]
    return np.linalg.pinv(J, rcond=1e-10) @ xdot
