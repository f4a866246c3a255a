# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Queued motions on a fake clock: FIFO up to max_queued_motions, no stamp twice at a seam."""
import pytest
from stream_fakes import (assert_grid, generation_plan, hold, LIMIT, PERIOD, plan,
                          queued_scheduler, T0, tags)

from primary_controller.core.errors import PlanRejected
from primary_controller.control.stream import busy_message, queue_refusal
from primary_controller.stamps import format_ns


def test_three_plans_back_to_back_keep_every_stamp_once_across_the_seams():
    """
    A (start now), B at A's end stamp, C 2.5 periods after B's end: all three queued at once.

    The seam rule: B's first sample replaces A's last one (the same state), so the grid runs
    on without a hole or a repeat; after B its goal is held on the grid (B's hold) until C's
    start, which goes out at its own stamp between two ticks. A's hold is never published and
    never reported; B's and C's are. Each plan is released once, in order, and the status
    says the end of the last one and three motions until they are done.
    """
    s, world = queued_scheduler(60)
    plans = [generation_plan(2, 10, 1), generation_plan(3, 10, 2), generation_plan(4, 10, 3)]
    starts, status = [], []

    def offer_three():
        starts.append(s.offer(plans[0], 0, 2 * PERIOD))
        starts.append(s.offer(plans[1], s.end_ns(plans[0]), 0))
        starts.append(s.offer(plans[2], s.end_ns(plans[1]) + 2 * PERIOD + PERIOD // 2, 0))
        status.append((s.status.active_end_ns(), s.status.queued_motions()))
    world.actions[5] = offer_three
    s.run(world.wait_until)
    a, b, c = starts
    end_a, end_b, end_c = (start + 9 * PERIOD for start in starts)
    assert b == end_a and status == [(end_c, 3)]
    stamps = [stamp for _, _, stamp in world.samples]
    assert stamps == sorted(set(stamps))                       # each stamp once, in order
    out = {tag: [(k, stamp) for t, k, stamp in world.samples if t == tag] for tag in (2, 3, 4)}
    assert out[2] == [(k, a + k * PERIOD) for k in range(9)]   # A's last sample: replaced
    assert out[3] == [(k, b + k * PERIOD) for k in range(10)]  # B's first at A's end stamp
    assert out[4] == [(k, c + k * PERIOD) for k in range(10)]
    first_a = tags(world).index(2)
    assert_grid(world.samples[:tags(world).index(4)])          # no hole: hold, A, B, B's hold
    between = world.samples[tags(world).index(3) + 10:tags(world).index(4)]
    assert between == [(103, 0, end_b + PERIOD), (103, 0, end_b + 2 * PERIOD)]
    assert 102 not in tags(world) and set(tags(world)[:first_a]) == {1}
    assert set(tags(world)[tags(world).index(4) + 10:]) == {104}
    assert world.holds == [(0, T0), (2, end_b + PERIOD), (3, end_c + PERIOD)]
    assert world.released == plans
    assert (s.status.active_end_ns(), s.status.queued_motions()) == (0, 0)


def test_a_plan_beyond_max_queued_motions_is_refused_naming_the_bound():
    """
    Bound 3, the running motion included: A running, B and C queued, D refused.

    Once A is over (two motions left), the same D is queued.
    """
    s, world = queued_scheduler(60)
    s.max_queued_motions = 3
    a, b, c, d = (plan(tag, 10) for tag in (2, 3, 4, 5))
    errors = []

    def offer_three():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a), 0)
        s.offer(c, s.end_ns(b), 0)

    def offer_d():
        try:
            s.offer(d, s.end_ns(c), 0)
        except PlanRejected as exc:
            errors.append((s.status.queued_motions(), str(exc)))
    world.actions[2] = offer_three
    world.actions[5] = offer_d              # A running (its 3rd sample out), B and C queued
    world.actions[14] = offer_d             # A done, B's 3rd sample out, C queued
    s.run(world.wait_until)
    ((motions, reason),) = errors
    assert motions == 3
    assert reason == ('too many motions: 3 queued or running, the most max_queued_motions (3) '
                      f'allows; the last ends at {format_ns(s.end_ns(c))} s (ROS time)')
    assert tags(world).count(5) == 10 and s.end_ns(d) == s.end_ns(c) + 9 * PERIOD


def test_an_overlapping_plan_or_a_start_now_is_busy_until_the_last_end():
    """
    With A running and B queued, a start 1 ns before B's end, or "start now": busy until B's end.

    Neither is queued, and the queue runs as it was.
    """
    s, world = queued_scheduler(40)
    a, b = plan(2, 10), plan(3, 10)
    errors = []

    def refused(requested_start):
        with pytest.raises(PlanRejected) as exc:
            s.offer(plan(9, 5), requested_start, 0)
        errors.append(str(exc.value))

    def offers():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a) + 3 * PERIOD, 0)
        refused(s.end_ns(b) - 1)
        refused(0)
        refused(s.end_ns(a))       # the end of A, not of the last one queued
    world.actions[2] = offers
    world.actions[6] = lambda: refused(0)
    s.run(world.wait_until)
    expected = (f'busy with another trajectory until {format_ns(s.end_ns(b))} s (ROS time, its '
                'last sample); a motion that starts at or after it is queued')
    assert errors == [expected] * 4
    assert 9 not in tags(world) and tags(world).count(2) == 10 and tags(world).count(3) == 10
    assert s.status.queued_motions() == 0


