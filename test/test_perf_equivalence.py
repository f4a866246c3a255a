# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The fast paths equal the reference formulations on every chain of `chains.py`.

- `generalized_forces` (one compiled kernel, Newton-Euler wrenches projected on the joints)
  against A q'', B P, C R, G built from `inertia_matrix`, `inertia_matrix_derivatives`,
  `coriolis_matrix_B`, `centrifugal_matrix_C` and `gravity_vector_G`, term by term;
- the compiled kernels on Python floats (one sample) against the same kernels on arrays;
- the tip kernel against `tip_frame`, `geometric_jacobian` and `geometric_jacobian_dot`;
- one-target inverse geometry (Python floats) against the batched solver;
- `joint_rates` (inverse / normal equations / J^T (J J^T)^-1 for redundant chains) against the
  pseudo-inverse formulation;
- `singular_values` against np.linalg.svd.
"""
import numpy as np
import pytest

from chains import all_models, paper_model, random_states, six_r_chain
from primary_controller.core import dynamics as dyn
from primary_controller.core import inverse_geometry as ig
from primary_controller.core import joint_motion as motion
from primary_controller.core import kinematics as kin
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core.fast import kinematics as fast_kin
from primary_controller.core.fast import tracer

MODELS = all_models()
MODELS['six_r_motors'] = six_r_chain().model(motor_inertias=[0.05, 0.04, 0.03, 0.02, 0.01,
                                                             0.005])
REL = 1e-12


def _reference_terms(model, q, dq, ddq):
    """Return A q'', B P, C R, G by the paper's matrices (core.dynamics)."""
    terms = dyn.generalized_forces(model, q, dq, ddq)
    return terms.inertial, terms.coriolis, terms.centrifugal, terms.gravity


def _close(ours, ref, rel=REL):
    scale = max(1.0, float(np.max(np.abs(ref))))
    assert np.max(np.abs(np.asarray(ours) - ref)) <= rel * scale, \
        np.max(np.abs(np.asarray(ours) - ref)) / scale


@pytest.mark.parametrize('name', sorted(MODELS))
def test_torque_terms_equal_reference_formulation(name):
    """
    Each of A q'', B P, C R, G equals the dA/dq route to 1e-12 of its own magnitude.

    With fast and slow joints (speed 2 and 20 rad/s) and over several chunks of samples.
    """
    model = MODELS[name]
    for seed, speed in ((41, 2.0), (42, 20.0)):
        q, dq, ddq = random_states(model, 40, seed=seed, speed=speed)
        terms = fast_dyn.generalized_forces(model, q, dq, ddq)
        ours = (terms.inertial, terms.coriolis, terms.centrifugal, terms.gravity)
        for got, ref in zip(ours, _reference_terms(model, q, dq, ddq)):
            assert got.shape == ref.shape == (40, model.n)
            _close(got, ref)
        assert np.array_equal(terms.Q, terms.inertial + terms.coriolis + terms.centrifugal
                              + terms.gravity)


def test_torque_kernel_chunks_and_sample_paths_agree():
    """Chunked evaluation, one sample on floats and all samples on arrays give equal bits."""
    model = MODELS['six_r']
    q, dq, ddq = random_states(model, 50, seed=43)
    rows = np.ascontiguousarray(np.concatenate([q.T, dq.T, ddq.T]))
    kernel = fast_dyn.torque_kernel(model)
    whole = kernel(rows)
    chunk = kernel.chunk
    try:
        kernel.chunk = 16
        np.testing.assert_array_equal(kernel(rows), whole)
    finally:
        kernel.chunk = chunk
    for k in range(0, 50, 7):
        np.testing.assert_array_equal(kernel.one(rows[:, k].tolist()), whole[:, k])
        np.testing.assert_array_equal(kernel(rows[:, k:k + 1])[:, 0], whole[:, k])


def test_kernel_cache_follows_the_model():
    """with_extras gives a new model whose kernels see its motor inertias and gravity."""
    model = paper_model()
    q, dq, ddq = random_states(model, 5, seed=44)
    base = fast_dyn.generalized_forces(model, q, dq, ddq)
    other = model.with_extras(motor_inertias=[0.5, 0.25], gravity=[0.0, -9.81, 0.0])
    terms = fast_dyn.generalized_forces(other, q, dq, ddq)
    np.testing.assert_allclose(terms.inertial - base.inertial, ddq * [0.4820, 0.202395],
                               rtol=0, atol=1e-12)
    assert np.max(np.abs(terms.gravity)) > 1.0
    np.testing.assert_array_equal(fast_dyn.generalized_forces(model, q, dq, ddq).Q, base.Q)


