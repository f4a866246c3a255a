# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
planner.plan_line (pure): the paper request, and every rejection reason with its details.

Limit cases are made with dataclasses.replace / ChainModel.with_extras on the paper's model.
Durations are on the sample grid: a request is rounded to round(t_f rate) / rate; the suggested
minimum durations are on that grid and verified by re-planning, so they can be requested verbatim.
"""
import dataclasses
import re

import numpy as np
import pytest

from chains import paper_model
from primary_controller.core import paper_2dof
from primary_controller.core.kinematics import forward_kinematics
from primary_controller.core.paper_2dof import PAPER
from primary_controller.core.planner import (minimum_duration_for_effort, plan_line,
                                             plan_motion, PlannerSettings, PlanRejected)
from primary_controller.core.sizing import motor_sizing
from primary_controller.core.trajectory import matrix_quaternion, straight_line

MODEL = paper_model()
Q0 = np.array(paper_2dof.PAPER_INITIAL_Q)
START = (0.5, 0.3, 0.0)
GOAL = (0.5, 0.5, 0.0)
RATE = 1000.0
PERIOD = 1.0 / RATE
NUMBER = r'([-+0-9.e]+)'
POINT = r'\(([^)]*)\)'
UNLIMITED = {'velocity': np.full(2, np.inf), 'effort': np.full(2, np.inf)}


def reject(*args, **kwargs):
    """Return the message of the PlanRejected that plan_line(*args) must raise."""
    with pytest.raises(PlanRejected) as info:
        plan_line(*args, **kwargs)
    return str(info.value)


def number(pattern, message):
    match = re.search(pattern, message)
    assert match, (pattern, message)
    return float(match.group(1))


def point(pattern, message):
    match = re.search(pattern, message)
    assert match, (pattern, message)
    return np.array([float(v) for v in match.group(1).split(',')])


def up(t):
    """Round a duration up to the sample grid."""
    return np.ceil(t * RATE - 1e-9) / RATE


def down(t):
    """Round a duration down to the sample grid."""
    return np.floor(t * RATE + 1e-9) / RATE


def replaced(**changes):
    return dataclasses.replace(MODEL, **changes)


# ---------------------------------------------------------------------------- the paper request


def test_paper_request_is_accepted_with_closed_form_torques():
    """
    (0.5, 0.3) -> (0.5, 0.5) m in 1.15 s at 1000 Hz from q0 = [0, pi/2].

    1151 samples, Q = closed form eq. (20)-(24) to 1e-9 N m, ending exactly at the goal.
    """
    plan = plan_line(MODEL, Q0, START, GOAL, 1.15)
    assert len(plan.t) == 1151 and plan.q.shape == (1151, 2)
    assert plan.duration == pytest.approx(1.15, abs=1e-12)
    _, q, dq, ddq, Q = paper_2dof.paper_case()
    assert np.max(np.abs(plan.terms.Q - Q)) <= 1e-9
    np.testing.assert_allclose(plan.q, q, atol=1e-9)
    np.testing.assert_array_equal(plan.x[-1], GOAL)
    np.testing.assert_allclose(forward_kinematics(MODEL, plan.q), plan.x, atol=1e-11)
    assert any('orientation ignored' in note for note in plan.notes)


def test_plan_line_is_pure():
    """Same request, same plan; the inputs are not modified."""
    q_now = Q0.copy()
    a = plan_line(MODEL, q_now, START, GOAL, 1.15)
    b = plan_line(MODEL, q_now, START, GOAL, 1.15)
    np.testing.assert_array_equal(q_now, Q0)
    np.testing.assert_array_equal(a.terms.Q, b.terms.Q)
    np.testing.assert_array_equal(a.q, b.q)


def test_start_within_tolerance_starts_from_the_current_pose():
    """
    A start 0.5 mm off (tolerance 1 mm) is accepted.

    The line starts at the exact current tip position, so the stream is continuous.
    """
    plan = plan_line(MODEL, Q0, (0.5, 0.3005, 0.0), GOAL, 1.15)
    np.testing.assert_allclose(plan.x[0], forward_kinematics(MODEL, Q0[None])[0], atol=1e-15)
    np.testing.assert_allclose(plan.q[0], Q0, atol=1e-12)


# ---------------------------------------------------------------------------- rejections


@pytest.mark.parametrize('start, goal, duration, name', [
    ((0.5, np.nan, 0.0), GOAL, 1.15, 'start position'),
    (START, (0.5, 0.5, np.inf), 1.15, 'goal position'),
    (START, GOAL, np.nan, 'duration'),
    (START, GOAL, np.inf, 'duration'),
])
def test_non_finite_numbers(start, goal, duration, name):
    message = reject(MODEL, Q0, start, goal, duration)
    assert message.startswith(f'non-finite number in {name}')
    assert 'nan' in message or 'inf' in message


@pytest.mark.parametrize('duration, fragments', [
    (0.0, ('duration must be > 0 s', 'got 0 s')),
    (-1.0, ('duration must be > 0 s', 'got -1 s')),
    (1e-4, ('0.0001 s is shorter than two sample periods', '0.002 s at 1000 Hz')),
    (1e6, ('1e+06 s exceeds max_duration 600 s',)),
])
def test_non_positive_and_absurd_durations(duration, fragments):
    message = reject(MODEL, Q0, START, GOAL, duration)
    for fragment in fragments:
        assert fragment in message, message


def test_start_not_at_the_current_pose_gives_both_positions():
    message = reject(MODEL, Q0, (0.5, 0.31, 0.0), GOAL, 1.15)
    assert 'start (0.5, 0.31, 0) m is not the current end-effector position (0.5, 0.3, 0) m' \
        in message
    assert number(r'distance ' + NUMBER, message) == pytest.approx(0.01, rel=1e-3)


def test_a_start_off_what_q_now_is_names_it():
    """A queued motion's q_now is the previous goal: the refusal says so, not 'current'."""
    message = reject(MODEL, Q0, GOAL, START, 1.15,
                     start_is='the goal of the motion it is queued behind')
    assert message.startswith('start (0.5, 0.5, 0) m is not the goal of the motion it is '
                              'queued behind (0.5, 0.3, 0) m (distance 0.2 m'), message


