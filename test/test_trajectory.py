# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The straight line of eq. (14) with the quintic law g(t) of eq. (15)."""
import numpy as np
import pytest

from chains import random_rotation
from primary_controller.core.trajectory import (quintic_law, rotation_exp, rotation_log,
                                                sample_times, straight_line)

EPS = np.finfo(float).eps


@pytest.mark.parametrize('t_f', [1.15, 0.01, 37.0])
def test_quintic_law_boundary_values(t_f):
    """g(0) = 0, g(t_f) = 1, g' and g'' vanish at both ends, g(t_f / 2) = 1/2 (symmetry)."""
    g, dg, ddg = quintic_law(np.array([0.0, t_f, 0.5 * t_f]), t_f)
    assert g[0] == 0.0 and g[1] == 1.0
    assert dg[0] == 0.0 and dg[1] == 0.0
    assert ddg[0] == 0.0 and ddg[1] == 0.0
    assert g[2] == pytest.approx(0.5, abs=1e-15)
    # Peak speed of the quintic: g'(t_f / 2) = 15 / (8 t_f).
    assert dg[2] == pytest.approx(15.0 / (8.0 * t_f), rel=1e-14)


def test_quintic_law_closed_form_and_clipping():
    """The law g is 10 s^3 - 15 s^4 + 6 s^5, monotone in [0, 1], and at the goal after t_f."""
    t_f = 1.15
    t = np.linspace(0.0, t_f, 1001)
    s = t / t_f
    g, dg, _ = quintic_law(t, t_f)
    np.testing.assert_allclose(g, 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5, rtol=0, atol=1e-14)
    assert np.all(np.diff(g) >= 0.0) and np.all(dg >= 0.0)
    g, dg, ddg = quintic_law(np.array([t_f + 0.1, 5.0]), t_f)
    np.testing.assert_array_equal(g, [1.0, 1.0])
    np.testing.assert_array_equal(dg, [0.0, 0.0])
    np.testing.assert_array_equal(ddg, [0.0, 0.0])


@pytest.mark.parametrize('t_f', [1.15, 0.2, 5.0])
def test_quintic_derivatives_match_finite_differences(t_f):
    """
    The derivatives g', g'' equal central differences of g, g' within the derived bound.

    Central difference error of f: h^2 / 6 max|f'''| (+ round-off 2 eps max|f| / h). With
    s = t / t_f: g''' = 60 (1 - 6 s + 6 s^2) / t_f^3, |g'''| <= 60 / t_f^3, and
    |g''''| = 360 |2 s - 1| / t_f^4 <= 360 / t_f^4.
    """
    h = 1e-5 * t_f
    t = np.linspace(h, t_f - h, 777)
    g, dg, ddg = quintic_law(t, t_f)
    gp, dgp, _ = quintic_law(t + h, t_f)
    gm, dgm, _ = quintic_law(t - h, t_f)
    tol_dg = h ** 2 / 6.0 * 60.0 / t_f ** 3 + 4 * EPS * 1.0 / h
    tol_ddg = h ** 2 / 6.0 * 360.0 / t_f ** 4 + 4 * EPS * (15.0 / (8.0 * t_f)) / h
    err_dg = np.max(np.abs((gp - gm) / (2 * h) - dg))
    err_ddg = np.max(np.abs((dgp - dgm) / (2 * h) - ddg))
    assert err_dg <= tol_dg
    assert err_ddg <= tol_ddg
    # The check is able to fail: a g' off by 1e-6 of its peak breaks it.
    assert np.max(np.abs((gp - gm) / (2 * h) - dg * (1 + 1e-6))) > tol_dg


@pytest.mark.parametrize('t_f, rate', [(1.15, 1000.0), (1.1504, 1000.0), (1.1506, 1000.0),
                                       (0.5, 250.0), (2.0, 333.0)])
def test_sample_count_and_times(t_f, rate):
    """round(t_f rate) + 1 samples at k / rate."""
    t = sample_times(t_f, rate)
    K = int(round(t_f * rate))
    assert len(t) == K + 1
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 1.0 / rate, rtol=1e-12)
    assert t[-1] == pytest.approx(K / rate, abs=1e-15)


def test_paper_line_sample_count_and_exact_endpoints():
    """The paper's line: 1151 samples at 1000 Hz, first = start and last = goal exactly."""
    start, goal = np.array([0.5, 0.3, 0.0]), np.array([0.5, 0.5, 0.0])
    path = straight_line(start, goal, 1.15, 1000.0)
    assert len(path.t) == 1151 and path.x.shape == (1151, 3)
    np.testing.assert_array_equal(path.x[0], start)
    np.testing.assert_array_equal(path.x[-1], goal)
    np.testing.assert_array_equal(path.dx[[0, -1]], np.zeros((2, 3)))
    np.testing.assert_array_equal(path.ddx[[0, -1]], np.zeros((2, 3)))


def test_line_with_rounded_duration_ends_exactly_at_goal():
    """A duration off the sample grid is rounded; the last sample is still the goal, exactly."""
    start = np.array([0.123456789, -0.3, 0.7])
    goal = np.array([-0.4, 0.1 / 3.0, 0.2])
    path = straight_line(start, goal, 0.7777, 1000.0)
    assert len(path.t) == 779
    np.testing.assert_array_equal(path.x[-1], goal)
    # Every sample is on the segment: x = start + g (goal - start) with g from eq. (15).
    g, _, _ = quintic_law(path.t, path.t[-1])
    np.testing.assert_allclose(path.x, start + g[:, None] * (goal - start), rtol=0, atol=1e-15)


