# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
core.stopping: a stop from any state of a motion to rest, its torques, limits and seams.

Eq. (S1)-(S2) are checked against their own boundary conditions and finite differences; the
torques against the paper's matrix route (core.dynamics); the seam of a stop taken in the middle
of the paper's motion against the motion's own torque steps (and a stop that ignores q'' at the
seam steps, which the rate bound catches); the shortest stop against the effort limits on a real
UR5 file with gravity.
"""
import numpy as np
import pytest

from chains import paper_model
from robot_catalogue import CATALOGUE, G_WORLD
from primary_controller.core import dynamics
from primary_controller.core.errors import PlanRejected
from primary_controller.core.paper_2dof import paper_case
from primary_controller.core.stopping import (first_rate_violation, minimum_stop_time,
                                              rest_position, stop_motion, stop_plan)
from primary_controller.core.urdf import load_chain

RATE = 1000.0


def ur5():
    """Return the UR5 of example-robot-data (base_link -> tool0), gravity -9.81 m/s^2 in z."""
    chain = next(c for c in CATALOGUE if c.name == 'ur5')
    return load_chain(chain.urdf(), chain.base_link, chain.tip_link).with_extras(gravity=G_WORLD)


def test_the_stop_meets_the_seam_state_and_ends_at_rest():
    """Eq. (S1)-(S2): q, q', q'' continue the state at the seam; q' = q'' = 0 at T; q' = dq/dt."""
    q0, dq0, ddq0 = np.array([0.3, -1.2]), np.array([0.8, -0.5]), np.array([2.0, 3.0])
    T = 0.25
    t, q, dq, ddq = stop_motion(q0, dq0, ddq0, T, RATE)
    assert len(t) == 250 and t[-1] == pytest.approx(T)
    # The polynomial at s -> 0 from the first samples (one period in): Taylor to second order.
    h = 1 / RATE
    assert np.allclose(q[0], q0 + dq0 * h + ddq0 * h * h / 2, atol=1e-8)
    jerk = -6 * dq0 / T ** 2 - 4 * ddq0 / T                  # q''' at s = 0, from eq. (S1)
    assert np.allclose(dq[0], dq0 + ddq0 * h + jerk * h * h / 2, atol=1e-7)
    snap = 12 * dq0 / T ** 3 + 6 * ddq0 / T ** 2             # q'''' (q'' is quadratic in s)
    assert np.allclose(ddq[0], ddq0 + jerk * h + snap * h * h / 2, atol=1e-10)
    assert np.allclose(dq[-1], 0.0, atol=1e-15) and np.allclose(ddq[-1], 0.0, atol=1e-12)
    assert np.allclose(q[-1], rest_position(q0, dq0, ddq0, T), atol=1e-14)
    # Central differences of q give q', of q' give q''.
    assert np.allclose((q[2:] - q[:-2]) / (2 * h), dq[1:-1], atol=1e-4)     # O(h^2 q''')
    assert np.allclose((dq[2:] - dq[:-2]) / (2 * h), ddq[1:-1], atol=1e-3)


def test_the_stop_torques_are_those_of_the_matrix_route():
    """Q of a stop = A q'' + B P + C R + G of core.dynamics (eq. (7)-(13)), UR5 with gravity."""
    model = ur5()
    rng = np.random.default_rng(5)
    q0 = rng.uniform(-1, 1, model.n)
    plan = stop_plan(model, q0, rng.uniform(-0.5, 0.5, model.n), rng.uniform(-1, 1, model.n),
                     0.3, RATE)
    reference = dynamics.generalized_forces(model, plan.q, plan.dq, plan.ddq)
    assert np.max(np.abs(plan.terms.Q - reference.Q)) < 1e-9
    assert np.allclose(plan.terms.Q[-1], plan.terms.gravity[-1], atol=1e-9)   # at rest: G(q)


def test_a_stop_in_the_paper_motion_has_no_torque_step_at_its_seam():
    """
    Stopping the paper's motion at t = 0.5 s: the seam step is no larger than the motion's own.

    A stop that drops q'' at the seam (q''0 = 0 in eq. (S1)) steps the torque by A(q) q''0:
    the rate bound that passes the right stop catches it.
    """
    model = paper_model()
    t, q, dq, ddq, Q = paper_case(RATE)
    k = int(0.5 * RATE)
    own = np.max(np.abs(np.diff(Q[k - 50:k + 50], axis=0)), axis=0) * RATE   # N m/s near k
    plan = stop_plan(model, q[k], dq[k], ddq[k], 0.2, RATE)
    bound = 1.5 * np.maximum(own, np.max(np.abs(np.diff(plan.terms.Q, axis=0)), axis=0) * RATE)
    assert first_rate_violation(plan.terms.Q, RATE, bound, before=Q[k]) is None
    dropped = stop_plan(model, q[k], dq[k], np.zeros(2), 0.2, RATE)
    violation = first_rate_violation(dropped.terms.Q, RATE, bound, before=Q[k])
    assert violation is not None and violation[0] == 0, violation   # at the seam


def test_the_rate_check_names_the_first_step_over_the_bound():
    """The first step over the bound: the seam from `before` is k = 0; inf leaves a joint free."""
    Q = np.array([[0.0, 0.0], [0.001, 0.0], [0.001, 0.01]])
    assert first_rate_violation(Q, 1000.0, [2.0, 20.0]) is None
    assert first_rate_violation(Q, 1000.0, [2.0, 5.0]) == (2, 1, pytest.approx(10.0))
    assert first_rate_violation(Q, 1000.0, [2.0, 5.0], before=[0.01, 0.0]) == (
        0, 0, pytest.approx(10.0))
    assert first_rate_violation(Q, 1000.0, [np.inf, np.inf], before=[9.0, 9.0]) is None


def test_a_stop_near_a_position_limit_is_shortened_to_stay_within_it():
    """Heading for the upper limit of joint 1: the stop comes to rest before it, said in notes."""
    model = paper_model()
    q0 = np.array([model.upper[0] - 0.01, 0.5])
    plan = stop_plan(model, q0, np.array([0.5, 0.0]), np.zeros(2), 0.2, RATE)
    assert np.all(plan.q[:, 0] <= model.upper[0] + 1e-12)
    assert plan.duration < 0.2 and 'stop shortened to' in plan.notes[0]
    with pytest.raises(PlanRejected, match="joint 'joint1'"):
        stop_plan(model, np.array([model.upper[0], 0.5]), np.array([50.0, 0.0]), np.zeros(2),
                  0.2, RATE)


def test_the_shortest_stop_is_the_first_within_the_effort_limits():
    """At minimum_stop_time every stop from the velocity limits keeps |Q| <= effort; less not."""
    model = ur5()
    q = np.array([0.0, -1.2, 1.0, -0.5, 0.3, 0.0])
    T = minimum_stop_time(model, q, RATE)
    assert 0 < T < 60

    def worst(duration):
        from primary_controller.core.stopping import _worst_effort_ratio, stop_cases
        return max(_worst_effort_ratio(model, q, dq, duration, RATE)
                   for dq in stop_cases(model, q))

    assert worst(T) <= 1.0 < worst(T - 1 / RATE)
