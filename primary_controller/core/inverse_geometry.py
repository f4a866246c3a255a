# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Inverse geometric model of any chain: damped least squares, for a batch of targets or for one.

Pure numpy. The task is the tip position (3 rows) for chains of fewer than 6 joints, the tip
pose (position + orientation, 6 rows) for 6 or more; the task Jacobian, its singular values and
its generic rank (`task_jacobian`, `singular_values`, `structural_rank`) are the planner's
measures of singularity. `inverse_geometry` solves a batch of targets, each from its own seed:
the step J^T (J J^T + d^2 1)^-1 e, clipped and halved until the task error decreases. One target
at a time (`_solve_one`) runs the same iteration on Python floats with the same arithmetic as a
batch: the continuation along a path (`inverse_geometry_path`) solves one sample after the other
to seed the batch solve of every sample.

Tip pose, Jacobian and the DLS normal equations come from the model's compiled kernels
(`fast.kinematics.tip_kernel`, `ik_kernel`). The joint rates along a path (q' = J+ x' and
its derivative) and the minimum-norm path of redundant chains are `joint_motion`'s.
"""
import numpy as np

from .errors import stop_if, Unreachable
from .fast.kinematics import ik_kernel, ik_layout, tip_kernel
from .trajectory import rotation_log


def tip_and_jacobian(model, q, rotation=False, jacobian=0):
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
    return np.ascontiguousarray(tip_and_jacobian(model, q, jacobian=model.task_dim)[2])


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
    p, Rq, _ = tip_and_jacobian(model, q, rotation=six)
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


def unreachable(x, k, err):
    """Return the `Unreachable` of target x (m) at sample k, left at task error err."""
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
        raise unreachable(x[k], k, err[k])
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
# (the sequential continuation along a path, `inverse_geometry_path`, solves one target after
# the other).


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
        raise unreachable(np.array(x), 0, err)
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


# ------------------------------------------------------ every sample of a path, on one branch


def inverse_geometry_path(model, path, q0, R, spacing=64, cancelled=None):
    """
    Return q (N, n) at every sample of the `CartesianPath` [orientations R], on the branch of q0.

    A sequential pass over every spacing-th sample seeds a vectorised solve of all samples; the
    spacing shrinks where a seed was too far off. cancelled() -> True ends it (Interrupted).
    """
    N = len(path.t)
    while True:
        coarse = np.unique(np.r_[np.arange(0, N, spacing), N - 1])
        seeds = np.empty((len(coarse), model.n))
        seed, state = q0, None
        for i, k in enumerate(coarse):
            if i % 256 == 0:
                stop_if(cancelled)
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
