# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's decisions (`control.session.ControllerSession`) on a fake clock and stream.

No ROS, no processes, no real time: the paper arm's real model and planner, a fake stream link
(the `StreamLink` methods the session uses: status, offer, reset), fake rows and a fake clock
whose sleep moves it. Each rule the node tests meet through DDS is held here: busy and the queue
bound and seam, the stall grace, the start state (what the stream holds, the measured state,
start_tolerance, its stamp and age, also when a motion is queued), the held-state divergence
WARN, a payload change rebuilding the model, reset, the counters and the texts.
"""
import numpy as np
import pytest

from primary_controller.control import session as session_module
from primary_controller.control.controller_config import config_from_file, default_parameters
from primary_controller.control.measured_state import MeasuredState
from primary_controller.control.parameters import ConfigError
from primary_controller.control.plan_request import LineRequest
from primary_controller.control.session import (BIG_PLAN, ControllerSession, STALL_GRACE_S,
                                                trajectory_samples)
from primary_controller.core.errors import PlanRejected
from primary_controller.core.payload import with_payload
from primary_controller.core.planner import holding_torque, plan_line, tip_pose
from primary_controller.stamps import format_ns

CONFIG = config_from_file()            # the paper arm, q0 = (0, pi/2): tip at (0.5, 0.3)
Q0 = CONFIG.initial_positions
LOW, HIGH = (0.5, 0.3, 0.0), (0.5, 0.5, 0.0)
T0_NS = 1_700_000_000_000_000_000      # the fake ROS time at the start, ns
TOPIC = '/measured/js'


class FakeClock:
    """ROS time (ns) and monotonic time (s) that move only when slept on or told to."""

    def __init__(self):
        self.t = 0.0

    def ns(self):
        return T0_NS + int(round(self.t * 1e9))

    def monotonic(self):
        return self.t

    def sleep(self, seconds):
        self.t += seconds


class FakeStatus:
    """The two figures of `StreamStatus` the rules read: the last motion's end, how many."""

    def __init__(self):
        self.end_ns, self.motions = 0, 0

    def active_end_ns(self):
        return self.end_ns

    def queued_motions(self):
        return self.motions

    def snapshot(self):
        return {'published': 7, 'late_max_us': 1.5}


class FakeStream:
    """A stream link that takes every plan and reset, recording them (or refuses: `refuse`)."""

    def __init__(self, clock):
        self.clock, self.status = clock, FakeStatus()
        self.offers, self.resets, self.command, self.refuse = [], [], 0, ''

    def offer(self, rows, requested_start, lead_ns, hold, q_end):
        if self.refuse:
            raise PlanRejected(self.refuse)
        self.command += 1
        t_start = requested_start or self.clock.ns() + lead_ns
        self.offers.append(dict(rows=rows, requested_start=requested_start, lead_ns=lead_ns,
                                hold=hold, q_end=np.array(q_end), t_start=t_start))
        self.status.end_ns = t_start + (len(rows[0]) - 1) * 1_000_000
        self.status.motions += 1
        return t_start, self.command

    def reset(self, hold, q, enable_effort=False, disable_effort=False):
        if self.refuse:
            return self.refuse, None
        self.command += 1
        self.resets.append((hold, np.array(q)))
        self.enabled = getattr(self, 'enabled', []) + [enable_effort]
        return '', self.command

    def finish(self, health):
        """End the motions: the stream reports the hold of the last one, nothing is queued."""
        health.on_held(self.offers[-1]['q_end'], self.command)
        self.status.end_ns, self.status.motions = 0, 0


class FakeRows:
    """Rows of one model: one 'topic', each sample its q as bytes; the hold its q and G(q)."""

    def __init__(self, model):
        self.model = model

    def offsets_ns(self, count):
        return np.arange(count, dtype=np.int64) * 1_000_000

    def plan_rows(self, plan, rel, shared=True, cancelled=None):
        return [plan.q.copy(), plan.terms.Q.copy()]

    def hold_rows(self, q, G=None):
        self.given_G = G
        if G is None:
            G = holding_torque(self.model, np.asarray(q, dtype=float))
        return [np.asarray(q, dtype=float).tobytes(), np.asarray(G, dtype=float).tobytes()]

    def bytes_per_sample(self):
        return 100


class FakeLog:
    def __init__(self):
        self.infos, self.warnings = [], []

    def info(self, text):
        self.infos.append(text)

    def warning(self, text):
        self.warnings.append(text)


