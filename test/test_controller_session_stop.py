# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The session's stop (`ControllerSession.stop`, `control.stop`) on the fake clock and stream.

The cut goes to the first sample not out STOP_LEAD_S from now, on the motion's own grid; the
stop's first sample is that sample's state and torque, its last at rest (q' = q'' = 0, Q = G);
the queued motions are withdrawn (the stream says how many); the next plan starts at rest;
idle, the queue is withdrawn and the held state is what the stream holds.
"""
import numpy as np
import pytest
from test_controller_session import CONFIG, HIGH, LOW, tip, World

from primary_controller.control.session import STOP_LEAD_S
from primary_controller.core.errors import PlanRejected
from primary_controller.core.planner import holding_torque

PERIOD_NS = 1_000_000


class Cuts:
    """The stream link's cut, recorded; refusals given in turn (then taken)."""

    def __init__(self, stream, refusals=(), withdrawn=0):
        self.stream, self.calls, self.refusals = stream, [], list(refusals)
        self.withdrawn = withdrawn
        stream.cut = self.cut

    def cut(self, rows, at_ns, target_start, hold, q_rest, timeout_s):
        self.calls.append(dict(rows=rows, at_ns=at_ns, target_start=target_start, hold=hold,
                               q_rest=np.array(q_rest)))
        if self.refusals:
            raise PlanRejected(self.refusals.pop(0))
        self.stream.command += 1
        if rows is None:
            self.stream.status.end_ns, self.stream.status.motions = 0, 0
            return 0, self.withdrawn, self.stream.command
        self.stream.status.end_ns = at_ns + (len(rows[0]) - 1) * PERIOD_NS
        self.stream.status.motions = 1
        return at_ns, self.withdrawn, self.stream.command


def running(w, duration=1.0, into_s=0.4):
    """Accept the paper line over duration s, and let into_s of it pass; return its Outcome."""
    outcome = w.plan(LOW, HIGH, duration)
    w.clock.sleep((outcome.t_start - w.clock.ns()) * 1e-9 + into_s)
    return outcome


def test_a_stop_cuts_the_motion_at_its_next_sample_and_comes_to_rest_within_stop_time():
    w = World(stop_time=0.3)
    outcome = running(w)
    cuts = Cuts(w.stream, withdrawn=1)
    asked_ns = w.clock.ns()
    rest_ns, text = w.session.stop()
    (call,) = cuts.calls
    plan = outcome.motion.plan
    k = (call['at_ns'] - outcome.t_start) // PERIOD_NS
    assert call['target_start'] == outcome.t_start
    assert call['at_ns'] == outcome.t_start + k * PERIOD_NS
    assert 0 <= call['at_ns'] - asked_ns - STOP_LEAD_S[0] * 1e9 < PERIOD_NS
    q_rows, Q_rows = call['rows']
    np.testing.assert_array_equal(q_rows[0], plan.q[k])          # the seam: the same state
    np.testing.assert_allclose(Q_rows[0], plan.terms.Q[k], rtol=0, atol=1e-9)
    assert len(q_rows) == 301 and rest_ns == call['at_ns'] + 300 * PERIOD_NS
    G_rest = holding_torque(CONFIG.model, q_rows[-1])
    np.testing.assert_allclose(Q_rows[-1], G_rest, rtol=0, atol=1e-9)   # at rest: Q = G
    np.testing.assert_array_equal(call['q_rest'], q_rows[-1])
    # q'' is continuous at the seam: its torque step is no bigger than the stop's own steps.
    seam = np.abs(Q_rows[1] - Q_rows[0]).max()
    assert 0 < seam <= 1.05 * np.abs(np.diff(Q_rows[1:], axis=0)).max()
    np.testing.assert_array_equal(w.session.held_q, q_rows[-1])
    assert w.session.expected_generation == w.stream.command
    assert text.startswith('stopping from ') and '1 queued motion withdrawn' in text, text


def test_a_stop_hands_its_record_to_on_stop_the_cut_state_the_rest_and_the_withdrawn():
    """What the node publishes on ~/stops (`recording.stops.StopRecord`), idle too."""
    w = World(stop_time=0.3)
    records = []
    w.session.on_stop = records.append
    outcome = running(w)
    queued = w.plan(HIGH, LOW, 0.3, start_ns=outcome.stamps[-1])
    cuts = Cuts(w.stream, withdrawn=1)
    rest_ns, _ = w.session.stop()
    (call,), (rec,) = cuts.calls, records
    plan, k = outcome.motion.plan, (call['at_ns'] - outcome.t_start) // PERIOD_NS
    assert (rec.t_start_ns, rec.cut_ns, rec.rest_ns) == (outcome.t_start, call['at_ns'], rest_ns)
    assert (rec.duration, rec.stop_time, rec.rate_hz) == (0.3, 0.3, 1000.0)
    for got, want in zip((rec.q_cut, rec.dq_cut, rec.ddq_cut, rec.q_rest),
                         (plan.q[k], plan.dq[k], plan.ddq[k], call['q_rest'])):
        np.testing.assert_array_equal(got, want)
    assert rec.withdrawn == (queued.t_start,)
    w.clock.sleep(1.0)
    w.plan(tip(w.session.held_q), HIGH, 0.3, start_ns=w.clock.ns() + 5 * 10**9)  # idle, queued
    w.session.stop()
    assert not records[-1].cut and len(records[-1].withdrawn) == 1
    cuts.withdrawn = 0
    w.session.stop()                 # nothing cut, nothing withdrawn: nothing said
    assert len(records) == 2


def test_the_next_plan_after_a_stop_starts_at_the_rest_state():
    w = World()
    running(w)
    Cuts(w.stream)
    w.session.stop()
    rest = w.session.held_q.copy()
    outcome = w.plan(tip(rest), HIGH, 0.3, start_ns=w.stream.status.end_ns)
    np.testing.assert_array_equal(outcome.motion.plan.q[0], rest)


def test_a_stop_that_came_too_late_for_its_sample_is_sent_again_further_ahead():
    w = World()
    running(w)
    cuts = Cuts(w.stream, refusals=['too late: the sample at 1.0 s is out already'])
    w.session.stop()
    first, second = cuts.calls
    assert second['at_ns'] - first['at_ns'] >= (STOP_LEAD_S[1] - STOP_LEAD_S[0]) * 1e9 - 1


def test_a_stop_the_stream_refuses_otherwise_is_refused_with_its_reason():
    w = World()
    running(w)
    Cuts(w.stream, refusals=['no stream: the stream process (pid 7) did not answer in 2 s'])
    with pytest.raises(PlanRejected, match='stop refused: no stream: the stream process'):
        w.session.stop()


def test_idle_a_stop_is_already_at_rest_and_withdraws_the_queued_motions():
    w = World()
    before = (w.session.expected_generation, w.session.held_q.copy())
    w.plan(LOW, HIGH, 0.3, start_ns=w.clock.ns() + 5 * 10**9)    # queued, starts in 5 s
    cuts = Cuts(w.stream, withdrawn=1)
    rest_ns, text = w.session.stop()
    assert rest_ns == 0 and text == 'already at rest; 1 queued motion withdrawn'
    assert cuts.calls[0]['rows'] is None
    assert w.session.expected_generation == before[0]
    np.testing.assert_array_equal(w.session.held_q, before[1])
    cuts.withdrawn = 0
    assert w.session.stop()[1] == 'already at rest'


def test_a_stop_during_a_stop_lets_it_run_to_its_rest():
    """A second ~/stop (or Ctrl-C after one) answers with the first stop's rest, no new cut."""
    w = World(stop_time=0.3)
    running(w)
    cuts = Cuts(w.stream)
    rest_ns, _ = w.session.stop()
    w.clock.sleep(0.1)                           # into the deceleration
    again_ns, text = w.session.stop()
    assert len(cuts.calls) == 1, cuts.calls      # the stream got one cut only
    assert again_ns == rest_ns and text.startswith('already stopping: at rest at '), text
