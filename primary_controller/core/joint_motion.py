# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Joint motion along the line: q, q', q'' (N, n) from the Cartesian path, never by differencing.

Pure numpy. The joint rates come from the Cartesian ones through the Jacobian (`joint_rates`):
q' = J+ x', q'' = J+ (x'' - J' q') + (1 - J+ J) J'^T J+^T q', the exact time derivative of the
minimum-norm velocity (the last term vanishes unless the chain is redundant). J+ = J^-1 for a
square J, the normal equations for fewer joints than task rows, J^T (J J^T)^-1 for a redundant
chain, wherever J is well conditioned; numpy's SVD pseudo-inverse elsewhere.

q itself (`joint_motion`): a non-redundant chain solves each sample's inverse geometry on the
branch of the start (`inverse_geometry.inverse_geometry_path`). A redundant chain reaches each
sample in a continuum of configurations: q integrates the minimum-norm velocity q' = J+(q) x'
(`minimum_norm_path`), so q, q', q'' are mutually consistent (the minimum-norm acceleration
J+ (x'' - J' q') alone is not the derivative of q'). On the line of eq. (14) x' = g'(t) v with v
constant (g the time law of eq. (15)), so q(t) = p(g(t)) with dp/ds = J+(p) v on s in [0, 1],
whatever g: solved by Picard iteration on Chebyshev-Gauss-Lobatto nodes and interpolated at the
samples.
"""
import numpy as np

from .errors import stop_if, Unreachable
from .fast.kinematics import jacobian_dot_kernel, rates_kernel, tip_kernel
from .inverse_geometry import (inverse_geometry_path, structural_rank, task_error, task_jacobian,
                               tip_and_jacobian, unreachable)
from .kinematics import geometric_jacobian, geometric_jacobian_dot


def pseudo_inverse(J, rcond=1e-10):
    """Return the Moore-Penrose pseudo-inverse J+ of J (N, m, n) -> (N, n, m)."""
    return np.linalg.pinv(J, rcond=rcond)


def _inverse(J, max_cond=1e4):
    """
    Return J^-1 (N, n, n) of square J (LU) and where it is well conditioned.

    The mask holds the samples where the 1-norm condition number |J|_1 |J^-1|_1 <= max_cond: there
    pinv's cut-off (1e-10 s_max) is far and both agree to ~eps * max_cond; elsewhere J+ must come
    from the SVD. (None, all False) when J is exactly singular somewhere.
    """
    try:
        inv = np.linalg.inv(J)
    except np.linalg.LinAlgError:
        return None, np.zeros(len(J), dtype=bool)
    cond = np.abs(J).sum(axis=1).max(axis=1) * np.abs(inv).sum(axis=1).max(axis=1)
    return inv, cond <= max_cond


def _gram_solve(Gu, r, ok):
    """Return G^-1 r (n, N) for G (n <= 2) given by its upper triangle rows Gu (1 at ok)."""
    if len(r) == 1:
        return r / np.where(ok, Gu[0], 1.0)
    a, b, d = Gu
    det = np.where(ok, a * d - b * b, 1.0)
    return np.stack([d * r[0] - b * r[1], a * r[1] - b * r[0]]) / det


def _joint_rates_pinv(model, q, xdot, xddot):
    m = model.task_dim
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


def joint_rates(model, q, xdot, xddot):
    """
    Return q' = J+ x' and q'' = d/dt(J+ x'), (N, n) each, for task rates (N, m).

    Where J has full column rank and is well conditioned, J+ J = 1 and the null-space term is
    zero: J+ = J^-1 for a square J (`_inverse`), or the normal equations J^T J q' = J^T x' for
    n < m (1 or 2 joints, position task; where cond(J^T J) <= tr^n / det <= 1e4, so they lose
    ~1e4 eps at most). Where J has full row rank (n > m, redundant), J+ = J^T G^-1 with
    G = J J^T (`_redundant_rates`). Elsewhere J+ comes from the SVD (numpy's pinv) and the
    null-space term is added.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    xdot = np.atleast_2d(np.asarray(xdot, dtype=float))
    xddot = np.atleast_2d(np.asarray(xddot, dtype=float))
    m, n = model.task_dim, model.n
    if len(q) == 0:
        return _joint_rates_pinv(model, q, xdot, xddot)
    if n > m:
        dq, ddq, ok = _redundant_rates(model, q, xdot, xddot)
    elif n == m:
        _, _, J = tip_and_jacobian(model, q, jacobian=m)
        Jp, ok = _inverse(J)
        if not np.any(ok):
            return _joint_rates_pinv(model, q, xdot, xddot)
        dq = (Jp @ xdot[..., None])[..., 0]
        rows = np.ascontiguousarray(np.concatenate([q.T, dq.T]))
        bias = tip_kernel(model, jacobian=0, bias=m)(rows)[3:].T
        ddq = (Jp @ (xddot - bias)[..., None])[..., 0]
    else:
        out = rates_kernel(model, 1)(np.ascontiguousarray(np.concatenate([q.T, xdot.T])))
        Gu, r = out[:-n], out[-n:]
        det = Gu[0] if n == 1 else Gu[0] * Gu[2] - Gu[1] * Gu[1]
        tr = Gu[0] if n == 1 else Gu[0] + Gu[2]
        ok = det * 1e4 > tr ** n
        dq_rows = _gram_solve(Gu, r, ok)
        rows = np.ascontiguousarray(np.concatenate([q.T, dq_rows, xddot.T]))
        r = rates_kernel(model, 2)(rows)
        dq, ddq = dq_rows.T.copy(), _gram_solve(Gu, r, ok).T.copy()
    if not np.all(ok):
        dq[~ok], ddq[~ok] = _joint_rates_pinv(model, q[~ok], xdot[~ok], xddot[~ok])
    return dq, ddq


def _gram_inverse(J, max_cond=1e8):
    """
    Return G^-1 (N, m, m) of G = J J^T and where it is well conditioned.

    The mask: 1-norm condition number at most max_cond (cond(J)^2: G loses ~max_cond eps at most
    there).
    """
    return _inverse(J @ np.swapaxes(J, 1, 2), max_cond)


def _redundant_rates(model, q, xdot, xddot):
    """
    Return q', q'', ok for n > m where J has full row rank (ok: well conditioned there).

    With y = G^-1 x' and z = J'^T y: q' = J^T y, and since J+^T q' = y,
    q'' = J+ (x'' - J' q') + (1 - J+ J) z = J^T G^-1 (x'' - J' q' - J z) + z.
    """
    m = model.task_dim
    _, _, J = tip_and_jacobian(model, q, jacobian=m)
    Gi, ok = _gram_inverse(J)
    if Gi is None:
        return np.zeros_like(q), np.zeros_like(q), ok
    y = (Gi @ xdot[..., None])[..., 0]
    dq = np.einsum('nji,nj->ni', J, y)
    rows = np.ascontiguousarray(np.concatenate([q.T, dq.T, y.T]))
    out = jacobian_dot_kernel(model, m)(rows)
    bias, z = out[:m].T, out[m:].T
    r = xddot - bias - np.einsum('nij,nj->ni', J, z)
    ddq = np.einsum('nji,nj->ni', J, (Gi @ r[..., None])[..., 0]) + z
    return dq, ddq, ok


def _task_rates(model, path):
    if model.task_dim == 6:
        return (np.concatenate([path.dx, path.w], axis=1),
                np.concatenate([path.ddx, path.dw], axis=1))
    return path.dx, path.ddx


def joint_motion(model, path, q0, rank=None, cancelled=None):
    """
    Return q, q', q'' (N, n) along the straight-line `CartesianPath`, from q0 (its start).

    Non-redundant chains (task rank = n): each sample's q solved by inverse_geometry, seeded by
    continuation from q0 along the path. Redundant chains: q follows the minimum-norm velocity,
    q' = J+ x' (`minimum_norm_path`), so q' and q'' are the exact derivatives of q up to the
    integration error. cancelled() -> True stops the long loops (`errors.Interrupted`).
    """
    rank = structural_rank(model) if rank is None else rank
    q0 = np.asarray(q0, dtype=float)
    R = path.R if model.task_dim == 6 else None
    xdot, xddot = _task_rates(model, path)
    if rank >= model.n:
        q = inverse_geometry_path(model, path, q0, R, cancelled=cancelled)
    else:
        q = minimum_norm_path(model, path, q0, cancelled=cancelled)
    dq, ddq = joint_rates(model, q, xdot, xddot)
    return q, dq, ddq


# ---------------------------------------------------- redundant chains: minimum-norm velocity
#
# On the line of eq. (14), x' = g'(t) v with v = path.displacement constant, so the joint motion
# of minimum-norm velocity q' = J+(q) x' is q(t) = p(g(t)) with p the solution of the
# autonomous equation dp/ds = J+(p) v on s in [0, 1], independent of the time law. It is solved
# on a few windows of s, each by Picard iteration on Chebyshev-Gauss-Lobatto nodes (spectral
# integration: every iteration is one vectorised evaluation of J+ v at all nodes), and p is then
# evaluated at every sample's s = g(t_k) by barycentric interpolation. The cost depends on the
# smoothness of the motion, not on the number of samples.


def _lobatto(M):
    """
    Return the Chebyshev-Gauss-Lobatto nodes, integration matrix and barycentric weights.

    Nodes x (M + 1,) on [-1, 1], ascending; (S f)_j = the integral from -1 to x_j of the
    interpolant of f.
    """
    from numpy.polynomial import chebyshev as C
    x = -np.cos(np.pi * np.arange(M + 1) / M)
    coefficients = np.linalg.inv(C.chebvander(x, M))
    integral = np.stack([C.chebint(np.eye(M + 1)[k], lbnd=-1.0) for k in range(M + 1)], axis=1)
    S = C.chebvander(x, M + 1) @ integral @ coefficients
    weights = (-1.0) ** np.arange(M + 1)
    weights[[0, -1]] *= 0.5
    return x, S, weights


_NODES = 16
_LOBATTO = _lobatto(_NODES)


def _barycentric(nodes, weights, values, y):
    """Return the interpolant of values (M + 1, n) at nodes, evaluated at y (K,): (K, n)."""
    diff = y[:, None] - nodes[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    c = weights / diff
    out = (c @ values) / c.sum(axis=1, keepdims=True)
    hit = np.flatnonzero(exact.any(axis=1))
    if hit.size:
        out[hit] = values[np.argmax(exact[hit], axis=1)]
    return out


def _min_norm_rates(model, q, v, m):
    """
    Return J+(q) v (K, n) for q (K, n) and a task vector v (m,).

    J^T G^-1 v where G = J J^T is well conditioned, the SVD's J+ elsewhere (rank-deficient tasks).
    """
    J = task_jacobian(model, q)
    Gi, ok = _gram_inverse(J) if model.n > m else (None, None)
    if Gi is not None and np.all(ok):
        return np.einsum('kji,kj->ki', J, Gi @ v[:m])
    return np.einsum('kij,j->ki', pseudo_inverse(J), v[:m])


def minimum_norm_path(model, path, q0, tol=1e-13, max_iter=60, cancelled=None):
    """
    Return q (N, n) of the minimum-norm velocity q' = J+ x' along the line, q[0] = q0.

    See above; raises Unreachable where the path cannot be followed.
    """
    if not np.all(np.isfinite(q0)):
        raise ValueError(f'minimum_norm_path: q0 must be finite, got {np.asarray(q0).tolist()}')
    m = model.task_dim
    v = np.asarray(path.displacement, dtype=float)
    x, S, weights = _LOBATTO
    s_samples = path.g
    q = np.empty((len(s_samples), model.n))
    a, q_a, width = 0.0, np.array(q0, dtype=float), 0.25
    while a < 1.0:
        stop_if(cancelled)
        b = min(1.0, a + width)
        if 1.0 - b < 0.25 * width:
            b = 1.0
        h = 0.5 * (b - a)
        nodes = a + h * (x + 1.0)
        F = np.broadcast_to(_min_norm_rates(model, q_a[None], v, m), (len(x), model.n))
        P = q_a + (nodes - a)[:, None] * F
        for iteration in range(max_iter):
            P_new = q_a + h * (S @ _min_norm_rates(model, P, v, m))
            change = float(np.max(np.abs(P_new - P)))
            P = P_new
            if change <= tol * max(1.0, float(np.max(np.abs(P)))):
                break
            if not np.isfinite(change) or (iteration >= 12 and width > 1e-3):
                break
        else:
            change = np.inf
        if not change <= tol * max(1.0, float(np.max(np.abs(P)))):
            if width <= 1e-3:
                k = int(np.searchsorted(s_samples, a))
                raise Unreachable(f'the minimum-norm joint motion cannot follow the path beyond '
                                  f'sample {k} (s = {a:.4g})', k, np.inf)
            width *= 0.5
            continue
        inside = (s_samples >= a) & ((s_samples < b) | (b == 1.0))
        q[inside] = _barycentric(nodes, weights, P, s_samples[inside])
        a, q_a = b, P[-1].copy()
        width = min(0.5, width * (1.5 if iteration < 8 else 1.0))
    q[0] = q0
    _check_tracking(model, path, q)
    return q


def _check_tracking(model, path, q, tol=1e-9):
    """Raise Unreachable at the first sample whose task error exceeds tol (m, rad)."""
    R = path.R if model.task_dim == 6 else None
    err = np.linalg.norm(task_error(model, q, path.x, R), axis=1)
    bad = err > tol
    if np.any(bad):
        k = int(np.argmax(bad))
        raise unreachable(path.x[k], k, err[k])
