"""
Inverse geometric model of any chain: damped least squares, and q, q', q'' along a path.

Pure numpy. The task is the tip position (3 rows) for chains of fewer than 6 joints, the tip
pose (position + orientation, 6 rows) for 6 or more. Joint velocities and accelerations come from
the Cartesian ones through the Jacobian, never from differencing samples:
q' = J+ x', q'' = J+ (x'' - J' q') + (1 - J+ J) J'^T J+^T q', the exact time derivative of the
minimum-norm velocity (the last term vanishes unless the chain is redundant).

Tip pose, Jacobian and J' q' come from the model's compiled kernels (`kinematics.tip_kernel`);
one target at a time (the continuation along a path) is solved on Python floats with the same
arithmetic as a batch.
"""
import numpy as np

from .errors import Unreachable
from .fast.kinematics import (ik_kernel, ik_layout, jacobian_dot_kernel, rates_kernel,
                              tip_kernel)
from .kinematics import geometric_jacobian, geometric_jacobian_dot
from .trajectory import rotation_log


def _tip(model, q, rotation=False, jacobian=0):
    """
    Return the tip position, rotation and Jacobian rows at q (N, n).

    Position (N, 3), rotation (N, 3, 3) or None, and the first `jacobian` rows of the geometric
    Jacobian (N, jacobian, n) or None.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = tip_kernel(model, rotation, jacobian)(np.ascontiguousarray(q.T))
    R = out[3:12].T.reshape(-1, 3, 3) if rotation else None
    k = 12 if rotation else 3
    J = out[k:].reshape(jacobian, model.n, -1).transpose(2, 0, 1) if jacobian else None
    return out[:3].T, R, J


def task_jacobian(model, q):
    """Return the task Jacobian (N, m, n): geometric Jacobian rows of the task, base frame."""
    return np.ascontiguousarray(_tip(model, q, jacobian=model.task_dim)[2])


def singular_values(J):
    """
    Return the singular values of J (N, m, n), (N, min(m, n)) in descending order.

    Closed forms where J has one column (its norm) or two columns of 3 rows: s_1^2 the largest
    eigenvalue of J^T J (no cancellation), s_2 = |j_1 x j_2| / s_1 (the product s_1 s_2 is the
    area spanned by the columns). Otherwise the square roots of the eigenvalues of the smaller
    Gram matrix (J J^T or J^T J; ~5x cheaper than the SVD, relative error ~eps (s_1 / s)^2, so
    ~1e-8 for s = 1e-4 s_1).
    """
    J = np.asarray(J, dtype=float)
    m, n = J.shape[1:]
    if n == 1:
        return np.sqrt(np.einsum('nr,nr->n', J[:, :, 0], J[:, :, 0]))[:, None]
    if n != 2 or m != 3:
        G = J @ np.swapaxes(J, 1, 2) if m <= n else np.swapaxes(J, 1, 2) @ J
        return np.sqrt(np.maximum(np.linalg.eigvalsh(G)[:, ::-1], 0.0))
    (a0, b0), (a1, b1), (a2, b2) = (np.ascontiguousarray(r.T) for r in np.moveaxis(J, 1, 0))
    aa = a0 * a0 + a1 * a1 + a2 * a2
    bb = b0 * b0 + b1 * b1 + b2 * b2
    ab = a0 * b0 + a1 * b1 + a2 * b2
    s1 = np.sqrt(0.5 * (aa + bb + np.sqrt((aa - bb) ** 2 + 4.0 * ab * ab)))
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    area = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    return np.stack([s1, area / np.where(s1 > 0.0, s1, 1.0)], axis=1)


def structural_rank(model, samples=8, seed=0):
    """Return the generic rank of the task Jacobian (max over deterministic random states)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, np.pi)
    q = lo + (hi - lo) * rng.random((samples, model.n))
    s = np.linalg.svd(task_jacobian(model, q), compute_uv=False)
    return int(np.max(np.sum(s > 1e-9 * np.max(s, axis=1, keepdims=True), axis=1)))