def test_cos_sin_from_half_angle_tangent():
    """cos, sin from tan(x / 2) are within 2.2e-16 of np.cos, np.sin, also at +-pi."""
    x = np.concatenate([np.linspace(-20.0, 20.0, 100001), [np.pi, -np.pi, 0.0, 1e-300]])
    tape, (xs,) = tracer.trace_inputs(1)
    kernel = tracer.compile_kernel(tape, 1, list(tape.cos_sin(xs)))
    c, s = kernel(x[None])
    assert np.max(np.abs(c - np.cos(x))) <= 2.3e-16
    assert np.max(np.abs(s - np.sin(x))) <= 2.3e-16


@pytest.mark.parametrize('name', sorted(MODELS))
def test_tip_kernel_equals_frames_jacobian_and_its_derivative(name):
    model = MODELS[name]
    q, dq, _ = random_states(model, 30, seed=45)
    n = model.n
    out = fast_kin.tip_kernel(model, rotation=True, jacobian=6, bias=6)(
        np.ascontiguousarray(np.concatenate([q.T, dq.T])))
    T = kin.tip_frame(model, q)
    J = kin.geometric_jacobian(model, q)
    bias = np.einsum('nij,nj->ni', kin.geometric_jacobian_dot(model, q, dq), dq)
    np.testing.assert_allclose(out[:3].T, T[:, :3, 3], rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[3:12].T.reshape(-1, 3, 3), T[:, :3, :3], rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[12:12 + 6 * n].T.reshape(-1, 6, n), J, rtol=0, atol=1e-14)
    _close(out[12 + 6 * n:].T, bias)
    np.testing.assert_allclose(ig.task_jacobian(model, q), J[:, :model.task_dim], rtol=0,
                               atol=1e-14)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_kernels_on_floats_equal_kernels_on_arrays(name):
    """Every kernel's Python-float program gives the bits of its array program."""
    model = MODELS[name]
    n, m = model.n, model.task_dim
    q, dq, ddq = random_states(model, 9, seed=46)
    rng = np.random.default_rng(47)
    x = rng.normal(size=(9, 6))
    kernels = [(fast_dyn.torque_kernel(model), np.concatenate([q.T, dq.T, ddq.T])),
               (fast_kin.tip_kernel(model, True, 6, 6), np.concatenate([q.T, dq.T])),
               (fast_kin.ik_kernel(model, False), np.concatenate([q.T, x[:, :3].T]))]
    if m == 6:
        kernels.append((fast_kin.ik_kernel(model, True), np.concatenate([q.T, x[:, :3].T])))
    if n < m:
        kernels += [(fast_kin.rates_kernel(model, 1), np.concatenate([q.T, x[:, :m].T])),
                    (fast_kin.rates_kernel(model, 2), np.concatenate([q.T, dq.T, x[:, :m].T]))]
    for kernel, rows in kernels:
        rows = np.ascontiguousarray(rows)
        whole = np.empty((kernel.n_out, 9))
        kernel.fn(rows, whole, np.empty((kernel.n_work, 9)))    # the array program, as is
        for k in range(9):
            np.testing.assert_array_equal(kernel.one(rows[:, k].tolist()), whole[:, k])


@pytest.mark.parametrize('name', sorted(MODELS))
def test_one_target_solver_equals_the_batched_one(name):
    """inverse_geometry on one target (floats) and on a batch reach the same configuration."""
    model = MODELS[name]
    m = model.task_dim
    q_true, _, _ = random_states(model, 6, seed=48)
    T = kin.tip_frame(model, q_true)
    rng = np.random.default_rng(49)
    seed = q_true + rng.normal(scale=0.05, size=q_true.shape)
    R = T[:, :3, :3] if m == 6 else None
    batch = ig.inverse_geometry(model, T[:, :3, 3], seed, R)
    for k in range(len(q_true)):
        one = ig.inverse_geometry(model, T[k:k + 1, :3, 3], seed[k],
                                  None if R is None else R[k:k + 1])
        np.testing.assert_allclose(one[0], batch[k], rtol=0, atol=1e-9)
        e = ig.task_error(model, one, T[k:k + 1, :3, 3], None if R is None else R[k:k + 1])
        assert np.linalg.norm(e) <= 1e-12


