# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Inverse geometric model.

DLS solver, both 2R branches, unreachable targets, and q, q', q'' along a path (non-redundant, 6-D
pose task, and a redundant planar 3R arm).
"""
import dataclasses

import numpy as np
import pytest

from chains import paper_model, planar_chain, random_states, six_r_chain
from primary_controller.core import inverse_geometry as ig
from primary_controller.core import joint_motion as motion
from primary_controller.core import kinematics as kin
from primary_controller.core import paper_2dof
from primary_controller.core.paper_2dof import PAPER
from primary_controller.core.trajectory import rotation_exp, rotation_log, straight_line

EPS = np.finfo(float).eps


def _reachable_2r_targets(count, seed):
    """Random targets strictly inside the annulus 0.2 < r < 0.8 of the paper's arm."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.25, 0.75, count)
    a = rng.uniform(-np.pi, np.pi, count)
    return np.stack([r * np.cos(a), r * np.sin(a), np.zeros(count)], axis=1)


def test_round_trip_2dof():
    """FK(IK(x)) = x on random reachable targets, from seeds 0.3 rad off a solution."""
    model = paper_model()
    q_true, _, _ = random_states(model, 200, seed=41)
    q_true[:, 1] = np.where(np.abs(np.sin(q_true[:, 1])) < 0.2, 1.0, q_true[:, 1])
    x = kin.forward_kinematics(model, q_true)
    rng = np.random.default_rng(42)
    q = ig.inverse_geometry(model, x, q_true + rng.uniform(-0.3, 0.3, q_true.shape))
    assert np.max(np.linalg.norm(kin.forward_kinematics(model, q) - x, axis=1)) <= 1e-11


def test_round_trip_six_joints_pose_task():
    """
    6 joints: the task is the pose; FK(IK(x, R)) = (x, R) from seeds 0.2 rad off.

    Targets are kept away from singular poses (smallest singular value of the 6x6 task
    Jacobian > 0.03): next to one, DLS from a 0.2 rad seed can stall in a local minimum of the
    error or wander through the singular region (seen: residuals 1.5e-3 and 0.17 at
    sigma_min = 4.4e-3 and 1.0e-2), which is the solver's known limit, not a round-trip failure.
    """
    model = six_r_chain().model()
    assert model.task_dim == 6
    q_true, _, _ = random_states(model, 150, seed=43)
    sigma_min = np.linalg.svd(ig.task_jacobian(model, q_true), compute_uv=False)[:, -1]
    q_true = q_true[sigma_min > 0.03]
    assert len(q_true) >= 50
    T = kin.tip_frame(model, q_true)
    rng = np.random.default_rng(44)
    seeds = q_true + rng.uniform(-0.2, 0.2, q_true.shape)
    q = ig.inverse_geometry(model, T[:, :3, 3], seeds, T[:, :3, :3])
    T_sol = kin.tip_frame(model, q)
    assert np.max(np.linalg.norm(T_sol[:, :3, 3] - T[:, :3, 3], axis=1)) <= 1e-11
    rot_err = rotation_log(T_sol[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2))
    assert np.max(np.linalg.norm(rot_err, axis=1)) <= 1e-11
    # Without the orientation the 6R chain would only match the position: R is really used.
    assert np.max(np.abs(T_sol[:, :3, :3] - kin.tip_frame(model, seeds)[:, :3, :3])) > 1e-3


@pytest.mark.parametrize('elbow', [1, -1])
def test_both_2r_branches(elbow):
    """
    Closed form elbow = +1 (q2 > 0) and -1 (q2 < 0) equal the numeric solution.

    Seeded near each branch, and both reach the target.
    """
    model = paper_model()
    x = _reachable_2r_targets(100, seed=45)
    q1, q2 = paper_2dof.inverse_geometry_2r(x[:, 0], x[:, 1], PAPER.l1, PAPER.l2, elbow)
    closed = np.stack([q1, q2], axis=1)
    assert np.all(elbow * closed[:, 1] > 0.0)
    fx, fy = paper_2dof.forward_geometry_2r(q1, q2, PAPER.l1, PAPER.l2)
    np.testing.assert_allclose(np.stack([fx, fy], 1), x[:, :2], atol=1e-14)
    rng = np.random.default_rng(46)
    numeric = ig.inverse_geometry(model, x, closed + rng.uniform(-0.2, 0.2, closed.shape))
    wrapped = np.angle(np.exp(1j * (numeric - closed)))
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)


