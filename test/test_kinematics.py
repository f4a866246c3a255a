# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Forward kinematics eq. (1)-(3), the link velocity recursion eq. (4)-(6), Jacobians and J'.

Every analytic quantity is checked against central finite differences of forward kinematics.
Central difference with step h: truncation h^2 / 6 max|f'''| plus round-off ~ eps max|f| / h;
with h = 1e-5 and |f|, |f'''| = O(1) on these sub-metre chains both are ~1e-11, so 1e-9
(scaled by max(1, |f|)) leaves a margin of ~100 and still fails on any wrong column.
"""
import numpy as np
import pytest

from chains import all_models, paper_model, planar_chain, random_states
from primary_controller.core import kinematics as kin
from primary_controller.core.paper_2dof import forward_geometry_2r, PAPER
from primary_controller.core.trajectory import rotation_log

MODELS = all_models()
H = 1e-5
TOL = 1e-9


def _frames_fd(model, q, direction):
    """Central differences of link frames along `direction`: linear and angular velocities."""
    Tp = kin.link_frames(model, q + H * direction)
    Tm = kin.link_frames(model, q - H * direction)
    T = kin.link_frames(model, q)
    v = (Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * H)
    RT = np.swapaxes(T[..., :3, :3], -1, -2)
    w = (rotation_log((Tp[..., :3, :3] @ RT).reshape(-1, 3, 3))
         - rotation_log((Tm[..., :3, :3] @ RT).reshape(-1, 3, 3))).reshape(v.shape) / (2 * H)
    return v, w


@pytest.mark.parametrize('name', sorted(MODELS))
def test_geometric_jacobian_equals_finite_differences_of_fk(name):
    """Column j: [d p / d q_j ; log(R(q + h e_j) R(q)^T) / h] by central differences."""
    model = MODELS[name]
    q, _, _ = random_states(model, 6, seed=11)
    J = kin.geometric_jacobian(model, q)
    assert J.shape == (6, 6, model.n)
    for j in range(model.n):
        e = np.zeros(model.n)
        e[j] = 1.0
        Tp, Tm = kin.tip_frame(model, q + H * e), kin.tip_frame(model, q - H * e)
        R = kin.tip_frame(model, q)[:, :3, :3]
        dp = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * H)
        RT = np.swapaxes(R, 1, 2)
        dw = (rotation_log(Tp[:, :3, :3] @ RT) - rotation_log(Tm[:, :3, :3] @ RT)) / (2 * H)
        np.testing.assert_allclose(J[:, :3, j], dp, rtol=0, atol=TOL)
        np.testing.assert_allclose(J[:, 3:, j], dw, rtol=0, atol=TOL)


@pytest.mark.parametrize('name', sorted(MODELS))
def test_geometric_jacobian_dot_equals_derivative_along_dq(name):
    """dJ/dt = (J(q + h q') - J(q - h q')) / (2 h) (q' of unit order)."""
    model = MODELS[name]
    q, dq, _ = random_states(model, 6, seed=12, speed=1.0)
    Jd = kin.geometric_jacobian_dot(model, q, dq)
    fd = (kin.geometric_jacobian(model, q + H * dq)
          - kin.geometric_jacobian(model, q - H * dq)) / (2 * H)
    np.testing.assert_allclose(Jd, fd, rtol=0, atol=TOL)
    # The check can fail: J' of a different velocity is far from it.
    assert np.max(np.abs(kin.geometric_jacobian_dot(model, q, 1.1 * dq) - fd)) > 1e3 * TOL


@pytest.mark.parametrize('name', sorted(MODELS))
def test_link_velocities_recursion_matches_frames_and_jacobian(name):
    """
    Eq.

    (4)-(6): w_i and v_Oi equal the time derivatives of 0T_i(q(t)) along q', and the tip velocity
    v_On + w_n x (p - O_n), w_n equals J q'.
    """
    model = MODELS[name]
    q, dq, _ = random_states(model, 5, seed=13, speed=1.0)
    w, v = kin.link_velocities(model, q, dq)
    v_fd, w_fd = _frames_fd(model, q, dq)
    np.testing.assert_allclose(w, w_fd, rtol=0, atol=TOL)
    np.testing.assert_allclose(v, v_fd, rtol=0, atol=TOL)
    tip = kin.forward_kinematics(model, q)
    origin = kin.link_frames(model, q)[:, -1, :3, 3]
    twist = np.einsum('nij,nj->ni', kin.geometric_jacobian(model, q), dq)
    np.testing.assert_allclose(v[:, -1] + np.cross(w[:, -1], tip - origin), twist[:, :3],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, -1], twist[:, 3:], rtol=0, atol=1e-12)


