# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
With a measured topic the session commands nothing it has not measured (on the fakes).

Inactive from the start: plans and checks refused naming why, no torque-rate check against a
command never sent; the first fresh measured state held (`reset`, as the node's timer calls it)
enables the effort commands with that very hold, and then plans run as ever. A stale one does
not activate it.
"""
import numpy as np
from test_controller_session import HIGH, LOW, Q0, tip, World


def inactive():
    w = World(measured=True)
    w.session.active = False          # as the node starts with a measured topic
    return w


def test_before_a_measured_state_is_held_plans_are_refused_and_nothing_is_sent():
    w = inactive()
    reason = w.refused(LOW, HIGH, 0.3)
    assert reason.startswith('inactive: no measured state on /measured/js held yet'), reason
    assert w.stream.offers == [] and w.stream.resets == []
    assert w.session.status()[0] == 'inactive: waiting for a measured state on /measured/js'
    assert ('active', 'false') in w.session.status()[1]


def test_the_first_fresh_measured_state_is_held_and_enables_the_effort_commands():
    w = inactive()
    q = np.array([0.01, 1.5])
    w.measure(q)
    busy, text = w.session.reset()
    assert busy == '' and text.startswith('active: holding the state measured on /measured/js')
    ((hold, held),) = w.stream.resets
    np.testing.assert_array_equal(held, q)
    assert w.stream.enabled == [True] and w.session.active
    np.testing.assert_array_equal(w.session.held_q, q)
    w.session.health.on_held(q, w.stream.command)     # the stream reports the hold
    w.measure(q)
    outcome = w.plan(tip(q), HIGH, 0.3)                # plans run as ever from here
    np.testing.assert_array_equal(outcome.motion.plan.q[0], q)
    w.stream.finish(w.session.health)
    w.measure(outcome.motion.plan.q[-1])
    busy, text = w.session.reset()                     # a later reset: effort already on
    assert busy == '' and w.stream.enabled == [True, False]


def test_a_stale_measured_state_does_not_activate():
    w = inactive()
    w.measure(Q0, age_s=10.0)
    busy, _ = w.session.reset()
    assert 'is stamped 10 s ago' in busy and not w.session.active
    assert w.stream.resets == []
