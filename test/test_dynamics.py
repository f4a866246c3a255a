# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The Lagrangian model A q'' + B P + C R + G = Q, eq. (7)-(13), and the paper's case (20)-(24).

Finite differences use the 5-point central stencil f'(x) ~ (-f(x+2h) + 8 f(x+h) - 8 f(x-h)
+ f(x-2h)) / (12 h): truncation h^4 / 30 max|f^(5)|, round-off ~ 1.5 eps max|f| / h. With
h = 1e-3 and O(1)-O(100) values both are below 1e-10 relative, so the tolerances below (1e-9
relative) leave margin and still catch any wrong term (those are O(1) relative).
"""
import numpy as np
import pytest

from chains import all_models, paper_model, random_states
from primary_controller.core import dynamics as dyn
from primary_controller.core import kinematics as kin
from primary_controller.core import paper_2dof
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core.joint_motion import joint_motion
from primary_controller.core.trajectory import straight_line

MODELS = all_models()
# Q and its terms two ways: the paper's matrices (core) and the kernel the planner runs (fast).
ROUTES = {'paper': dyn.generalized_forces, 'fast': fast_dyn.generalized_forces}
EPS = np.finfo(float).eps
H = 1e-3


def _d5(f, h=H):
    """5-point central derivative of the scalar/array function f(s) at s = 0."""
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


def _scale(a):
    return max(1.0, float(np.max(np.abs(a))))


# ------------------------------------------------------------------------ the paper's case


@pytest.mark.parametrize('route', sorted(ROUTES))
def test_engine_torques_equal_closed_form_on_paper_trajectory(route):
    """
    URDF -> load_chain -> generalized_forces gives M_1m, M_2m of eq. (20)-(24) to 1e-9 N m.

    Over the paper's trajectory (1000 Hz, (0.5, 0.3) -> (0.5, 0.5) m in 1.15 s, elbow +1).
    """
    t, q, dq, ddq, Q_paper = paper_2dof.paper_case(rate_hz=1000.0)
    assert len(t) == 1151
    np.testing.assert_allclose(q[0], [0.0, np.pi / 2], atol=1e-12)
    terms = ROUTES[route](paper_model(), q, dq, ddq)
    assert np.max(np.abs(terms.Q - Q_paper)) <= 1e-9
    np.testing.assert_array_equal(terms.gravity, 0.0)      # horizontal plane: G = 0
    # The torques are not trivially small (the comparison has teeth): ~1.2 N m peak.
    assert np.max(np.abs(Q_paper[:, 0])) > 1.0
    # Without the motor inertias the result differs by I_m q'' -> detected.
    no_motor = ROUTES[route](paper_model(motors=False), q, dq, ddq).Q
    I_m = np.array([paper_2dof.PAPER.I_m1, paper_2dof.PAPER.I_m2])
    np.testing.assert_allclose(terms.Q - no_motor, ddq * I_m, rtol=0, atol=1e-12)
    assert np.max(np.abs(no_motor - Q_paper)) > 1e-3


@pytest.mark.parametrize('route', sorted(ROUTES))
def test_engine_end_to_end_with_general_inverse_geometry(route):
    """joint_motion on trajectory.straight_line then generalized_forces equals the closed form."""
    model = paper_model()
    path = straight_line([0.5, 0.3, 0.0], [0.5, 0.5, 0.0], 1.15, 1000.0)
    q, dq, ddq = joint_motion(model, path, [0.0, np.pi / 2])
    _, _, _, _, Q_paper = paper_2dof.paper_case()
    assert np.max(np.abs(ROUTES[route](model, q, dq, ddq).Q - Q_paper)) <= 1e-9


def test_A_B_C_equal_closed_forms_elementwise():
    """
    A (eq. (20)-(22)), B (eq. (23)) and C (eq. (24)) equal the closed forms element-wise.

    On the paper's trajectory and on random configurations.
    """
    model = paper_model()
    _, q_path, _, _, _ = paper_2dof.paper_case()
    q_rand, _, _ = random_states(model, 200, seed=21)
    q = np.concatenate([q_path, q_rand])
    A = dyn.inertia_matrix(model, q)
    dA = dyn.inertia_matrix_derivatives(model, q)
    B = dyn.coriolis_matrix_B(dA)
    C = dyn.centrifugal_matrix_C(dA)
    assert B.shape == (len(q), 2, 1) and C.shape == (len(q), 2, 2)
    np.testing.assert_allclose(A, paper_2dof.inertia_matrix(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, paper_2dof.coriolis_matrix_B(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(C, paper_2dof.centrifugal_matrix_C(q), rtol=0, atol=1e-12)
    # B_2,12 = 0, C_11 = C_22 = 0, C_21 = -C_12 (eq. (23), (24)).
    assert np.max(np.abs(B[:, 1, 0])) < 1e-15
    assert np.max(np.abs(C[:, [0, 1], [0, 1]])) < 1e-15


# ------------------------------------------------------------------------ general properties


@pytest.mark.parametrize('name', sorted(MODELS))
def test_inertia_matrix_is_symmetric_positive_definite(name):
    """A(q) is symmetric and positive definite on random states."""
    model = MODELS[name]
    q, _, _ = random_states(model, 50, seed=22)
    A = dyn.inertia_matrix(model, q)
    np.testing.assert_allclose(A, np.swapaxes(A, 1, 2), rtol=0, atol=1e-14 * _scale(A))
    eig = np.linalg.eigvalsh(A)
    assert np.all(eig > 1e-8 * eig[:, -1:])


@pytest.mark.parametrize('name', sorted(MODELS))
def test_inertia_matrix_derivatives_equal_finite_differences(name):
    """dA/dq_k (analytic) equals the 5-point central difference of A along e_k."""
    model = MODELS[name]
    q, _, _ = random_states(model, 8, seed=23)
    dA = dyn.inertia_matrix_derivatives(model, q)
    assert dA.shape == (len(q), model.n, model.n, model.n)
    for k in range(model.n):
        e = np.eye(model.n)[k]
        fd = _d5(lambda s: dyn.inertia_matrix(model, q + s * e))
        scale = _scale(dyn.inertia_matrix(model, q))
        np.testing.assert_allclose(dA[:, k], fd, rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize('name', sorted(MODELS))
@pytest.mark.parametrize('route', sorted(ROUTES))
def test_B_and_C_satisfy_lagrange_equations_numerically(name, route):
    """
    d/dt dE_C/dq' - dE_C/dq (finite differences of kinetic_energy only) = A q'' + B P + C R.

    dE_C/dq'_i = (E_C(q, q' + e_i) - E_C(q, q' - e_i)) / 2 is exact since E_C is quadratic in q';
    d/dt along q(t) = q + t q' + t^2 q'' / 2 and d/dq by 5-point differences. Then adding
    G = dV/dq gives Q of eq. (7).
    """
    model = MODELS[name]
    q0, dq0, ddq0 = random_states(model, 6, seed=24)
    n = model.n
    eye = np.eye(n)

    def momentum(q, dq):
        return np.stack([(dyn.kinetic_energy(model, q, dq + eye[i])
                          - dyn.kinetic_energy(model, q, dq - eye[i])) / 2.0
                         for i in range(n)], axis=1)

    dp_dt = _d5(lambda s: momentum(q0 + s * dq0 + 0.5 * s ** 2 * ddq0, dq0 + s * ddq0))
    dT_dq = np.stack([_d5(lambda s: dyn.kinetic_energy(model, q0 + s * eye[i], dq0))
                      for i in range(n)], axis=1)
    lagrange = dp_dt - dT_dq
    terms = ROUTES[route](model, q0, dq0, ddq0)
    scale = _scale(terms.Q - terms.gravity)
    np.testing.assert_allclose(lagrange - terms.inertial, terms.coriolis + terms.centrifugal,
                               rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(lagrange + terms.gravity, terms.Q, rtol=0, atol=1e-9 * scale)
    # Teeth: the velocity terms are not negligible here, and B P alone is not enough.
    assert np.max(np.abs(terms.coriolis + terms.centrifugal)) > 1e-2 * scale
    if n > 1:
        assert np.max(np.abs(lagrange - terms.inertial - terms.centrifugal)) > 1e-6 * scale


@pytest.mark.parametrize('name', sorted(MODELS))
def test_gravity_vector_is_gradient_of_potential_energy(name):
    """G = dV/dq, eq. (13), with V = potential_energy, by 5-point differences."""
    model = MODELS[name]
    q, _, _ = random_states(model, 8, seed=25)
    G = dyn.gravity_vector_G(model, q)
    fd = np.stack([_d5(lambda s: dyn.potential_energy(model, q + s * np.eye(model.n)[i]))
                   for i in range(model.n)], axis=1)
    V = dyn.potential_energy(model, q)
    np.testing.assert_allclose(G, fd, rtol=0, atol=1e-9 * _scale(V))
    if np.any(model.gravity):
        assert np.max(np.abs(G)) > 0.1


@pytest.mark.parametrize('name', sorted(MODELS))
def test_kinetic_energy_identity(name):
    """
    1/2 q'^T A q' = sum_l 1/2 m_l |v_Cl|^2 + 1/2 w_l .

    I_l w_l + 1/2 I_m q'^2, with the link velocities of the recursion eq. (4)-(5) and v_C = v_O + w
    x (C - O) (Euler's formula).
    """
    model = MODELS[name]
    q, dq, _ = random_states(model, 20, seed=26)
    w, v = kin.link_velocities(model, q, dq)
    frames = kin.link_frames(model, q)
    R, origin = frames[..., :3, :3], frames[..., :3, 3]
    com = origin + np.einsum('nlab,lb->nla', R, model.coms)
    v_c = v + np.cross(w, com - origin)
    I_world = R @ model.inertias @ np.swapaxes(R, -1, -2)
    E = (0.5 * np.einsum('l,nla,nla->n', model.masses, v_c, v_c)
         + 0.5 * np.einsum('nla,nlab,nlb->n', w, I_world, w)
         + 0.5 * np.einsum('j,nj->n', model.motor_inertias, dq ** 2))
    np.testing.assert_allclose(dyn.kinetic_energy(model, q, dq), E, rtol=1e-12, atol=0)


@pytest.mark.parametrize('name', sorted(MODELS))
@pytest.mark.parametrize('route', sorted(ROUTES))
def test_torque_terms_add_up_and_vectorise(name, route):
    """Q = A q'' + B P + C R + G part by part, and a batch equals the samples one at a time."""
    model = MODELS[name]
    q, dq, ddq = random_states(model, 5, seed=27)
    terms = ROUTES[route](model, q, dq, ddq)
    A = dyn.inertia_matrix(model, q)
    np.testing.assert_allclose(terms.inertial, np.einsum('nij,nj->ni', A, ddq), atol=1e-13)
    np.testing.assert_allclose(terms.Q, terms.inertial + terms.coriolis + terms.centrifugal
                               + terms.gravity, rtol=0, atol=1e-13 * _scale(terms.Q))
    assert dyn.velocity_products_P(dq).shape == (5, model.n_pairs)
    for k in range(len(q)):
        one = ROUTES[route](model, q[k], dq[k], ddq[k]).Q
        np.testing.assert_allclose(one[0], terms.Q[k], rtol=0, atol=1e-13 * _scale(terms.Q))


def test_velocity_products_order_of_eq10():
    """P = [q1' q2', q1' q3', ..., q(n-1)' qn'] and R = [q1'^2, ..., qn'^2], eq. (10), (12)."""
    dq = np.array([[2.0, 3.0, 5.0, 7.0]])
    np.testing.assert_array_equal(dyn.velocity_products_P(dq),
                                  [[6.0, 10.0, 14.0, 15.0, 21.0, 35.0]])
    np.testing.assert_array_equal(dyn.velocity_squares_R(dq), [[4.0, 9.0, 25.0, 49.0]])


def test_motor_inertias_add_to_the_diagonal_only():
    """A(with motors) - A(without) = diag(I_m), eq. (20), (22)."""
    model = MODELS['six_r']
    Im = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    q, _, _ = random_states(model, 4, seed=28)
    diff = dyn.inertia_matrix(model.with_extras(motor_inertias=Im), q) - dyn.inertia_matrix(
        model, q)
    np.testing.assert_allclose(diff, np.broadcast_to(np.diag(Im), diff.shape), atol=1e-13)