def test_plan_motion_carries_the_quaternions_the_holding_torque_and_the_sizing():
    """One core call for all a plan carries; each part equals its own function's answer."""
    gravity = MODEL.with_extras(gravity=np.array([0.0, -9.81, 0.0]))
    motion = plan_motion(gravity, Q0, START, GOAL, 1.15)
    plan = plan_line(gravity, Q0, START, GOAL, 1.15)
    np.testing.assert_array_equal(motion.plan.terms.Q, plan.terms.Q)
    np.testing.assert_array_equal(motion.quaternions, matrix_quaternion(plan.R))
    np.testing.assert_array_equal(motion.goal_q, plan.q[-1])
    np.testing.assert_allclose(motion.holding_torque, plan.terms.gravity[-1], atol=1e-12)
    assert np.abs(motion.holding_torque).max() > 1.0       # in gravity: not zero
    sizing = motor_sizing(plan.t, plan.dq, plan.terms.Q)
    for field in ('peak_torque', 'rms_torque', 'peak_speed', 'peak_power', 'positive_energy',
                  'regenerated_energy'):
        np.testing.assert_array_equal(getattr(motion.sizing, field), getattr(sizing, field))


def test_unreachable_start():
    message = reject(MODEL, Q0, (0.9, 0.3, 0.0), GOAL, 1.15)
    assert message.startswith('start (0.9, 0.3, 0) m is unreachable')


@pytest.mark.parametrize('goal', [(0.9, 0.5, 0.0), (0.05, 0.05, 0.0), (0.5, 0.5, 0.1)])
def test_unreachable_goal(goal):
    message = reject(MODEL, Q0, START, goal, 1.15)
    assert message.startswith(f'goal ({goal[0]:g}, {goal[1]:g}, {goal[2]:g}) m is unreachable')


def test_path_leaving_the_workspace_mid_way_says_where():
    """
    (0.5, 0.3) -> (-0.3, 0.1) m in 3 s.

    Both ends reachable, but the line crosses the hole r < 0.2 m; the message gives a time and the
    path point there, which is inside the hole.
    """
    goal = (-0.3, 0.1, 0.0)
    assert 0.2 < np.hypot(*goal[:2]) < 0.8
    message = reject(MODEL, Q0, START, goal, 3.0)
    assert message.startswith('path leaves the workspace mid-way')
    t = number(r'at t = ' + NUMBER + ' s', message)
    p = point(r'the point ' + POINT + ' m is unreachable', message)
    path = straight_line(START, goal, 3.0, RATE)
    k = int(round(t * RATE))
    np.testing.assert_allclose(p, path.x[k], rtol=1e-5, atol=1e-6)
    assert np.hypot(p[0], p[1]) < 0.2
    inside = np.flatnonzero(np.hypot(path.x[:, 0], path.x[:, 1]) < 0.2)
    assert inside[0] <= k <= inside[-1]