class World:
    """A session with its fakes; params: the controller's parameter values, changeable."""

    def __init__(self, measured=False, replaces_trajectories=False, **params):
        self.clock = FakeClock()
        self.stream = FakeStream(self.clock)
        self.log = FakeLog()
        self.params = dict(default_parameters(), **params)
        self.stalls = []           # stall reasons the next stall_reason() calls return
        self.models = []
        self.measured = (MeasuredState(TOPIC, CONFIG.model.joint_names, self.clock.monotonic)
                         if measured else None)
        self.session = ControllerSession(
            CONFIG, self.params.__getitem__, FakeRows, self.clock.ns, self.log,
            stream=self.stream, measured=self.measured, on_model=self.models.append,
            stall_reason=lambda: self.stalls.pop(0) if self.stalls else '',
            replaces_trajectories=replaces_trajectories, monotonic=self.clock.monotonic,
            sleep=self.clock.sleep, perf_counter=self.clock.monotonic)
        self.session.hold_wait_s = 0.0
        # As after the node held its first measured state (activation: test_activation.py).
        self.session.active = True

    def line(self, start, goal, duration, start_ns=0):
        return LineRequest(np.array(start, dtype=float), np.array(goal, dtype=float), duration,
                           start_ns, None, None)

    def plan(self, start, goal, duration=0.3, start_ns=0, execute=True):
        return self.session.plan(self.line(start, goal, duration, start_ns), execute)

    def refused(self, *args, **kwargs):
        with pytest.raises(PlanRejected) as info:
            self.plan(*args, **kwargs)
        return str(info.value)

    def measure(self, q, age_s=0.0, names=('joint1', 'joint2'), stamp_ns=None):
        """Publish the robot's state now, stamped age_s ago (or stamp_ns)."""
        positions = [float(v) for v in q]
        stamp = self.clock.ns() - int(age_s * 1e9) if stamp_ns is None else stamp_ns
        self.measured.take(list(names), positions, stamp)


def tip(q):
    return tuple(tip_pose(CONFIG.model, q)[0])


# ------------------------------------------------------------------ accepted plans
def test_an_idle_plan_starts_from_the_stream_and_hands_over_its_goal_as_the_next_hold():
    w = World()
    outcome = w.plan(LOW, HIGH, 0.3)
    (offer,) = w.stream.offers
    plan = outcome.motion.plan
    assert len(plan.t) == 301 and offer['requested_start'] == 0
    assert offer['lead_ns'] == int(w.params['start_delay'] * 1e9)
    assert outcome.t_start == offer['t_start'] and outcome.command == 1
    np.testing.assert_array_equal(offer['q_end'], plan.q[-1])
    assert offer['hold'] == FakeRows(CONFIG.model).hold_rows(plan.q[-1])
    # The hold's torque is the plan's own G(q_end) (core.planner.plan_motion), not computed again.
    np.testing.assert_array_equal(w.session.rows.given_G, outcome.motion.holding_torque)
    np.testing.assert_array_equal(outcome.stamps, offer['t_start'] + np.arange(301) * 10 ** 6)
    # The held state and the command whose hold the stream will report.
    np.testing.assert_array_equal(w.session.held_q, plan.q[-1])
    assert w.session.expected_generation == 1 and w.session.counts['accepted'] == 1
    np.testing.assert_allclose(tip(plan.q[-1]), HIGH, atol=1e-9)


def test_a_check_plans_the_same_and_leaves_the_stream_and_the_held_state_alone():
    w = World()
    checked = w.plan(LOW, HIGH, 0.3, execute=False)
    assert w.stream.offers == [] and w.session.counts == {'accepted': 0, 'rejected': 0}
    np.testing.assert_array_equal(w.session.held_q, Q0)
    assert checked.command == 0 and checked.t_start == w.clock.ns()
    accepted = w.plan(LOW, HIGH, 0.3)
    np.testing.assert_array_equal(checked.motion.plan.terms.Q, accepted.motion.plan.terms.Q)
    later = w.clock.ns() + 10 ** 9      # a scheduled check keeps its start stamp
    assert w.plan(HIGH, LOW, 0.3, start_ns=later, execute=False).t_start == later