def test_2r_branches_are_distinct():
    """The two closed-form branches differ (mirror images about the line base-target)."""
    x = _reachable_2r_targets(20, seed=47)
    up = np.stack(paper_2dof.inverse_geometry_2r(x[:, 0], x[:, 1], 0.5, 0.3, 1), 1)
    down = np.stack(paper_2dof.inverse_geometry_2r(x[:, 0], x[:, 1], 0.5, 0.3, -1), 1)
    np.testing.assert_allclose(up[:, 1], -down[:, 1], atol=1e-15)
    assert np.min(np.abs(up[:, 1] - down[:, 1])) > 0.1


@pytest.mark.parametrize('target, distance', [((0.9, 0.0, 0.0), '0.9'),
                                              ((0.05, 0.05, 0.0), '0.0707107'),
                                              ((0.0, 0.0, 0.0), '0')])
def test_unreachable_targets(target, distance):
    """
    Outside the annulus.

    Inverse_geometry.Unreachable (numeric) and paper_2dof.Unreachable (closed form), each naming
    the target; the closed form gives distance and workspace.
    """
    model = paper_model()
    with pytest.raises(ig.Unreachable) as info:
        ig.inverse_geometry(model, [target], [0.0, 1.0])
    message = str(info.value)
    assert 'not reachable' in message and str(list(map(float, target))) in message
    assert info.value.index == 0 and info.value.residual > 1e-3
    with pytest.raises(paper_2dof.Unreachable) as info:
        paper_2dof.inverse_geometry_2r(target[0], target[1], PAPER.l1, PAPER.l2)
    message = str(info.value)
    assert f'at distance {distance} m' in message and '[0.2, 0.8] m' in message


def test_unreachable_index_in_a_batch_and_out_of_plane():
    """
    In a batch the exception names the first unreachable target.

    Z != 0 is unreachable for the planar arm (the residual is the out-of-plane distance).
    """
    model = paper_model()
    x = np.array([[0.5, 0.3, 0.0], [0.6, 0.1, 0.0], [0.5, 0.3, 0.05], [1.0, 0.0, 0.0]])
    with pytest.raises(ig.Unreachable) as info:
        ig.inverse_geometry(model, x, [0.0, 1.0])
    assert info.value.index == 2
    assert info.value.residual == pytest.approx(0.05, rel=1e-6)
    assert '[0.5, 0.3, 0.05]' in str(info.value)


def test_paper_joint_motion_equals_closed_form():
    """joint_motion on straight_line = joint_motion_2r (closed form) for q, q', q''."""
    model = paper_model()
    path = straight_line([0.5, 0.3, 0.0], [0.5, 0.5, 0.0], 1.15, 1000.0)
    q, dq, ddq = motion.joint_motion(model, path, paper_2dof.PAPER_INITIAL_Q)
    _, q_c, dq_c, ddq_c, _ = paper_2dof.paper_case()
    np.testing.assert_allclose(q, q_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dq, dq_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ddq, ddq_c, rtol=0, atol=1e-9)


def test_joint_motion_stays_on_the_branch_of_q0():
    """Started on the elbow -1 branch, joint_motion follows the closed form with elbow = -1."""
    model = paper_model()
    start, goal = (0.5, 0.3), (0.5, 0.5)
    q0 = np.array(paper_2dof.inverse_geometry_2r(*start, PAPER.l1, PAPER.l2, -1))
    path = straight_line([*start, 0.0], [*goal, 0.0], 1.15, 1000.0)
    q, dq, ddq = motion.joint_motion(model, path, q0)
    _, q_c, dq_c, ddq_c, _ = paper_2dof.paper_case(elbow=-1)
    np.testing.assert_allclose(q, q_c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ddq, ddq_c, rtol=0, atol=1e-8)
    assert np.all(q[:, 1] < 0.0)


