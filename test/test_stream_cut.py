# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stop's cut on a fake clock (`StreamScheduler.cut`): a motion ends where its stop begins.

The stop's first sample takes the place of the cut motion's sample at the cut stamp (the seam
rule: the same state), so the grid runs on without a hole or a repeat; every plan queued
behind the cut one is withdrawn (released) and never runs; a stamp already out is refused.
"""
import pytest
from stream_fakes import (assert_grid, generation_plan, PERIOD, queued_scheduler, T0, tags)

from primary_controller.core.errors import PlanRejected


def test_a_running_motion_is_cut_at_the_stamp_and_the_queued_one_never_runs():
    """A runs, B is queued behind it; a cut of A at its 12th sample: A 0..11, stop, hold."""
    s, world = queued_scheduler(80)
    a, b, stop = (generation_plan(2, 30, 1), generation_plan(3, 10, 2),
                  generation_plan(4, 8, 3))
    answers = []

    def queue_two():
        s.offer(a, 0, 2 * PERIOD)
        s.offer(b, s.end_ns(a), 0)

    def cut():
        answers.append(s.cut(stop, a.anchor_ns + 12 * PERIOD, a.anchor_ns))
    world.actions[5] = queue_two
    world.actions[12] = cut          # A's first samples are out by then
    s.run(world.wait_until)
    assert answers == [(a.anchor_ns + 12 * PERIOD, 1)]
    assert_grid(world.samples)
    out = [(tag, k) for tag, k, _ in world.samples]
    first = out.index((2, 0))
    assert out[first:first + 12] == [(2, k) for k in range(12)]
    assert out[first + 12:first + 20] == [(4, k) for k in range(8)]
    assert set(tags(world)[first + 20:]) == {104}            # the stop's hold at rest
    assert 3 not in tags(world) and b in world.released
    assert world.holds[-1][0] == 3                            # the stop's hold is reported
    assert s.status.active_end_ns() == 0 and s.motions() == 0


def test_a_cut_of_a_sample_already_out_is_refused_and_changes_nothing():
    s, world = queued_scheduler(40)
    a, stop = generation_plan(2, 20, 1), generation_plan(4, 5, 3)
    refusals = []

    def cut_too_late():
        with pytest.raises(PlanRejected, match='too late') as info:
            s.cut(stop, world.samples[-1][2], a.anchor_ns)
        refusals.append(str(info.value))
    world.actions[3] = lambda: s.offer(a, 0, PERIOD)
    world.actions[10] = cut_too_late
    s.run(world.wait_until)
    assert len(refusals) == 1 and 4 not in tags(world)
    assert [k for tag, k, _ in world.samples if tag == 2] == list(range(20))


def test_a_cut_off_the_motions_grid_or_of_an_unknown_motion_is_refused():
    s, world = queued_scheduler(20)
    a, stop = generation_plan(2, 20, 1), generation_plan(4, 5, 3)
    seen = []

    def cuts():
        s.offer(a, 0, PERIOD)
        for at, start, words in ((a.anchor_ns + 5 * PERIOD + 1, a.anchor_ns, 'not a sample'),
                                 (a.anchor_ns + 5 * PERIOD, a.anchor_ns + 1, 'neither running'),
                                 (a.anchor_ns + 25 * PERIOD, a.anchor_ns, 'not a sample')):
            with pytest.raises(PlanRejected, match=words):
                s.cut(stop, at, start)
            seen.append(words)
    world.actions[2] = cuts
    s.run(world.wait_until)
    assert len(seen) == 3 and 4 not in tags(world)


def test_a_cut_at_the_first_sample_of_a_queued_motion_takes_its_place():
    """B queued behind A, cut at B's start (A's last stamp): B never runs, the grid runs on."""
    s, world = queued_scheduler(60)
    a, b, stop = (generation_plan(2, 10, 1), generation_plan(3, 10, 2),
                  generation_plan(4, 5, 3))
    answers = []

    def queue_and_cut():
        s.offer(a, 0, 2 * PERIOD)
        s.offer(b, s.end_ns(a), 0)
        answers.append(s.cut(stop, b.anchor_ns, b.anchor_ns))
    world.actions[3] = queue_and_cut
    s.run(world.wait_until)
    assert answers == [(b.anchor_ns, 1)] and b in world.released
    assert_grid(world.samples)
    out = [(tag, k) for tag, k, _ in world.samples]
    first = out.index((2, 0))
    assert out[first:first + 14] == [(2, k) for k in range(9)] + [(4, k) for k in range(5)]
    assert 3 not in tags(world)


def test_nothing_running_withdraws_every_queued_motion_and_a_running_one_is_not_cut_blind():
    s, world = queued_scheduler(40)
    later, running = generation_plan(3, 10, 2), generation_plan(2, 30, 1)
    answers = []

    def withdraw_queued():
        s.offer(later, world.samples[-1][2] + 20 * PERIOD, 0)
        answers.append(s.cut(None, 0, 0))

    def refuse_blind():
        s.offer(running, 0, PERIOD)
    world.actions[2] = withdraw_queued
    world.actions[5] = refuse_blind
    world.actions[10] = lambda: answers.append(
        pytest.raises(PlanRejected, s.cut, None, 0, 0).match('a motion started meanwhile'))
    s.run(world.wait_until)
    assert answers[0] == (0, 1) and later in world.released and 3 not in tags(world)
    assert answers[1] and 2 in tags(world)
    assert T0 <= world.samples[0][2]