def _singular_message(q_now, start, goal, duration):
    message = reject(MODEL, np.asarray(q_now, dtype=float), start, goal, duration)
    assert message.startswith('path passes a singular configuration'), message
    s = number(r'smallest singular value of the Jacobian is ' + NUMBER, message)
    assert s < 1e-3 and 'singularity_threshold 0.001' in message
    return message


def test_singular_configuration_goal_at_full_stretch():
    """A line ending at r = l1 + l2 (the stretched arm, q2 = 0) is rejected at its last sample."""
    a = np.arctan2(0.3, 0.5)
    goal = (0.8 * np.cos(a), 0.8 * np.sin(a), 0.0)
    message = _singular_message(Q0, START, goal, 1.15)
    assert number(r'at t = ' + NUMBER + ' s', message) == pytest.approx(1.15)
    q = point(r'q = ' + POINT, message)
    assert abs(q[1]) < 1e-3
    # The same line stopped 1 mm short is fine: the threshold is what rejects it.
    short = (0.799 * np.cos(a), 0.799 * np.sin(a), 0.0)
    plan_line(replaced(**UNLIMITED), Q0, START, short, 1.15)


def test_singular_configuration_start_at_full_stretch():
    message = _singular_message([0.0, 0.0], (0.8, 0.0, 0.0), START, 1.15)
    assert 'at t = 0 s' in message


def test_singular_configuration_line_tangent_to_the_inner_circle():
    """
    The line y = 0.2 m from x = 0.3 to -0.3 m is singular at its middle, t = 1.5 s.

    It touches r = |l1 - l2| = 0.2 m (folded arm, q2 = pi) there.
    """
    q_start = np.array(paper_2dof.inverse_geometry_2r(0.3, 0.2, PAPER.l1, PAPER.l2, 1))
    message = _singular_message(q_start, (0.3, 0.2, 0.0), (-0.3, 0.2, 0.0), 3.0)
    assert number(r'at t = ' + NUMBER + ' s', message) == pytest.approx(1.5, abs=2e-3)
    q = point(r'q = ' + POINT, message)
    assert abs(abs(q[1]) - np.pi) < 1e-3


def test_position_limits():
    """q2 goes from pi/2 down to 1.008 rad on the paper's line: lower = 1.2 rad is crossed."""
    free = plan_line(MODEL, Q0, START, GOAL, 1.15)
    k = int(np.argmax(free.q[:, 1] < 1.2))
    message = reject(replaced(lower=np.array([-3.0, 1.2])), Q0, START, GOAL, 1.15)
    assert "joint 'joint2' leaves its position limits [1.2, 3.14159]" in message
    assert number(r'q = ' + NUMBER, message) == pytest.approx(free.q[k, 1], abs=1e-5)
    assert number(r'at t = ' + NUMBER + ' s', message) == pytest.approx(free.t[k], abs=1e-6)
    assert number(r'q = ' + NUMBER, message) < 1.2


@pytest.mark.parametrize('duration', [0.2, 0.1, 0.05])
def test_velocity_limits_give_the_smallest_duration(duration):
    """
    |q'| > 5 rad/s.

    The message gives the smallest duration on the sample grid whose plan respects the limit (time
    scaling t_f max|q'| / v_max, verified by re-planning): a plan at exactly that duration passes
    the velocity check; one period less does not.
    """
    model = replaced(effort=UNLIMITED['effort'])
    message = reject(model, Q0, START, GOAL, duration)
    assert message.startswith("joint 'joint2' exceeds its velocity limit 5")
    t_min = number(r'respects the velocity limits is ' + NUMBER + ' s', message)
    free = plan_line(replaced(**UNLIMITED), Q0, START, GOAL, duration)
    assert t_min == pytest.approx(duration * np.max(np.abs(free.dq)) / 5.0, abs=2 * PERIOD)
    assert round(t_min / PERIOD) * PERIOD == pytest.approx(t_min, abs=1e-12)
    assert number(r'\|dq\| = ' + NUMBER, message) == pytest.approx(np.max(np.abs(free.dq)),
                                                                   rel=1e-5)
    plan = plan_line(model, Q0, START, GOAL, t_min)
    assert np.max(np.abs(plan.dq)) <= 5.0
    message = reject(model, Q0, START, GOAL, t_min - PERIOD)
    assert 'velocity limit' in message