def test_the_planner_settings_are_the_run_time_parameters():
    w = World(start_tolerance=0.02, max_duration=5.0, singularity_threshold=0.01,
              max_plan_memory_mb=3.0)
    s = w.session.settings()
    assert (s.rate_hz, s.start_tolerance, s.max_duration, s.singularity_threshold) == \
        (1000.0, 0.02, 5.0, 0.01)
    assert s.max_memory_bytes == 3 * 2 ** 20
    assert s.extra_bytes_per_sample == 88 * 2 + 100 + session_module.RESPONSE_BYTES_PER_POSE
    w.params['max_duration'] = 0.2
    assert 'exceeds max_duration 0.2 s' in w.refused(LOW, HIGH, 0.3)


# ------------------------------------------------------------------ busy, the queue
def test_busy_start_now_and_overlap_are_refused_a_start_at_the_end_stamp_is_queued():
    w = World(max_queued_motions=2)
    first = w.plan(LOW, HIGH, 0.3)
    end = w.stream.status.end_ns
    busy = (f'busy with another trajectory until {format_ns(end)} s (ROS time, its last '
            'sample); a motion that starts at or after it is queued')
    assert w.refused(HIGH, LOW, 0.3) == busy
    assert w.refused(HIGH, LOW, 0.3, start_ns=end - 1) == busy
    # At the end stamp: queued, from the goal of the motion before it (the seam).
    second = w.plan(HIGH, LOW, 0.3, start_ns=end)
    assert second.t_start == end and w.stream.offers[1]['requested_start'] == end
    np.testing.assert_allclose(second.motion.plan.q[0], first.motion.plan.q[-1], atol=0)
    # The bound: max_queued_motions accepted and not finished.
    end = w.stream.status.end_ns
    reason = w.refused(LOW, HIGH, 0.3, start_ns=end)
    assert reason.startswith('too many motions: 2 queued or running, the most '
                             'max_queued_motions (2) allows; the last ends at '
                             f'{format_ns(end)} s'), reason
    assert w.session.counts['accepted'] == 2


def test_motions_are_not_queued_for_a_joint_trajectory_controller():
    w = World(replaces_trajectories=True)
    w.plan(LOW, HIGH, 0.3)
    end = w.stream.status.end_ns
    reason = w.refused(HIGH, LOW, 0.3, start_ns=end)
    assert reason == (f'busy with another trajectory until {format_ns(end)} s (ROS time, its '
                      'last sample); motions are not queued with joint_trajectory_topic set '
                      '(joint_trajectory_controller replaces the trajectory it runs with each '
                      'new one)')


def test_a_queued_start_off_the_previous_goal_says_which_position_is_which():
    w = World()
    w.plan(LOW, HIGH, 0.3)
    reason = w.refused(LOW, HIGH, 0.3, start_ns=w.stream.status.end_ns)
    assert reason.startswith('start (0.5, 0.3, 0) m is not the goal of the motion it is '
                             'queued behind (0.5, 0.5, 0) m (distance 0.2 m > start_tolerance '
                             '0.001 m)'), reason
    w.stream.finish(w.session.health)        # idle again: the current position it is
    assert w.refused(LOW, HIGH, 0.3).startswith(
        'start (0.5, 0.3, 0) m is not the current end-effector position (0.5, 0.5, 0) m')


def test_a_stalled_stream_gets_its_grace_then_the_request_is_refused():
    w = World()
    w.stalls = ['stream stalled for 120 ms'] * 5       # a hiccup: ticks again after 50 ms
    w.plan(LOW, HIGH, 0.3)
    assert w.clock.t == pytest.approx(0.05)
    w.stream.finish(w.session.health)
    w.stalls = ['stream stalled for 600 ms'] * 1000     # a real stall
    before = w.clock.t
    assert w.refused(HIGH, LOW, 0.3) == 'stream stalled for 600 ms'
    assert w.clock.t - before == pytest.approx(STALL_GRACE_S, abs=0.011)
    assert len(w.stream.offers) == 1


def test_a_stopping_node_does_not_wait_out_the_grace():
    w = World()
    w.session.cancelled = lambda: True
    w.stalls = ['stream stalled'] * 100
    assert w.refused(LOW, HIGH, 0.3) == 'stream stalled' and w.clock.t == 0.0


