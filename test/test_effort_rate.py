# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
max_effort_rate: a plan, its seam and a reset are refused when the torque would change faster.

On the session's fakes (`test_controller_session.World`): the bound per chain joint from
command_joints order, the plan's own samples, the step from the torque held before it (a
payload or gravity change since the hold shows there), a reset's step; the parameter's checks.
"""
import dataclasses

import numpy as np
import pytest
from test_controller_session import CONFIG, HIGH, LOW, World

from primary_controller.control.controller_config import config_from_file, effort_rate_bound
from primary_controller.control.parameters import ConfigError


def bounded(w, *rates):
    w.session.config = dataclasses.replace(CONFIG, max_effort_rate=np.array(rates, dtype=float))
    return w


def own_rate(duration=0.3):
    """Return the paper line's largest torque rate per joint, N m/s (planned unbounded)."""
    outcome = World().plan(LOW, HIGH, duration)
    return np.abs(np.diff(outcome.motion.plan.terms.Q, axis=0)).max(axis=0) * CONFIG.rate_hz


def test_a_plan_faster_than_the_bound_is_refused_naming_the_joint_and_a_slower_one_runs():
    rate = own_rate()
    w = bounded(World(), rate[0] * 0.5, np.inf)
    reason = w.refused(LOW, HIGH, 0.3)
    assert reason.startswith('max_effort_rate: the plan would change the torque of joint '
                             "'joint1' at "), reason
    assert 'N m/s at t = ' in reason and f'over its bound {rate[0] * 0.5:g} N m/s' in reason
    assert w.stream.offers == []
    w = bounded(World(), rate[0] * 1.01, rate[1] * 1.01)
    w.plan(LOW, HIGH, 0.3)
    assert len(w.stream.offers) == 1


def test_the_seam_from_the_held_torque_counts():
    """The stream holds another torque than the plan's first (a payload added since): refused."""
    w = bounded(World(), *(own_rate() * 1.01))
    w.session.held_G = np.array([5.0, 0.0])           # as a payload change would leave it
    reason = w.refused(LOW, HIGH, 0.3)
    assert 'at its start, from the torque held before it' in reason, reason
    w.session.held_G = np.zeros(2)
    w.plan(LOW, HIGH, 0.3)


def test_a_reset_that_would_step_the_held_torque_is_refused():
    w = bounded(World(), 1.0, 1.0)
    w.session.held_G = np.array([0.0, 0.01])          # 10 N m/s at 1 kHz
    busy, text = w.session.reset()
    assert busy and text.startswith('max_effort_rate: the reset would change the torque of '
                                    "joint 'joint2'"), text
    assert w.stream.resets == []


@pytest.mark.parametrize('value, says', [([1.0], 'expected 2 rates > 0'),
                                         ([1.0, 0.0], 'expected 2 rates > 0'),
                                         ([1.0, float('inf')], 'values must be finite')])
def test_a_bad_max_effort_rate_is_one_line_naming_it(value, says):
    model = CONFIG.model
    with pytest.raises(ConfigError) as info:
        effort_rate_bound(model, (0, 1), value)
    assert str(info.value).startswith('parameter max_effort_rate=') and says in str(info.value)


def test_the_bound_is_given_in_command_joints_order():
    bound = effort_rate_bound(CONFIG.model, (1, 0), [10.0, 20.0])
    np.testing.assert_array_equal(bound, [20.0, 10.0])
    assert config_from_file().max_effort_rate is None        # [] = no bound