def _error(model, x, p, Rq, R):
    """Return the task error (N, m) from the tip pose p (N, 3), Rq (N, 3, 3) at the targets."""
    e = x - p
    if model.task_dim == 3:
        return e
    if R is None:
        return np.concatenate([e, np.zeros_like(e)], axis=1)
    return np.concatenate([e, rotation_log(R @ np.swapaxes(Rq, 1, 2))], axis=1)


def task_error(model, q, x, R=None):
    """Return the task error (N, m): x - p(q) and, for 6-D tasks, log(R R(q)^T) (rad)."""
    six = model.task_dim == 6 and R is not None
    p, Rq, _ = _tip(model, q, rotation=six)
    x = np.asarray(x, dtype=float)
    return _error(model, x, p, Rq, None if not six else np.broadcast_to(R, Rq.shape))


def _solve(Gu, r, damping):
    """
    Return s (k, N) with (G + damping^2 1) s = r.

    G is given by its upper triangle rows Gu (k(k+1)/2, N), r is (k, N); closed forms for k <= 2,
    LU otherwise.
    """
    k = len(r)
    d2 = damping ** 2
    if k == 1:
        return r / (Gu[0] + d2)
    if k == 2:
        a, b, d = Gu[0] + d2, Gu[1], Gu[2] + d2
        det = a * d - b * b
        if not np.all(det):
            raise np.linalg.LinAlgError('Singular matrix')
        out = np.empty_like(r)
        np.subtract(d * r[0], b * r[1], out=out[0])
        np.subtract(a * r[1], b * r[0], out=out[1])
        out /= det
        return out
    G = np.empty((Gu.shape[1], k, k))
    i, j = np.triu_indices(k)
    G[:, i, j] = Gu.T
    G[:, j, i] = Gu.T
    G[:, np.arange(k), np.arange(k)] += d2
    return np.linalg.solve(G, r.T[..., None])[..., 0].T


def _dls_step(J, Gu, r, e, damping):
    """
    Return the damped least-squares step J^T (J J^T + d^2 1)^-1 e, (n, N), rows layout.

    J (m, n, N), Gu the upper triangle of J^T J if n < m else of J J^T, r = J^T e (n < m).

    For n < m the same step is (J^T J + d^2 1)^-1 J^T e (push-through identity): the smaller
    system is solved.
    """
    m, n = J.shape[:2]
    if n < m:
        return _solve(Gu, r, damping)
    return (J * _solve(Gu, e, damping)[:, None]).sum(axis=0)


def _unreachable(x, k, err):
    return Unreachable(f'target {np.round(x, 9).tolist()} m is not reachable: the closest '
                       f'configuration found leaves a task error of {err:.3g}', k, err)