def _fd_errors(q, dq, ddq, dt):
    """
    Return the central-difference residuals of q -> q' and q' -> q'' and their bounds.

    At interior samples, the truncation bounds derived from the data:
    (q_{k+1} - q_{k-1}) / (2 dt) - q'_k = dt^2 / 6 q'''(t_k) + O(dt^4), with q''' estimated by
    central differences of q''; likewise the q'' residual is dt^2 / 6 q''''(t_k) + O(dt^4), with
    q'''' from second differences of q''. The bounds take the largest |q'''|, |q''''| over each
    3-sample window times 1.5 (for the O(dt^4) and estimation error) plus round-off
    (~1e3 eps max|q'| / dt, the pseudo-inverse being accurate to ~1e3 eps).
    """
    e1 = (q[2:] - q[:-2]) / (2 * dt) - dq[1:-1]
    e2 = (dq[2:] - dq[:-2]) / (2 * dt) - ddq[1:-1]
    d3 = np.abs(np.gradient(ddq, dt, axis=0))
    d4 = np.abs(np.gradient(np.gradient(ddq, dt, axis=0), dt, axis=0))
    window = np.maximum.reduce
    b3 = window([d3[:-2], d3[1:-1], d3[2:]])
    b4 = window([d4[:-2], d4[1:-1], d4[2:]])
    round1 = 1e3 * EPS * np.max(np.abs(q)) / dt
    round2 = 1e3 * EPS * np.max(np.abs(dq)) / dt
    return e1, e2, 1.5 * dt ** 2 / 6 * b3 + round1, 1.5 * dt ** 2 / 6 * b4 + round2


def test_six_joint_pose_path_rates_are_derivatives_of_q():
    """6R along a line with a turning orientation: q' and q'' are the derivatives of q."""
    model = six_r_chain().model()
    q0 = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.6])
    T0 = kin.tip_frame(model, q0[None])[0]
    R_f = T0[:3, :3] @ kin.rotation_about_axis(np.array([0.0, 0.6, 0.8]), 0.4)[None][0]
    rate = 1000.0
    path = straight_line(T0[:3, 3], T0[:3, 3] + [0.05, -0.04, 0.03], 1.0, rate, T0[:3, :3], R_f)
    q, dq, ddq = motion.joint_motion(model, path, q0)
    T = kin.tip_frame(model, q)
    assert np.max(np.linalg.norm(T[:, :3, 3] - path.x, axis=1)) <= 1e-11
    rot = rotation_log(T[:, :3, :3] @ np.swapaxes(path.R, 1, 2))
    assert np.max(np.linalg.norm(rot, axis=1)) <= 1e-11
    e1, e2, b1, b2 = _fd_errors(q, dq, ddq, 1.0 / rate)
    assert np.all(np.abs(e1) <= b1)
    assert np.all(np.abs(e2) <= b2)


# ---------------------------------------------------------------------------- redundant chain


@pytest.fixture(scope='module')
def redundant_motion():
    """Planar 3R (z axes), position task: n = 3, task rank 2; a 1 s line at 1000 Hz."""
    model = planar_chain().model()
    assert model.task_dim == 3 and ig.structural_rank(model) == 2
    q0 = np.array([0.3, 1.2, 0.9])
    x0 = kin.forward_kinematics(model, q0[None])[0]
    goal = x0 + np.array([0.12, -0.18, 0.0])
    rate = 1000.0
    path = straight_line(x0, goal, 1.0, rate)
    q, dq, ddq = motion.joint_motion(model, path, q0)
    return model, path, q, dq, ddq, 1.0 / rate


def test_redundant_motion_tracks_the_line(redundant_motion):
    """FK(q) follows the line within 1e-9 m (q' = J+ x' integrated to ~1e-13)."""
    model, path, q, _, _, _ = redundant_motion
    assert np.max(np.linalg.norm(kin.forward_kinematics(model, q) - path.x, axis=1)) <= 1e-9


def test_redundant_rates_are_derivatives_of_q(redundant_motion):
    """Central differences of q give q' and of q' give q'' within the derived O(dt^2) bounds."""
    _, _, q, dq, ddq, dt = redundant_motion
    e1, e2, b1, b2 = _fd_errors(q, dq, ddq, dt)
    assert np.all(np.abs(e1) <= b1), np.max(np.abs(e1) / b1)
    assert np.all(np.abs(e2) <= b2), np.max(np.abs(e2) / b2)
    # The bounds are tight: below 1e-4 of the largest |q''| (~2.6 rad/s^2 here).
    assert np.max(b2) < 1e-4 * np.max(np.abs(ddq)) and np.max(np.abs(ddq)) > 0.1