def test_line_rates_match_finite_differences():
    """The rates x', x'' of the sampled line equal central differences of x, x' (O(dt^2))."""
    start, goal, t_f, rate = np.array([0.5, 0.3, 0.0]), np.array([0.5, 0.5, 0.1]), 1.15, 1000.0
    path = straight_line(start, goal, t_f, rate)
    dt = 1.0 / rate
    d = np.linalg.norm(goal - start)
    fd_dx = (path.x[2:] - path.x[:-2]) / (2 * dt)
    fd_ddx = (path.dx[2:] - path.dx[:-2]) / (2 * dt)
    tol_dx = dt ** 2 / 6.0 * 60.0 / t_f ** 3 * d + 4 * EPS / dt
    tol_ddx = dt ** 2 / 6.0 * 360.0 / t_f ** 4 * d + 4 * EPS / dt
    assert np.max(np.linalg.norm(fd_dx - path.dx[1:-1], axis=1)) <= tol_dx
    assert np.max(np.linalg.norm(fd_ddx - path.ddx[1:-1], axis=1)) <= tol_ddx


def test_orientation_path_turns_about_one_axis_by_the_same_law():
    """R(0) = R_i, R(t_f) = R_f, and w, w' equal finite differences of R and w."""
    rng = np.random.default_rng(5)
    R_i, R_f = random_rotation(rng), random_rotation(rng)
    t_f, rate = 2.0, 500.0
    path = straight_line([0, 0, 0], [0.1, 0.2, 0.3], t_f, rate, R_i, R_f)
    np.testing.assert_allclose(path.R[0], R_i, atol=1e-15)
    np.testing.assert_allclose(path.R[-1], R_f, atol=1e-12)
    dt = 1.0 / rate
    # Angular velocity in the base frame: log(R(t + dt) R(t - dt)^T) / (2 dt).
    fd_w = rotation_log(path.R[2:] @ np.swapaxes(path.R[:-2], 1, 2)) / (2 * dt)
    theta = np.linalg.norm(rotation_log(R_i.T @ R_f))
    tol_w = dt ** 2 / 6.0 * 60.0 / t_f ** 3 * theta + 1e-12 / dt
    assert np.max(np.linalg.norm(fd_w - path.w[1:-1], axis=1)) <= tol_w
    fd_dw = (path.w[2:] - path.w[:-2]) / (2 * dt)
    tol_dw = dt ** 2 / 6.0 * 360.0 / t_f ** 4 * theta + 4 * EPS / dt
    assert np.max(np.linalg.norm(fd_dw - path.dw[1:-1], axis=1)) <= tol_dw


@pytest.mark.parametrize('angle', [0.0, 1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-6, np.pi])
def test_rotation_log_and_exp_are_inverse(angle):
    """exp(log(R)) = R and log(exp(v)) = v (|v| < pi), also near 0 and near pi."""
    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    v = angle * axis
    R = rotation_exp(v[None])[0]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    back = rotation_log(R)
    np.testing.assert_allclose(rotation_exp(back[None])[0], R, atol=1e-13)
    if angle < np.pi:
        # arccos near pi: theta is known to eps / sin(theta) <= 2.3e-10 here.
        np.testing.assert_allclose(back, v, atol=1e-12 + 2 * EPS / max(np.sin(angle), 1e-6))
    else:
        assert np.linalg.norm(back) == pytest.approx(np.pi, abs=1e-12)


def test_quaternion_conversions_round_trip():
    """
    matrix_quaternion and quaternion_matrix (ROS x, y, z, w) invert each other.

    And agree with rotation_exp: a turn by theta about u is (u sin(theta/2), cos(theta/2)).
    """
    from primary_controller.core.trajectory import (matrix_quaternion, quaternion_matrix,
                                                    rotation_exp)
    rng = np.random.default_rng(7)
    rotvec = rng.normal(size=(50, 3))
    rotvec[0] = [np.pi - 1e-9, 0.0, 0.0]                       # near a half turn
    R = rotation_exp(rotvec)
    quat = matrix_quaternion(R)
    np.testing.assert_allclose(quaternion_matrix(quat), R, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    theta = np.linalg.norm(rotvec[1])
    expected = np.r_[rotvec[1] / theta * np.sin(theta / 2), np.cos(theta / 2)]
    assert np.allclose(quat[1], expected, atol=1e-12) or np.allclose(quat[1], -expected,
                                                                     atol=1e-12)
    np.testing.assert_allclose(quaternion_matrix([[0.0, 0.0, 0.0, 2.0]])[0], np.eye(3))


def test_a_line_without_a_turn_keeps_the_start_orientation_bit_for_bit():
    """No turn (phi = 0, the same orientation at both ends): R_i at each sample, as exp(0)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        R_i = random_rotation(rng)
        path = straight_line([0, 0, 0], [0.1, 0.2, 0.3], 0.5, 1000.0, R_i, R_i)
        turned = R_i @ rotation_exp(np.zeros((len(path.t), 3)))
        np.testing.assert_array_equal(path.R, turned)
