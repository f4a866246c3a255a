# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""review.tracking: plan vs plant figures on hand-made samples whose answers are known."""
import numpy as np
import pytest

from primary_controller.core.kinematics import rotation_about_axis
from primary_controller.review.tracking import (format_tracking, line_distance, rotation_angle,
                                                tracking, tracking_ok, write_tracking_figure)

START, GOAL = np.array([0.5, 0.3, 0.1]), np.array([0.5, 0.5, -0.1])


def _plan(count=101, t0=1_700_000_000_000_000_000):
    t_ns = t0 + np.arange(count, dtype=np.int64) * 1_000_000
    s = np.linspace(0.0, 1.0, count)
    x = START + s[:, None] * (GOAL - START)
    q = np.stack([np.sin(s), np.cos(s)], axis=1)
    return t_ns, x, q


def test_line_distance():
    d = (GOAL - START) / np.linalg.norm(GOAL - START)
    normal = np.cross(d, [1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    points = np.array([START, GOAL, 0.5 * (START + GOAL) + 0.003 * normal,
                       GOAL + 0.002 * d, START - 0.004 * d + 0.003 * normal])
    np.testing.assert_allclose(line_distance(points, START, GOAL),
                               [0.0, 0.0, 0.003, 0.002, 0.005], atol=1e-15)
    assert line_distance(points[:1] + 1.0, START, START)[0] == pytest.approx(np.sqrt(3.0))


def test_known_deviations_joint_errors_and_missing_samples():
    t_ns, x, q = _plan()
    d = (GOAL - START) / np.linalg.norm(GOAL - START)
    normal = np.cross(d, [1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    plant_x = x + 1e-6 * normal                    # 1 um off the line everywhere
    plant_x[40] += 20e-6 * normal                  # 21 um at sample 40 (t = 40 ms)
    plant_x[-1] += 5e-6 * d                        # along the line at the end: not off it
    plant_q = q.copy()
    plant_q[70, 1] += 3e-4
    plant_q[:, 0] += 1e-5
    keep = np.ones(len(t_ns), dtype=bool)
    keep[[10, 11, 12]] = False                     # three samples the plant never produced
    report = tracking(t_ns, x, q, t_ns[keep], plant_q[keep], plant_x[keep], ('a', 'b'))
    assert report.planned_samples == 101 and report.matched_samples == 98
    assert report.missing_samples == 3 and not tracking_ok(report, 1.0)
    assert report.max_line_deviation == pytest.approx(21e-6, rel=1e-9)
    assert report.max_line_deviation_t == pytest.approx(0.040)
    assert report.max_tip_error == pytest.approx(21e-6, rel=1e-9)
    assert report.final_position_error == pytest.approx(np.hypot(1e-6, 5e-6), rel=1e-9)
    np.testing.assert_allclose(report.max_joint_error, [1e-5, 3e-4], rtol=1e-9)
    assert report.max_joint_error_t[1] == pytest.approx(0.070)
    rms = np.sqrt([1e-10, (3e-4) ** 2 / 98])
    np.testing.assert_allclose(report.rms_joint_error, rms, rtol=1e-9)
    np.testing.assert_allclose(report.final_joint_error, [1e-5, 0.0], atol=1e-15)
    text = format_tracking(report, 0.05e-3)
    assert 'max tip deviation from the planned line: 0.021000 mm at t = 0.0400 s' in text
    assert '3 missing' in text and 'FAIL' in text
    full = tracking(t_ns, x, q, t_ns, plant_q, plant_x, ('a', 'b'))
    assert tracking_ok(full, 0.05e-3) and not tracking_ok(full, 0.02e-3)
    assert 'PASS: max tip deviation 0.021000 mm <= 0.05 mm' in format_tracking(full, 0.05e-3)


def test_joint_positions_at_their_own_stamps_and_extra_plant_samples():
    """The recorded planned q comes at its stamps; plant samples outside the plan are ignored."""
    t_ns, x, q = _plan()
    before = t_ns[0] - np.arange(5, 0, -1) * 1_000_000
    plant_t = np.concatenate([before, t_ns])
    plant_x = np.concatenate([np.zeros((5, 3)), x])
    plant_q = np.concatenate([np.zeros((5, 2)), q + 2e-6])
    report = tracking(t_ns, x, q[::2], plant_t, plant_q, plant_x, plan_q_t_ns=t_ns[::2])
    assert report.matched_samples == 101 and report.max_line_deviation == pytest.approx(0.0)
    assert report.joint_error.shape == (51, 2) and report.joint_names == ('joint1', 'joint2')
    np.testing.assert_allclose(report.max_joint_error, [2e-6, 2e-6], rtol=1e-6)
    np.testing.assert_allclose(report.joint_t, np.arange(51) * 2e-3)
    no_q = tracking(t_ns, x, None, t_ns, None, x)
    assert no_q.joint_error.shape == (0, 0) and no_q.joint_names == ()
    assert 'max tip deviation' in format_tracking(no_q)
    with pytest.raises(ValueError, match='one position per stamp'):
        tracking(t_ns, x[:-1], q, t_ns, q, x)


def test_orientation_error():
    t_ns, x, q = _plan()
    R = rotation_about_axis(np.array([0.0, 0.0, 1.0]), np.linspace(0, 1, len(t_ns)))
    tilt = rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.array([2e-3]))[0]
    report = tracking(t_ns, x, q, t_ns, q, x, plan_R=R, plant_R=R @ tilt)
    assert report.max_orientation_error == pytest.approx(2e-3, rel=1e-9)
    assert rotation_angle(R[:1], R[:1] @ rotation_about_axis(
        np.array([0.0, 1.0, 0.0]), np.array([3.0]))[0][None])[0] == pytest.approx(3.0)


def test_figure_is_written(tmp_path):
    t_ns, x, q = _plan()
    report = tracking(t_ns, x, q, t_ns, q + 1e-6, x + 1e-6)
    path = write_tracking_figure(report, tmp_path / 'sub' / 'tracking.png')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10_000