def test_link_frames_compose_relative_transforms_eq3():
    """0T_i = 0T_1 1T_2 ... i-1T_i (eq. (3)); a point P of link i maps by eq. (2)."""
    model = MODELS['six_r']
    q, _, _ = random_states(model, 3, seed=14)
    rel = kin.joint_transforms(model, q)
    frames = kin.link_frames(model, q)
    for k in range(len(q)):
        T = np.eye(4)
        for i in range(model.n):
            T = T @ rel[k, i]
            np.testing.assert_allclose(frames[k, i], T, atol=1e-14)
            R = T[:3, :3]
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    tip = (frames[:, -1] @ model.tip_offset)[:, :3, 3]
    np.testing.assert_allclose(kin.forward_kinematics(model, q), tip, atol=1e-15)


def test_paper_forward_kinematics_equals_closed_form():
    """The paper's arm: O_s = (l1 c1 + l2 c12, l1 s1 + l2 s12, 0)."""
    model = paper_model()
    q, _, _ = random_states(model, 50, seed=15)
    x, y = forward_geometry_2r(q[:, 0], q[:, 1], PAPER.l1, PAPER.l2)
    p = kin.forward_kinematics(model, q)
    np.testing.assert_allclose(p, np.stack([x, y, 0 * x], 1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(kin.forward_kinematics(model, [0.0, np.pi / 2]),
                               [[0.5, 0.3, 0.0]], atol=1e-15)


def test_prismatic_joint_translates_along_its_axis():
    """A translation joint (sigma = 1, eq. (6)) moves its child frame by q u along its axis."""
    model = MODELS['prismatic']
    assert list(model.sigma) == [0.0, 1.0, 0.0]
    q = np.array([[0.3, 0.0, -0.2], [0.3, 0.25, -0.2]])
    T = kin.link_frames(model, q)
    axis_world = T[0, 1, :3, :3] @ model.axes[1]
    np.testing.assert_allclose(T[1, 1, :3, 3] - T[0, 1, :3, 3], 0.25 * axis_world, atol=1e-15)
    np.testing.assert_allclose(T[1, :, :3, :3], T[0, :, :3, :3], atol=1e-15)


def test_rpy_matrix_is_urdf_convention():
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z)."""
    r, p, y = 0.3, -1.1, 2.5
    Rx, Ry, Rz = (kin.rotation_about_axis(np.eye(3)[i], a)
                  for i, a in ((0, r), (1, p), (2, y)))
    np.testing.assert_allclose(kin.rpy_matrix((r, p, y)), Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(kin.rotation_about_axis(np.array([0, 0, 1.0]), np.pi / 2),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_matrix_rpy_inverts_the_urdf_rotation():
    """rpy_matrix(matrix_rpy(R)) = R, also at pitch = +-pi/2 where roll and yaw share an axis."""
    rng = np.random.default_rng(3)
    cases = [rng.uniform(-3, 3, 3) for _ in range(50)]
    cases += [np.array([0.4, np.pi / 2, -0.3]), np.array([0.4, -np.pi / 2, 1.2])]
    for rpy in cases:
        R = kin.rpy_matrix(rpy)
        np.testing.assert_allclose(kin.rpy_matrix(kin.matrix_rpy(R)), R, atol=1e-12)


def test_planar_chain_jacobian_has_rank_two_in_position():
    """The planar 3R arm: the position Jacobian has a zero z row and rank 2 (redundant)."""
    model = planar_chain().model()
    q, _, _ = random_states(model, 10, seed=16)
    J = kin.geometric_jacobian(model, q)
    np.testing.assert_array_equal(J[:, 2], 0.0)
    assert np.all(np.linalg.matrix_rank(J[:, :3]) == 2)