def test_one_target_unreachable_is_reported_like_a_batch():
    model = paper_model()
    targets = np.array([[1.0, 0.0, 0.0], [0.5, 0.3, 0.05]])
    for x in targets:
        with pytest.raises(ig.Unreachable) as one:
            ig.inverse_geometry(model, x[None], [0.0, 1.0])
        with pytest.raises(ig.Unreachable) as batch:
            ig.inverse_geometry(model, np.stack([x, x]), [0.0, 1.0])
        assert str(one.value) == str(batch.value)
        assert one.value.index == batch.value.index == 0
        assert one.value.residual == pytest.approx(batch.value.residual, rel=1e-6)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_joint_rates_equal_the_pseudo_inverse_formulation(name):
    """
    q', q'' of the fast path equal pinv's (plus the null-space term) on random states.

    Including samples at or near singular configurations (which fall back to pinv).
    """
    model = MODELS[name]
    m = model.task_dim
    q, _, _ = random_states(model, 40, seed=50)
    if name == 'paper':
        q[:3, 1] = [0.0, 1e-7, np.pi]          # stretched / folded: singular
    rng = np.random.default_rng(51)
    xd, xdd = rng.normal(size=(40, m)), rng.normal(size=(40, m))
    J = ig.task_jacobian(model, q)
    xd = np.einsum('nij,nj->ni', J, rng.normal(size=(40, model.n)))   # feasible rates
    dq, ddq = motion.joint_rates(model, q, xd, xdd)
    dq_ref, ddq_ref = motion._joint_rates_pinv(model, q, xd, xdd)
    rank = ig.structural_rank(model)
    if rank < min(m, model.n):                # rank-deficient task: pinv throughout
        np.testing.assert_array_equal(dq, dq_ref)
        np.testing.assert_array_equal(ddq, ddq_ref)
        return
    s = np.linalg.svd(J, compute_uv=False)
    good = s[:, -1] > 1e-2 * s[:, 0]
    assert np.count_nonzero(good) > 30
    np.testing.assert_allclose(dq[good], dq_ref[good], rtol=0,
                               atol=1e-11 * max(1.0, np.max(np.abs(dq_ref[good]))))
    np.testing.assert_allclose(ddq[good], ddq_ref[good], rtol=0,
                               atol=1e-11 * max(1.0, np.max(np.abs(ddq_ref[good]))))
    assert np.all(np.isfinite(dq)) and np.all(np.isfinite(ddq))
    if name == 'paper':
        np.testing.assert_array_equal(dq[:3], dq_ref[:3])          # the pinv fallback


def test_singular_values_closed_forms_equal_svd():
    rng = np.random.default_rng(52)
    for shape in ((200, 3, 1), (200, 3, 2), (50, 6, 6), (50, 3, 3)):
        J = rng.normal(size=shape)
        if shape[2] == 2:
            J[:5, :, 1] = J[:5, :, 0] * 2.0 + 1e-9 * rng.normal(size=(5, 3))
        np.testing.assert_allclose(ig.singular_values(J), np.linalg.svd(J, compute_uv=False),
                                   rtol=1e-7, atol=1e-15)


@pytest.mark.parametrize('name', ['paper', 'six_r', 'prismatic', 'planar3'])
def test_warm_started_one_target_solves_equal_cold_ones(name):
    """
    A warm-started one-target solve gives the bits of a cold one.

    Re-targeting the last kernel output at the seed (the continuation's coarse pass) equals a solve
    that evaluates the kernel at the seed.
    """
    model = MODELS[name]
    m = model.task_dim
    q0, _, _ = random_states(model, 1, seed=53)
    rng = np.random.default_rng(54)
    targets = kin.tip_frame(model, q0 + np.cumsum(rng.normal(scale=0.02, size=(6, model.n)),
                                                  axis=0))
    seed, state = q0[0], None
    for T in targets:
        x, R = T[:3, 3], (T[:3, :3] if m == 6 else None)
        cold, _ = ig._solve_one(model, x, seed, R, 1e-12, 200, 1e-6, 0.5)
        warm, state = ig._solve_one(model, x, seed, R, 1e-12, 200, 1e-6, 0.5, state)
        np.testing.assert_array_equal(warm, cold)
        seed = warm