# ------------------------------------------------------------------ what the stream holds
def test_the_stream_holds_something_else_the_plan_starts_there_with_a_warn():
    w = World()
    wrong = np.array([0.3, 1.2])
    w.session.held_q = wrong.copy()
    reason = w.refused(tip(wrong), HIGH, 0.3)
    assert 'is not the current end-effector position (0.5, 0.3, 0) m' in reason
    assert w.log.warnings == ['the stream holds q = (0, 1.5708), the controller believed '
                              '(0.3, 1.2): planning from what the stream holds']
    w.session.held_q = wrong.copy()
    outcome = w.plan(LOW, (0.5, 0.31, 0.0), 0.3)
    np.testing.assert_allclose(outcome.motion.plan.q[0], Q0, atol=0)
    assert len(w.log.warnings) == 2


def test_an_idle_plan_waits_for_the_streams_report_of_the_last_command():
    w = World()
    w.plan(LOW, HIGH, 0.3)
    w.stream.status.end_ns = 0          # over, but the stream has not said what it holds
    reason = w.refused(HIGH, LOW, 0.3)
    assert reason == ('the stream has not reported what it holds since the last command '
                      '(command 1, reported 0): try again')
    w.stream.finish(w.session.health)
    assert w.plan(HIGH, LOW, 0.3).command == 2 and w.log.warnings == []


# ------------------------------------------------------------------ the measured state
def test_no_measured_state_then_one_off_the_hold_is_refused_with_the_distance():
    w = World(measured=True)
    assert w.refused(LOW, HIGH, 0.3) == (f'no measured state on {TOPIC} yet '
                                         '(measured_joint_states_topic)')
    w.measure(Q0 + [0.01, 0.0])
    reason = w.refused(LOW, HIGH, 0.3)
    assert reason.startswith('the robot is not where the stream holds it: tip '), reason
    assert 'joints up to 0.01 rad (m)' in reason and 'start_tolerance 0.001' in reason
    assert 'call ~/reset' in reason
    w.params['start_tolerance'] = 0.02              # within it: the plan starts at the robot
    measured = Q0 + [0.01, 0.0]
    outcome = w.plan(tip(measured), HIGH, 0.3)
    np.testing.assert_array_equal(outcome.motion.plan.q[0], measured)


def test_a_measured_state_in_another_order_with_other_joints_is_matched_by_name():
    w = World(measured=True)
    w.measured.take(['gripper', 'joint2', 'joint1'], [0.04, Q0[1], Q0[0]], w.clock.ns())
    np.testing.assert_array_equal(w.plan(LOW, HIGH, 0.3).motion.plan.q[0], Q0)


@pytest.mark.parametrize('stamp, says', [
    (lambda now: 0, 'has header.stamp 0 (unset)'),
    (lambda now: now - 10 * 10 ** 9, 'is stamped 10 s ago'),
    (lambda now: now + 100 * 10 ** 9, 'is stamped 100 s in the future'),
    (lambda now: now + 150 * 10 ** 6, 'is stamped 0.15 s in the future'),
    (lambda now: now - 610 * 10 ** 6, 'is stamped 0.61 s ago'),
])
def test_a_measured_stamp_too_old_zero_or_ahead_of_the_clock_is_refused(stamp, says):
    """measured_state_max_age_s 0.5 s, measured_stamp_tolerance_s 0.1 s (the defaults)."""
    w = World(measured=True)
    w.measure(Q0, stamp_ns=stamp(w.clock.ns()))
    reason = w.refused(LOW, HIGH, 0.3)
    assert says in reason and 'measured_stamp_tolerance_s 0.1 s' in reason, reason
    assert w.stream.offers == []


@pytest.mark.parametrize('offset_s', [0.09, -0.59, 0.0])
def test_a_measured_stamp_within_the_clock_offset_tolerance_is_taken(offset_s):
    w = World(measured=True)
    w.measure(Q0, stamp_ns=w.clock.ns() + int(offset_s * 1e9))
    assert w.plan(LOW, HIGH, 0.3).command == 1


def test_a_measured_state_that_stopped_coming_is_too_old_by_its_arrival():
    w = World(measured=True)
    w.measure(Q0)
    w.clock.sleep(0.6)
    reason = w.refused(LOW, HIGH, 0.3)
    assert reason == (f'the measured state on {TOPIC} is 0.6 s old (measured_state_max_age_s '
                      '0.5 s)')


