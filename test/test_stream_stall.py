# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The skip rule on a fake clock: after a stall no late sample is replayed, and none goes out late.

A sample whose deadline passed more than max_late_periods ago is skipped with every one due by
then (counted, reported), checked when the tick wakes and again immediately before each topic's
write: a freeze between two writes of one sample drops the rows still to write.
"""
import numpy as np
import pytest
from stream_fakes import (assert_grid, decode, FakeWorld, LIMIT, PERIOD, plan, rows, scheduler,
                          STAMP_AT, stamps_of, T0, tags)

from primary_controller.control.stream import Stream, StreamScheduler


def test_after_a_stall_the_idle_stream_skips_to_now_instead_of_replaying():
    """
    A 13 s stall while idle: no 13 000 samples back to back.

    The first sample after it is the first due after the wake-up, at its own deadline, on the
    same grid; the skipped ones are counted once (status, on_skip: how many, how late, which).
    """
    s, world = scheduler(20, max_late_periods=LIMIT)
    world.stalls[5] = 13_000 * PERIOD
    s.run(world.wait_until)
    stamps = stamps_of(world)
    gaps = np.diff(stamps)
    assert np.all(gaps % PERIOD == 0) and np.count_nonzero(gaps != PERIOD) == 1
    k = int(np.argmax(gaps))
    assert k == 4                                       # after sample 5 (index 4)
    resumed_at = T0 + 4 * PERIOD + PERIOD + 13_000 * PERIOD     # the clock when it woke
    assert resumed_at < stamps[k + 1] <= resumed_at + PERIOD
    ((samples, late, first, last),) = world.skips
    assert samples == gaps[k] // PERIOD - 1 and first == stamps[k] + PERIOD
    assert last == stamps[k + 1] - PERIOD and late == 13_000 * PERIOD
    status = s.status.snapshot()
    assert status['skipped_samples'] == samples and status['skips'] == 1
    assert status['ticks'] == 20               # every published sample, none twice


def test_a_stall_within_the_limit_is_caught_up_and_skips_nothing():
    s, world = scheduler(40, max_late_periods=LIMIT)
    world.stalls[5] = (LIMIT - 1) * PERIOD
    s.run(world.wait_until)
    assert_grid(world.samples)
    assert world.skips == [] and s.status.snapshot()['skipped_samples'] == 0


def test_a_stall_in_a_plan_skips_its_late_samples_and_the_rest_follows_on_the_grid():
    s, world = scheduler(300, max_late_periods=LIMIT)
    world.actions[3] = lambda: s.offer(plan(2, 200), 0, 2 * PERIOD)
    world.stalls[60] = 50 * PERIOD          # 60 samples out: the plan's 55th or so
    s.run(world.wait_until)
    planned = [(k, stamp) for tag, k, stamp in world.samples if tag == 2]
    ks = [k for k, _ in planned]
    (samples, _, first, last), = world.skips
    assert ks == sorted(ks) and len(ks) == 200 - samples     # each kept sample once, in order
    assert ks[-1] == 199                                     # and the plan ends as planned
    missing = sorted(set(range(200)) - set(ks))
    assert missing == list(range(missing[0], missing[0] + samples))   # one hole
    t_start = planned[0][1]
    assert first == t_start + missing[0] * PERIOD and last == t_start + missing[-1] * PERIOD
    assert all(stamp == t_start + k * PERIOD for k, stamp in planned)
    assert set(tags(world)[tags(world).index(2) + len(ks):]) == {102}
    assert s.status.active_end_ns() == 0


def test_a_stall_over_a_plans_start_and_end_goes_on_with_its_hold():
    """The stall covers the whole plan (20 samples): none replayed, the hold after it follows."""
    s, world = scheduler(30, max_late_periods=LIMIT)
    world.actions[3] = lambda: s.offer(plan(2, 20), 0, 2 * PERIOD)
    world.stalls[3] = 100 * PERIOD
    released = []
    s.released = released.append
    s.run(world.wait_until)
    assert 2 not in tags(world) and tags(world)[3:] == [102] * 27
    ((samples, _, first, last),) = world.skips
    assert samples == world.samples[3][2] // PERIOD - world.samples[2][2] // PERIOD - 1
    assert len(released) == 1 and s.busy_reason() == ''


# ------------------------------------------------------------------ a freeze between two writes
class ThreeTopics:
    """
    A plan's rows on three topics (joint_states, dynamics, efforts); a write may freeze.

    freezes[(t, n)] = ns: the n-th write of topic t returns that much later (the process was
    frozen in it, or the write blocked); each write notes its stamp and the clock when made.
    """

    def __init__(self, until, freezes):
        self.world = FakeWorld(T0 - 300_000)
        self.world.until = 10 ** 9
        self.freezes = dict(freezes)
        self.written = {0: [], 1: [], 2: []}      # topic -> [(tag, k, stamp, clock at write)]
        self.skips = []
        first = Stream([rows(1, 1), rows(11, 1), rows(21, 1)], [24] * 3, anchor_ns=T0)
        self.s = StreamScheduler(PERIOD, first, [STAMP_AT] * 3,
                                 [self.publisher(t) for t in range(3)], self.world.clock_ns,
                                 max_late_periods=LIMIT, monotonic_ns=self.world.clock_ns,
                                 on_skip=lambda *skip: self.skips.append(skip))
        self.until = until

    def publisher(self, t):
        def publish(data):
            self.written[t].append(decode(data) + (self.world.now,))
            self.world.now += self.freezes.pop((t, len(self.written[t])), 0)
            if t == 2 and len(self.written[2]) >= self.until:
                self.s.stop()
            return True
        return publish

    def plan(self, count):
        after = Stream([rows(102, 1), rows(112, 1), rows(122, 1)], [24] * 3)
        return Stream([rows(2, count), rows(12, count), rows(22, count)], [24] * 3, count,
                      hold=after)

    def run(self):
        self.world.actions[0] = lambda: self.s.offer(self.plan(200), 0, 2 * PERIOD)
        self.s.run(self.world.wait_until)

    def stamps(self, t):
        return [stamp for _, _, stamp, _ in self.written[t]]


@pytest.mark.parametrize('topic', [0, 1])
def test_a_freeze_in_a_write_drops_the_rows_after_it_and_the_skip_starts_at_that_sample(topic):
    """
    The 60th write of joint_states (or dynamics) freezes for 50 periods, in a motion.

    No row of any topic goes out more than the skip limit after its stamp (the effort row of
    that sample was written 50 periods late before); the rows after the frozen write are not
    written, and the one skip starts at that sample's stamp and names every stamp missing on
    any topic (the frozen sample's first rows are out, inside it).
    """
    three = ThreeTopics(150, {(topic, 60): 50 * PERIOD})
    three.run()
    for t in range(3):
        late = [clock - stamp for _, _, stamp, clock in three.written[t]]
        assert max(late) <= LIMIT * PERIOD, (t, max(late))
    frozen = three.written[topic][59][2]
    ((samples, late_ns, first, last),) = three.skips
    assert first == frozen and late_ns > LIMIT * PERIOD
    assert last == first + (samples - 1) * PERIOD
    skipped = set(range(first, last + 1, PERIOD))
    for t in range(3):
        stamps = three.stamps(t)
        assert np.all(np.diff(stamps) > 0)                   # each stamp once, in order
        assert np.all(np.diff(stamps) % PERIOD == 0)         # on the grid
        missing = set(range(stamps[0], stamps[-1], PERIOD)) - set(stamps)
        assert missing == skipped - ({frozen} if t <= topic else set()), t
    status = three.s.status.snapshot()
    assert status['skipped_samples'] == samples and status['skips'] == 1


def test_a_freeze_after_the_last_write_of_a_sample_skips_from_the_next_one():
    """The effort write (the sample's last) freezes: the sample is whole, the skip comes next."""
    three = ThreeTopics(150, {(2, 60): 50 * PERIOD})
    three.run()
    frozen = three.written[2][59][2]
    ((samples, _, first, _),) = three.skips
    assert first == frozen + PERIOD
    assert all(three.stamps(t)[59] == frozen for t in range(3))