def inverse_geometry(model, x, q_seed, R=None, tol=1e-12, max_iter=200, damping=1e-6,
                     max_step=0.5):
    """
    Return q (N, n) with tip position x (N, 3) [and orientation R (N, 3, 3)], from q_seed.

    Damped least squares, vectorised over targets, each from its own seed: the step
    J^T (J J^T + damping^2 1)^-1 e is clipped to max_step (rad or m) and halved until the error
    decreases (backtracking), so far targets are approached steadily and near ones converge
    quadratically. Raises Unreachable naming the first target whose residual stays above tol.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    N = len(x)
    n = model.n
    if N == 1:
        q, _ = _solve_one(model, x[0], np.broadcast_to(np.ravel(q_seed), (n,)),
                          None if R is None else np.reshape(R, (3, 3)), tol, max_iter, damping,
                          max_step)
        return q[None]
    # Rows layout inside: q (n, N), e (m, N), J (m, n, N), as the kernel produces them.
    q = np.array(np.broadcast_to(np.atleast_2d(q_seed), (N, n)).T, dtype=float, order='C')
    batch = _Batch(model, x, None if R is None else np.broadcast_to(R, (N, 3, 3)), damping)
    q, err = _iterate(batch, q, tol, max_iter, max_step)
    bad = err > max(tol, 1e-9)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise _unreachable(x[k], k, err[k])
    return np.ascontiguousarray(q.T)


class _Batch:
    """The targets x (N, 3) m [R (N, 3, 3)] of one solve: their task errors and DLS steps."""

    def __init__(self, model, x, R, damping):
        self.N, self.n, self.m = len(x), model.n, model.task_dim
        self.R = R
        self.six = self.m == 6 and R is not None
        self.kernel = ik_kernel(model, self.six)
        _, _, self.at = ik_layout(model, self.six)
        self.xt = np.ascontiguousarray(x.T)
        self.damping = damping

    def evaluate(self, qr, idx):
        """Return e (m, K), err (K,) and the rows of J, G, r (see ik_kernel) at q (n, K)."""
        K, at = qr.shape[1], self.at
        out = self.kernel(np.concatenate([qr, self.xt if K == self.N
                                          else np.take(self.xt, idx, axis=1)]))
        if self.six:
            e = np.empty((6, K))
            e[:3] = out[:3]
            Rq = out[3:12].T.reshape(K, 3, 3)
            e[3:] = rotation_log(self.R[idx] @ np.swapaxes(Rq, 1, 2)).T
            err = np.sqrt(np.add.reduce(e * e, axis=0))
        else:
            e = out[:3] if self.m == 3 else np.concatenate([out[:3], np.zeros((3, K))])
            err = np.sqrt(out[at['err2']])
        return e, err, out[at['J']:at['end']]

    def dls_step(self, e, block):
        """Return the DLS step (n, K) of the errors e (m, K) and the kernel rows block there."""
        m, n, at = self.m, self.n, self.at
        J = block[:m * n].reshape(m, n, -1)
        Gu = block[m * n:at['jte'] - at['J']]
        r = block[at['jte'] - at['J']:at['err2'] - at['J']]
        return _dls_step(J, Gu, r, e, self.damping)


def _iterate(batch, q, tol, max_iter, max_step):
    """Return q (n, N) and the task errors (N,) of the backtracking DLS iteration from q."""
    N = batch.N
    everything = np.arange(N)
    state = (q,) + batch.evaluate(q, everything)        # q (n, N), e (m, N), err (N,), J rows
    alpha = np.ones(N)
    for _ in range(max_iter):
        active = (state[2] > tol) & (alpha > 1e-6)
        count = np.count_nonzero(active)
        if count == 0:
            break
        # Mostly active: step every column (contiguous rows) and keep the inactive ones as
        # they are; otherwise gather the active columns. Per target the arithmetic is the same.
        idx = everything if 2 * count > N else np.flatnonzero(active)
        q, e, J = (state[i] if idx.size == N else np.take(state[i], idx, axis=1)
                   for i in (0, 1, 3))
        step = batch.dls_step(e, J)
        norm = np.sqrt(np.add.reduce(step * step, axis=0))
        step *= np.minimum(1.0, max_step / np.maximum(norm, 1e-300)) * alpha[idx]
        trial = q + step
        state = _accept(state, (trial,) + batch.evaluate(trial, idx), idx, active, alpha)
    return state[0], state[2]


def _accept(state, trial, idx, active, alpha):
    """
    Return state (q, e, err, J) with the trial's values where its error is smaller.

    trial: the same for the targets idx (all N, or the gathered active ones); alpha (N,), the
    step scales, is set to 1 where the trial is better and halved where it is not.
    """
    better = trial[2] < state[2][idx]
    if idx.size == len(alpha):
        better &= active
        worse = active & ~better
        if better.all():
            state = trial
        else:
            for old, new in zip(state, trial):
                np.copyto(old, new, where=better)
        alpha[better] = 1.0
        alpha[worse] *= 0.5
        return state
    good = idx[better]
    for old, new in zip(state, trial):
        old[..., good] = new[..., better]
    alpha[good] = 1.0
    alpha[idx[~better]] *= 0.5
    return state


# ----------------------------------------------------------- one target on Python floats
#
# The same iteration as `inverse_geometry` for one target, without numpy's per-call overhead
# (the sequential continuation along a path solves one target after the other).


def _rotation_log_one(M):
    """Return rotation_log of a 3x3 nested list as a list (the formulas of trajectory's)."""
    c = min(1.0, max(-1.0, (M[0][0] + M[1][1] + M[2][2] - 1.0) / 2.0))
    theta = float(np.arccos(c))
    v = [M[2][1] - M[1][2], M[0][2] - M[2][0], M[1][0] - M[0][1]]
    if theta < 1e-6:
        scale = 0.5 + theta ** 2 / 12.0
    else:
        scale = theta / (2.0 * float(np.sin(theta)))
    if not np.pi - theta < 1e-4:
        return [scale * v[0], scale * v[1], scale * v[2]]
    return rotation_log(np.array(M)).tolist()


def _solve_small(Gu, b, d2):
    """
    Return x with (G + d2 1) x = b, G = J^T J or J J^T given by its upper triangle.

    The upper triangle is a row-major list. The formulas of `_solve` for k <= 2, Cholesky otherwise
    (the system is symmetric positive definite for d2 > 0).
    """
    k = len(b)
    if k == 1:
        return [b[0] / (Gu[0] + d2)]
    if k == 2:
        a, c, d = Gu[0] + d2, Gu[1], Gu[2] + d2
        det = a * d - c * c
        if det == 0.0:
            raise np.linalg.LinAlgError('Singular matrix')
        return [(d * b[0] - c * b[1]) / det, (a * b[1] - c * b[0]) / det]
    A = [[0.0] * k for _ in range(k)]
    it = iter(Gu)
    for i in range(k):
        for j in range(i, k):
            A[j][i] = next(it)                  # lower triangle
        A[i][i] += d2
    L = [[0.0] * k for _ in range(k)]
    for i in range(k):
        Li, Ai = L[i], A[i]
        for j in range(i + 1):
            Lj = L[j]
            s = Ai[j] - sum([Li[t] * Lj[t] for t in range(j)])
            if i == j:
                if not s > 0.0:
                    raise np.linalg.LinAlgError('Matrix is not positive definite')
                Li[i] = s ** 0.5
            else:
                Li[j] = s / Lj[j]
    y = [0.0] * k
    for i in range(k):
        y[i] = (b[i] - sum([L[i][t] * y[t] for t in range(i)])) / L[i][i]
    x = [0.0] * k
    for i in range(k - 1, -1, -1):
        x[i] = (y[i] - sum([L[t][i] * x[t] for t in range(i + 1, k)])) / L[i][i]
    return x


def _solve_one(model, x, q, R, tol, max_iter, damping, max_step, warm=None):
    """
    Return (q, state) for one target x (3,) [R (3, 3)] from the seed q (n,).

    The iteration of `inverse_geometry` on Python floats. state is the kernel's output at q; passed
    back as `warm` with the seed q it was computed at, it replaces the first kernel evaluation
    (only the target-dependent outputs are recomputed, with the kernel's own formulas).
    """
    n = model.n
    six = model.task_dim == 6 and R is not None
    x = [float(v) for v in x]
    evaluate = _one_target(model, x, None if not six else np.asarray(R, dtype=float).tolist())
    step_of = _one_step(model, six, damping ** 2)
    q = [float(v) for v in q]
    e, err, out = evaluate(q, warm)
    alpha = 1.0
    for _ in range(max_iter):
        if not (err > tol and alpha > 1e-6):
            break
        step = step_of(out, e)
        norm = float(np.sqrt(sum([v * v for v in step])))
        scale = min(1.0, max_step / max(norm, 1e-300)) * alpha
        trial = [q[a] + step[a] * scale for a in range(n)]
        e_trial, err_trial, out_trial = evaluate(trial)
        if err_trial < err:
            q, e, err, out, alpha = trial, e_trial, err_trial, out_trial, 1.0
        else:
            alpha *= 0.5
    if err > max(tol, 1e-9):
        raise _unreachable(np.array(x), 0, err)
    return np.array(q), out


def _one_target(model, x, Rt):
    """
    Return evaluate(q, warm=None) -> (e (m,), err, kernel output) at q (n,) for one target.

    x (3,) m and Rt (3, 3) (None: position only) as Python lists; warm: the kernel's output at
    q for another target, re-targeted instead of evaluated again.
    """
    n, m = model.n, model.task_dim
    six = Rt is not None
    one = ik_kernel(model, six).one
    _, _, at = ik_layout(model, six)
    # Where each block of the kernel's output starts: J (m n), Gram matrix, J^T e, |e|^2, p.
    j_at, jte_at, err2_at, p_at = at['J'], at['jte'], at['err2'], at['p']
    pad = [0.0] * (m - 3)
    sqrt = np.sqrt

    def retarget(out):
        """Return out with e = x - p, J^T e and |e|^2 for this target x."""
        p = out[p_at:p_at + 3]
        e = [x[0] - p[0], x[1] - p[1], x[2] - p[2]]
        out = list(out)
        out[:3] = e
        if not six:
            e = e + pad
            if n < m:
                out[jte_at:err2_at] = [sum([out[j_at + r * n + a] * e[r] for r in range(m)])
                                       for a in range(n)]
            out[err2_at] = sum([v * v for v in e])
        return out

    def evaluate(qv, out=None):
        out = one(qv + x) if out is None else retarget(out)
        e = list(out[:3])
        if six:
            Rq = [out[3:6], out[6:9], out[9:12]]
            e += _rotation_log_one([[Rt[a][0] * Rq[b][0] + Rt[a][1] * Rq[b][1]
                                     + Rt[a][2] * Rq[b][2] for b in range(3)]
                                    for a in range(3)])
            err = float(sqrt(sum([v * v for v in e])))
        else:
            e += pad
            err = float(sqrt(out[err2_at]))
        return e, err, out

    return evaluate


def _one_step(model, six, d2):
    """Return step(out, e) -> the DLS step (n,) of the kernel output out and the error e (m,)."""
    n, m = model.n, model.task_dim
    _, _, at = ik_layout(model, six)
    j_at, gram_at, jte_at, err2_at = at['J'], at['gram'], at['jte'], at['err2']

    def step(out, e):
        if n < m:
            return _solve_small(out[gram_at:jte_at], out[jte_at:err2_at], d2)
        y = _solve_small(out[gram_at:jte_at], e, d2)
        return [sum([out[j_at + r * n + a] * y[r] for r in range(m)]) for a in range(n)]

    return step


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
        _, _, J = _tip(model, q, jacobian=m)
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
    _, _, J = _tip(model, q, jacobian=m)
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


def joint_motion(model, path, q0, rank=None):
    """
    Return q, q', q'' (N, n) along the straight-line `CartesianPath`, from q0 (its start).

    Non-redundant chains (task rank = n): each sample's q solved by inverse_geometry, seeded by
    continuation from q0 along the path. Redundant chains: q follows the minimum-norm velocity,
    q' = J+ x' (`minimum_norm_path`), so q' and q'' are the exact derivatives of q up to the
    integration error.
    """
    rank = structural_rank(model) if rank is None else rank
    q0 = np.asarray(q0, dtype=float)
    R = path.R if model.task_dim == 6 else None
    xdot, xddot = _task_rates(model, path)
    if rank >= model.n:
        q = _continuation(model, path, q0, R)
    else:
        q = minimum_norm_path(model, path, q0)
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


def minimum_norm_path(model, path, q0, tol=1e-13, max_iter=60):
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
        raise _unreachable(path.x[k], k, err[k])


def _continuation(model, path, q0, R, spacing=64):
    """
    Return q (N, n) on the branch of q0.

    A sequential pass over every spacing-th sample seeds a vectorised solve of all samples; the
    spacing shrinks where a seed was too far off.
    """
    N = len(path.t)
    while True:
        coarse = np.unique(np.r_[np.arange(0, N, spacing), N - 1])
        seeds = np.empty((len(coarse), model.n))
        seed, state = q0, None
        for i, k in enumerate(coarse):
            try:
                # = inverse_geometry(model, path.x[k:k + 1], seed, R[k:k + 1])[0] (defaults),
                # its first evaluation re-targeted from the last one at the seed.
                seed, state = _solve_one(model, path.x[k], seed, None if R is None else R[k],
                                         1e-12, 200, 1e-6, 0.5, state)
            except Unreachable as exc:
                raise Unreachable(str(exc), int(k), exc.residual) from None
            seeds[i] = seed
        guess = np.stack([np.interp(np.arange(N), coarse, seeds[:, j])
                          for j in range(model.n)], axis=1)
        q = inverse_geometry(model, path.x, guess, R)
        if spacing == 1 or np.max(np.abs(q - guess)) < 0.1:
            return q
        spacing = max(1, spacing // 8)