def _rk4_minimum_norm(model, q0, v, steps):
    """
    Return the reference: classical RK4 on dq/ds = J+(q) v over s in [0, 1] (pinv).

    (steps + 1, n).
    """
    m = model.task_dim

    def f(q):
        return np.linalg.pinv(ig.task_jacobian(model, q[None])[0], rcond=1e-10) @ v[:m]
    q = [np.asarray(q0, dtype=float)]
    h = 1.0 / steps
    for _ in range(steps):
        k1 = f(q[-1])
        k2 = f(q[-1] + 0.5 * h * k1)
        k3 = f(q[-1] + 0.5 * h * k2)
        k4 = f(q[-1] + h * k3)
        q.append(q[-1] + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(q)


@pytest.mark.parametrize('name', ['planar3', 'seven_r'])
def test_minimum_norm_path_equals_an_rk4_integration(name):
    """
    The spectral (Chebyshev-Picard) solution of dq/ds = J+ v equals classical RK4.

    RK4 with 400 steps (error ~1e-11), evaluated on RK4's grid of s.
    """
    from chains import seven_r_chain
    model = planar_chain().model() if name == 'planar3' else seven_r_chain().model()
    q0 = np.array([0.3, 1.2, 0.9]) if name == 'planar3' else np.array(
        [0.3, -0.5, 0.8, 1.1, -0.4, 0.9, 0.2])
    T0 = kin.tip_frame(model, q0[None])[0]
    six = model.task_dim == 6
    R = T0[:3, :3] if six else None
    R_f = R @ kin.rotation_about_axis(np.array([0.0, 0.6, 0.8]), 0.3) if six else None
    line = straight_line(T0[:3, 3], T0[:3, 3] + [0.06, -0.05, 0.03 if six else 0.0], 1.0,
                         1000.0, R, R_f)
    # The same line sampled at s = k / 400 (what minimum_norm_path reads: g, displacement, and
    # x, R for its tracking check).
    s_grid = np.arange(401) / 400.0
    d, phi = line.displacement[:3], line.displacement[3:]
    grid = dataclasses.replace(
        line, g=s_grid, x=line.x[0] + s_grid[:, None] * d,
        R=rotation_exp(s_grid[:, None] * phi) @ line.R[0])
    q = motion.minimum_norm_path(model, grid, q0)
    ref = _rk4_minimum_norm(model, q0, line.displacement, 400)
    np.testing.assert_allclose(q, ref, rtol=0, atol=1e-10)
    assert np.max(np.abs(ref[-1] - ref[0])) > 0.05


def test_naive_minimum_norm_acceleration_fails_the_same_check(redundant_motion):
    """
    q''_naive = J+ (x'' - J' q') is not the derivative of q' = J+ x' for a redundant chain.

    It misses the null-space term (1 - J+ J) J'^T J+^T q' and fails the same check by far.
    """
    model, path, q, dq, ddq, dt = redundant_motion
    J = ig.task_jacobian(model, q)
    Jp = np.linalg.pinv(J, rcond=1e-10)
    Jd = kin.geometric_jacobian_dot(model, q, dq)[:, :3]
    naive = np.einsum('nij,nj->ni', Jp, path.ddx - np.einsum('nij,nj->ni', Jd, dq))
    _, e2, _, b2 = _fd_errors(q, dq, ddq, dt)
    e2_naive = (dq[2:] - dq[:-2]) / (2 * dt) - naive[1:-1]
    assert np.max(np.abs(e2_naive) / b2) > 100.0
    # Both accelerations produce the same task acceleration (they differ in the null space).
    np.testing.assert_allclose(np.einsum('nij,nj->ni', J, naive - ddq), 0.0, atol=1e-9)
    assert np.max(np.abs(naive - ddq)) > 1e-3


def test_joint_rates_non_redundant_has_no_null_space_term():
    """For a square chain q'' = J^-1 (x'' - J' q') exactly (the paper's arm)."""
    model = paper_model()
    q, _, _ = random_states(model, 20, seed=48)
    q[:, 1] = np.where(np.abs(np.sin(q[:, 1])) < 0.3, 1.0, q[:, 1])
    rng = np.random.default_rng(49)
    xd, xdd = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    xd[:, 2] = xdd[:, 2] = 0.0
    dq, ddq = motion.joint_rates(model, q, xd, xdd)
    J = kin.geometric_jacobian(model, q)[:, :2]
    np.testing.assert_allclose(np.einsum('nij,nj->ni', J, dq), xd[:, :2], atol=1e-12)
    Jd = kin.geometric_jacobian_dot(model, q, dq)[:, :2]
    np.testing.assert_allclose(np.einsum('nij,nj->ni', J, ddq)
                               + np.einsum('nij,nj->ni', Jd, dq), xdd[:, :2], atol=1e-11)