def test_a_dropped_measured_state_says_why_it_was_dropped():
    """Names and positions of different lengths: the refusal says so, not only an age."""
    w = World(measured=True)
    w.measure(Q0)
    w.clock.sleep(5.93)
    w.measured.take(['joint1', 'joint2', 'gripper'], [0.0, 1.5], w.clock.ns())
    reason = w.refused(LOW, HIGH, 0.3)
    assert reason == (f'the measured state on {TOPIC} is 5.93 s old (measured_state_max_age_s '
                      '0.5 s); its last message was dropped: 3 names and 2 positions (each '
                      'name needs its position)'), reason
    fresh = World(measured=True)
    fresh.measured.take(['joint2'], [1.5], fresh.clock.ns())
    assert fresh.refused(LOW, HIGH, 0.3) == (f'no usable measured state on {TOPIC}: its last '
                                             'message was dropped: it lacks the chain joints '
                                             'joint1 (matched by name)')


def test_each_queued_motion_needs_a_fresh_measured_state_too():
    w = World(measured=True)
    w.measure(Q0)
    w.plan(LOW, HIGH, 0.3)
    end = w.stream.status.end_ns
    w.clock.sleep(3.1)                    # the publisher stopped
    reason = w.refused(HIGH, LOW, 0.3, start_ns=end + 4 * 10 ** 9)
    assert reason == (f'the measured state on {TOPIC} is 3.1 s old (measured_state_max_age_s '
                      '0.5 s)')
    w.measure(Q0 + [0.3, 0.0])            # fresh again: the queued motion starts at the goal
    queued = w.plan(HIGH, LOW, 0.3, start_ns=end + 4 * 10 ** 9)
    np.testing.assert_array_equal(queued.motion.plan.q[0], w.stream.offers[0]['q_end'])


