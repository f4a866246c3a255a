# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Motor sizing figures (core.sizing) against hand computations on the paper case."""
import math

import numpy as np

from chains import paper_model
from primary_controller.core.planner import plan_line
from primary_controller.core.sizing import motor_sizing


def paper_plan():
    return plan_line(paper_model(), np.array([0.0, math.pi / 2]), (0.5, 0.3, 0.0),
                     (0.5, 0.5, 0.0), 1.15)


def test_paper_case_by_hand():
    """RMS and energies by the trapezoid rule written out sample by sample, peaks by max."""
    plan = paper_plan()
    t, dq, Q = plan.t, plan.dq, plan.terms.Q
    sizing = motor_sizing(t, dq, Q)
    for j in range(2):
        square = positive = regenerated = 0.0
        for k in range(len(t) - 1):
            h = t[k + 1] - t[k]
            square += 0.5 * h * (Q[k, j] ** 2 + Q[k + 1, j] ** 2)
            p0, p1 = Q[k, j] * dq[k, j], Q[k + 1, j] * dq[k + 1, j]
            positive += 0.5 * h * (max(p0, 0.0) + max(p1, 0.0))
            regenerated += 0.5 * h * (min(p0, 0.0) + min(p1, 0.0))
        assert math.isclose(sizing.rms_torque[j], math.sqrt(square / 1.15), rel_tol=1e-12)
        assert math.isclose(sizing.positive_energy[j], positive, rel_tol=1e-12)
        assert math.isclose(sizing.regenerated_energy[j], regenerated, rel_tol=1e-12,
                            abs_tol=1e-15)
        assert sizing.peak_torque[j] == max(abs(v) for v in Q[:, j])
        assert sizing.peak_speed[j] == max(abs(v) for v in dq[:, j])
        assert sizing.peak_power[j] == max(abs(a * b) for a, b in zip(Q[:, j], dq[:, j]))


def test_energy_balance_of_a_rest_to_rest_motion_without_gravity():
    """
    The paper arm moves in the horizontal plane, from rest to rest.

    The work of Q, delivered plus regenerated, is the change of kinetic energy: zero (to the
    trapezoid rule's error at 1 kHz); and the motor delivers energy, it does not only take it.
    """
    plan = paper_plan()
    s = motor_sizing(plan.t, plan.dq, plan.terms.Q)
    net = s.positive_energy + s.regenerated_energy
    assert np.all(s.positive_energy > 0) and np.all(s.regenerated_energy < 0)
    assert abs(net.sum()) < 1e-6 * s.positive_energy.sum()


def test_constant_torque_and_speed():
    t = np.linspace(0.0, 2.0, 201)
    dq = np.full((201, 1), -3.0)
    Q = np.full((201, 1), 4.0)
    s = motor_sizing(t, dq, Q)
    assert s.rms_torque[0] == 4.0 and s.peak_power[0] == 12.0
    assert s.positive_energy[0] == 0.0 and math.isclose(s.regenerated_energy[0], -24.0)