def test_a_stall_over_two_seams_skips_through_the_queue_in_one_skip():
    """
    A, B at A's end, C 5 periods after B's end; a stall from A's 4th sample into C.

    One skip: what a run without the stall would have published is what was published plus one
    contiguous block of skipped stamps (A's rest, all of B, B's hold), counted once; A and B are
    released, C runs on its grid to its end, then C's hold; B's hold was never out, so never
    reported.
    """
    s, world = queued_scheduler(60, max_late_periods=LIMIT)
    a, b, c = (generation_plan(tag, 20, tag) for tag in (2, 3, 4))
    started = []

    def offers():
        started.append(s.offer(a, 0, PERIOD))
        started.append(s.offer(b, s.end_ns(a), 0))
        started.append(s.offer(c, s.end_ns(b) + 5 * PERIOD, 0))
    world.actions[2] = offers
    world.stalls[7] = 48 * PERIOD             # 7 samples out: the hold's 3, A's 4
    s.run(world.wait_until)
    t_a, t_b, t_c = started
    grid_a = [t_a + k * PERIOD for k in range(19)]            # A's last: B's first
    grid_b = [t_b + k * PERIOD for k in range(20)]
    grid_hold = [s.end_ns(b) + k * PERIOD for k in range(1, 5)]
    grid_c = [t_c + k * PERIOD for k in range(20)]
    expected = grid_a + grid_b + grid_hold + grid_c
    published = [stamp for tag, _, stamp in world.samples if tag in (2, 3, 4, 103)]
    ((samples, late, first, last),) = world.skips
    i, j = expected.index(first), expected.index(last)
    assert published == expected[:i] + expected[j + 1:]
    assert samples == j - i + 1 and first in grid_a and last in grid_c
    assert 3 not in tags(world) and 103 not in tags(world)
    assert [k for tag, k, _ in world.samples if tag == 4][-1] == 19
    assert world.released == [a, b, c]
    assert [g for g, _ in world.holds] == [0, 4]


def test_queue_refusal_is_the_rule_the_controller_can_check_from_the_status():
    """Idle (end 0): nothing refused; else busy before the end, the bound at the end or after."""
    end = T0 + 5 * PERIOD
    assert queue_refusal(0, 0, 0, 1) == '' and queue_refusal(T0, 0, 0, 1) == ''
    assert queue_refusal(0, end, 1, 16).startswith(busy_message(end))
    assert queue_refusal(end - 1, end, 1, 16).startswith(busy_message(end))
    assert queue_refusal(end, end, 15, 16) == '' and queue_refusal(end + 1, end, 15, 16) == ''
    assert queue_refusal(end, end, 16, 16).startswith('too many motions: 16 queued or running')


def test_only_the_last_queued_plan_can_be_withdrawn():
    """
    A running, B and C queued: C can be withdrawn, B (C planned from its end) cannot.

    Then B is the last, and can be; A, started, cannot. The status follows each withdrawal.
    """
    s, world = queued_scheduler(50)
    a, b, c = plan(2, 10), plan(3, 10), plan(4, 10)
    answers = []

    def offers():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a), 0)
        s.offer(c, s.end_ns(b), 0)

    def withdraw(*plans):
        for p in plans:
            answers.append((s.withdraw(p), s.status.active_end_ns(), s.status.queued_motions()))
    world.actions[2] = offers
    world.actions[5] = lambda: withdraw(b, c, b, a)
    s.run(world.wait_until)
    end_a, end_b, end_c = s.end_ns(a), s.end_ns(b), s.end_ns(c)
    assert answers == [(False, end_c, 3), (True, end_b, 2), (True, end_a, 1), (False, end_a, 1)]
    assert 3 not in tags(world) and 4 not in tags(world)
    assert tags(world).count(2) == 10 and world.released == [c, b, a]
    assert_grid(world.samples)


def test_a_reset_is_refused_while_a_plan_is_queued_behind_the_running_one():
    s, world = queued_scheduler(40)
    a, b = plan(2, 5), plan(3, 5)
    refusals = []

    def offers():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a) + 10 * PERIOD, 0)
    world.actions[2] = offers
    world.actions[10] = lambda: refusals.append(s.reset(hold(7)))     # in A's hold, B queued
    s.run(world.wait_until)
    assert refusals == [busy_message(s.end_ns(b))] and 7 not in tags(world)