# ------------------------------------------------------------------ the payload
def test_a_payload_change_rebuilds_the_model_and_its_rows_at_the_next_request():
    w = World()
    rows = w.session.rows
    w.plan(LOW, HIGH, 0.3)
    assert w.session.rows is rows and w.models == []        # unchanged: no rebuild
    w.stream.finish(w.session.health)
    w.params['payload.mass'] = 1.0
    w.params['payload.center_of_mass'] = [0.0, 0.0, 0.1]
    outcome = w.plan(HIGH, LOW, 0.3)
    (model,) = w.models
    assert w.session.model is model and w.session.rows is not rows
    assert w.session.rows.model is model and model.payload.mass == 1.0
    assert w.log.infos == ['payload 1 kg at [0.0, 0.0, 0.1] m in payload (inertia [0.0, 0.0, '
                           '0.0, 0.0, 0.0, 0.0] kg m^2): the model from this request on']
    reference = with_payload(CONFIG.model, 1.0, [0.0, 0.0, 0.1])
    ref = plan_line(reference, outcome.motion.plan.q[0], HIGH, LOW, 0.3)
    np.testing.assert_allclose(outcome.motion.plan.terms.Q, ref.terms.Q, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(outcome.motion.holding_torque,
                               holding_torque(reference, ref.q[-1]), atol=1e-12)


def test_a_bad_payload_at_start_up_is_a_config_error_naming_it():
    with pytest.raises(ConfigError, match=r'^parameter payload.mass: expected a finite number'):
        World(**{'payload.mass': -1.0})


# ------------------------------------------------------------------ reset
def test_reset_holds_initial_positions_when_idle_only():
    w = World()
    w.plan(LOW, HIGH, 0.3)
    busy, message = w.session.reset()
    assert busy and message.startswith('busy with another trajectory until ')
    assert w.stream.resets == []
    w.stream.finish(w.session.health)
    busy, message = w.session.reset()
    assert (busy, message) == ('', f'holding initial_positions {Q0.tolist()}')
    (hold, q), = w.stream.resets
    np.testing.assert_array_equal(q, Q0)
    assert hold == FakeRows(CONFIG.model).hold_rows(Q0)
    assert w.session.expected_generation == 2
    np.testing.assert_array_equal(w.session.held_q, Q0)


def test_reset_holds_the_measured_state_and_says_why_not_when_it_cannot():
    w = World(measured=True)
    assert w.session.reset()[1] == f'no measured state on {TOPIC} yet ' \
                                   '(measured_joint_states_topic)'
    measured = Q0 + [0.01, 0.0]
    w.measure(measured)
    assert w.session.reset() == ('', f'holding the state measured on {TOPIC} '
                                     f'{measured.tolist()}')
    np.testing.assert_array_equal(w.session.held_q, measured)
    w.stream.refuse = 'no stream: gone'
    assert w.session.reset() == ('no stream: gone', 'no stream: gone')
    np.testing.assert_array_equal(w.session.held_q, measured)
    w.params['payload.mass'] = -2.0
    busy, _ = w.session.reset()
    assert busy == 'payload.mass: expected a finite number >= 0 (kg), got -2.0'


# ------------------------------------------------------------------ counters and texts
def test_the_status_counts_accepted_and_rejected_and_says_moving_or_holding():
    w = World()
    message, values = w.session.status()
    assert message == 'idle, holding 0, 1.5708'
    assert dict(values) == {'published': '7', 'late_max_us': '1.5', 'accepted': '0',
                            'rejected': '0', 'rate_hz': '1000', 'active': 'true'}
    w.plan(LOW, HIGH, 0.3)
    w.stream.refuse = 'the stream refused it'
    end = w.stream.status.end_ns
    with pytest.raises(PlanRejected, match='the stream refused it'):
        w.plan(HIGH, LOW, 0.3, start_ns=end)
    w.session.rejected()
    message, values = w.session.status()
    assert message == f'moving until {format_ns(end)} s'
    assert (dict(values)['accepted'], dict(values)['rejected']) == ('1', '1')


def test_refusal_reasons_of_any_failure():
    s = World().session
    assert s.refusal(PlanRejected('no')) == 'no'
    assert s.refusal(MemoryError()).startswith('out of memory while planning: lower '
                                               'max_plan_memory_mb')
    assert s.refusal(KeyError('x' * 500)).startswith('internal error: KeyError: ')
    assert len(s.refusal(KeyError('x' * 500))) < 300


def test_a_long_request_hands_its_memory_back_at_the_next_status(monkeypatch):
    released = []
    monkeypatch.setattr(session_module, 'release_memory', lambda: released.append(1))
    w = World()
    w.session.begin()
    w.session.request_samples = BIG_PLAN
    w.session.end()
    w.session.begin()                      # a short one after it does not undo it
    w.session.end()
    w.session.status()
    w.session.status()
    assert released == [1]


def test_the_log_lines_of_an_accepted_and_a_checked_plan():
    w = World()
    accepted = w.plan(LOW, HIGH, 0.3)
    text = w.session.outcome_text(accepted)
    assert text.startswith(f'accepted: 301 samples at 1000 Hz, 0.3 s from t_start = '
                           f'{format_ns(accepted.t_start)} s (ROS time); peak |Q| = joint1 ')
    assert "; peak |q'| = joint1 " in text and "; peak |Q q'| (W) = joint1 " in text
    assert '; orientation ignored: a 2-joint chain tracks the position only' in text
    assert 'planned in 0.0 ms, handed over in 0.0 ms, answered after 0.0 ms' in text
    w.stream.finish(w.session.health)
    checked = w.plan(HIGH, LOW, 0.3, execute=False)
    text = w.session.outcome_text(checked)
    assert text.startswith('check passed: 301 samples, 0.3 s; peak |Q| = ')
    assert w.session.check_summary(checked) == 'check passed: 301 samples, 0.3 s'
    values = dict(w.session.sizing_values(checked))
    assert float(values['joint1.peak_torque']) == pytest.approx(
        float(np.max(np.abs(checked.motion.plan.terms.Q[:, 0]))), rel=1e-5)
    assert len(values) == 2 * 6


def test_the_start_report_says_the_chain_and_the_stream():
    warnings, infos = World().session.start_report(1234, 'normal scheduling')
    assert warnings == []
    assert infos[-1].startswith("paper_2dof: 2 joints ['joint1', 'joint2'], base_link -> ")
    assert infos[-1].endswith('end effector at (0.5, 0.3, 0) m; stream process pid 1234 '
                              '(normal scheduling)')


def test_the_warm_up_plans_a_zero_length_line_at_initial_positions():
    outcome = World().session.warm_up()
    assert len(outcome.motion.plan.t) == 11 and outcome.t_start == 0
    np.testing.assert_allclose(outcome.motion.plan.q, np.tile(Q0, (11, 1)), atol=1e-12)


@pytest.mark.parametrize('count, stride, keep', [(5, 1, [0, 1, 2, 3, 4]), (5, 2, [0, 2, 4]),
                                                 (6, 2, [0, 2, 4, 5]), (2, 10, [0, 1])])
def test_a_trajectory_keeps_every_stride_th_sample_and_the_last(count, stride, keep):
    assert trajectory_samples(count, stride).tolist() == keep