def test_effort_limits_without_gravity_scale_as_one_over_t_squared():
    """
    G = 0.

    Q(t_f) = D(s) / t_f^2 exactly on the same s grid (1.15 s at 1000 Hz vs 2.3 s at 500 Hz), so the
    minimum duration is t_f sqrt(max|Q| / E); a plan at it (rounded up to the period) passes and
    one 0.1 % shorter fails.
    """
    free = plan_line(replaced(**UNLIMITED), Q0, START, GOAL, 1.15)
    slow = plan_line(replaced(**UNLIMITED), Q0, START, GOAL, 2.3,
                     settings=PlannerSettings(rate_hz=500.0))
    np.testing.assert_allclose(slow.terms.Q, free.terms.Q / 4.0, rtol=1e-9, atol=1e-13)
    effort = np.array([0.5, 0.1])
    model = replaced(effort=effort, velocity=UNLIMITED['velocity'])
    expected = 1.15 * np.sqrt(np.max(np.abs(free.terms.Q) / effort))
    assert minimum_duration_for_effort(model, free) == pytest.approx(expected, rel=1e-12)
    assert minimum_duration_for_effort(model, slow) == pytest.approx(expected, rel=1e-9)
    message = reject(model, Q0, START, GOAL, 1.15)
    assert message.startswith("joint 'joint1' exceeds its effort limit 0.5")
    t_min = number(r'respects the effort limits is ' + NUMBER + ' s', message)
    assert t_min == up(expected)
    plan = plan_line(model, Q0, START, GOAL, t_min)
    assert np.all(np.abs(plan.terms.Q) <= effort)
    assert 'effort limit' in reject(model, Q0, START, GOAL, t_min - PERIOD)
    assert 'effort limit' in reject(model, Q0, START, GOAL, down(t_min * (1 - 1e-3)))


def test_effort_limits_with_gravity_bisection():
    """
    Vertical plane (g along -y).

    Q = D / t_f^2 + G(q(s)); the bisected minimum duration is tight: 0.1 % longer (rounded up to
    the grid) passes, 0.1 % shorter (rounded down) fails.
    """
    base = MODEL.with_extras(gravity=(0.0, -9.81, 0.0))
    free = plan_line(dataclasses.replace(base, **UNLIMITED), Q0, START, GOAL, 1.15)
    G = np.max(np.abs(free.terms.gravity), axis=0)
    effort = np.array([15.5, 3.0])
    assert np.all(G < effort) and np.any(np.max(np.abs(free.terms.Q), axis=0) > effort)
    model = dataclasses.replace(base, effort=effort, velocity=UNLIMITED['velocity'])
    message = reject(model, Q0, START, GOAL, 1.15)
    t_min = number(r'respects the effort limits is ' + NUMBER + ' s', message)
    assert t_min > 1.15
    plan = plan_line(model, Q0, START, GOAL, up(t_min * (1 + 1e-3)))
    assert np.all(np.abs(plan.terms.Q) <= effort)
    assert 'effort limit' in reject(model, Q0, START, GOAL, down(t_min * (1 - 1e-3)))
    # Not the G = 0 formula: gravity makes the minimum longer than sqrt scaling of D alone.
    D = free.terms.Q - free.terms.gravity
    assert t_min > 1.15 * np.sqrt(np.max(np.abs(D) / effort)) * (1 + 1e-3)


def test_effort_limits_gravity_alone_exceeds():
    """|G| > effort somewhere on the path: no duration helps, and the message says so."""
    model = dataclasses.replace(MODEL.with_extras(gravity=(0.0, -9.81, 0.0)),
                                effort=np.array([5.0, 3.0]))
    message = reject(model, Q0, START, GOAL, 1.15)
    assert 'no duration respects them: gravity alone exceeds the limit' in message


# ---------------------------------------------------------------------------- known planner bugs


def test_planning_at_the_suggested_duration_verbatim():
    model = replaced(effort=np.array([0.5, 0.1]), velocity=UNLIMITED['velocity'])
    t_min = number(r'respects the effort limits is ' + NUMBER + ' s',
                   reject(model, Q0, START, GOAL, 1.15))
    plan_line(model, Q0, START, GOAL, t_min)


def test_velocity_hint_from_a_very_short_request():
    model = replaced(effort=UNLIMITED['effort'])
    t_min = number(r'respects the velocity limits is ' + NUMBER + ' s',
                   reject(model, Q0, START, GOAL, 0.01))
    plan_line(model, Q0, START, GOAL, up(t_min))


def test_non_finite_current_configuration():
    message = reject(MODEL, np.array([np.nan, 1.0]), START, GOAL, 1.15)
    assert 'non-finite' in message
