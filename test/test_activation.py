# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The session's activation (`activate`, `deactivate`) on the fakes: nothing unmeasured commanded.

Inactive from the start: plans refused naming why, checks answered; with a measured topic the
first fresh measured state held (`activate`, what the node's activate transition calls)
enables the effort commands with that very hold, and then plans run as ever; a stale one does
not activate it; deactivate sends the last command and refuses plans again.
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
    busy, _ = w.session.reset()
    assert busy.startswith('inactive: ') and w.stream.resets == []
    w.measure(Q0)
    w.session.health.on_held(Q0, 0)
    assert w.plan(LOW, HIGH, 0.3, execute=False).command == 0    # a check is answered
    assert w.session.status()[0] == 'inactive: waiting for a measured state on /measured/js'
    assert ('active', 'false') in w.session.status()[1]


def test_the_first_fresh_measured_state_is_held_and_enables_the_effort_commands():
    w = inactive()
    q = np.array([0.01, 1.5])
    w.measure(q)
    busy, text = w.session.activate()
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
    w.session.health.on_held(w.stream.resets[-1][1], w.stream.command)
    busy, text = w.session.deactivate()
    assert busy == '' and text.startswith('inactive: holding ') and not w.session.active
    assert w.refused(LOW, HIGH, 0.3).startswith('inactive: ')


def test_a_stale_measured_state_does_not_activate():
    w = inactive()
    w.measure(Q0, age_s=10.0)
    busy, _ = w.session.activate()
    assert 'is stamped 10 s ago' in busy and not w.session.active
    assert w.stream.resets == []
