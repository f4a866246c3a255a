# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stream scheduler on a fake clock (`stream_fakes`): deadlines, hand-over, resets, the status.

Deadlines, the hand-over of a plan on the right tick, resets and withdrawals, and no stamp
published twice or skipped, without DDS, processes or real time. The skip rule after a stall:
test_stream_stall.py; queued motions: test_stream_queue.py; the last effort command:
test_stream_last_command.py.
"""
import numpy as np
import pytest
from stream_fakes import (assert_grid, FakeWorld, hold, PERIOD, plan, scheduler, STAMP_AT, T0,
                          tags)

from primary_controller.core.errors import PlanRejected
from primary_controller.control.stream import StreamScheduler, StreamStatus


def test_idle_stream_ticks_on_absolute_deadlines_whatever_the_wake_up_lateness():
    """
    1000 ticks with wake-ups up to 0.9 periods late.

    Every stamp anchor + k period, none skipped or twice (the deadlines are absolute: lateness does
    not accumulate); the status counts every tick and the largest lateness.
    """
    s, world = scheduler(1000, late=900_000, rng=np.random.default_rng(3))
    s.run(world.wait_until)
    assert_grid(world.samples)
    assert world.samples[0][2] == T0 and set(tags(world)) == {1}
    status = s.status.snapshot()
    assert status['ticks'] == 1000 and status['late_ticks'] == 0
    assert 0 < status['max_lateness_us'] <= 900.0


def test_plan_starts_on_the_first_hold_tick_after_the_lead_and_holds_after_it():
    s, world = scheduler(60)
    started = []

    def offer():
        asked = world.now           # the 10th sample was just published, at T0 + 9 periods
        started.append((asked, s.offer(plan(2, 20), 0, 3 * PERIOD)))
        assert s.status.active_end_ns() == started[0][1] + 19 * PERIOD
    world.actions[10] = offer
    s.run(world.wait_until)
    ((asked, t_start),) = started
    assert asked == T0 + 9 * PERIOD and t_start == asked + 3 * PERIOD
    assert_grid(world.samples)
    first = tags(world).index(2)
    assert world.samples[first][2] == t_start
    assert tags(world)[first:first + 20] == [2] * 20
    assert [k for _, k, _ in world.samples[first:first + 20]] == list(range(20))
    assert set(tags(world)[:first]) == {1} and set(tags(world)[first + 20:]) == {102}
    assert s.status.active_end_ns() == 0 and s.busy_reason() == ''


def test_scheduled_start_between_two_ticks_keeps_every_stamp_once():
    """
    A start stamp 2.5 periods ahead.

    The hold grid runs up to it, the plan's first sample goes out at exactly that stamp, and the
    grid continues from the plan.
    """
    s, world = scheduler(40)
    starts = []
    world.actions[5] = lambda: starts.append(
        s.offer(plan(2, 10), world.samples[-1][2] + 2 * PERIOD + PERIOD // 2, 0))
    s.run(world.wait_until)
    stamps = [stamp for _, _, stamp in world.samples]
    assert len(set(stamps)) == len(stamps) and stamps == sorted(stamps)
    first = tags(world).index(2)
    assert stamps[first] == starts[0]
    assert stamps[first - 1] < starts[0] and starts[0] - stamps[first - 1] < PERIOD
    assert_grid(world.samples[first:])


def test_start_on_the_awaited_tick_replaces_the_hold_sample():
    """
    A plan starting on the very tick the thread waits for replaces that hold sample.

    lead 0 (start_delay 0): the plan's sample goes out in its place, not after a hold sample of the
    same stamp.
    """
    for lead, first in ((0, 5), (1, 5), (PERIOD // 2, 5), (PERIOD // 2 + 1, 6), (PERIOD, 6)):
        s, world = scheduler(30)
        # Offered halfway through the wait for sample 5 (T0 + 4.5 periods).
        world.commands[6] = lambda: s.offer(plan(2, 5), 0, lead)
        s.run(world.wait_until)
        assert_grid(world.samples)
        assert tags(world)[first - 1:first + 6] == [1] + [2] * 5 + [102], lead


def test_reset_takes_over_from_the_next_tick_and_is_refused_while_moving():
    s, world = scheduler(40)
    refusals = []
    world.actions[5] = lambda: refusals.append(s.reset(hold(7)))
    world.actions[10] = lambda: s.offer(plan(2, 10), 0, 2 * PERIOD)
    world.actions[14] = lambda: refusals.append(s.reset(hold(8)))
    s.run(world.wait_until)
    assert refusals[0] == '' and 'busy with another trajectory' in refusals[1]
    assert_grid(world.samples)
    assert tags(world)[:5] == [1] * 5 and tags(world)[5] == 7 and 8 not in tags(world)
    assert 2 in tags(world)


def test_commands_during_a_wait_count_at_the_awaited_tick():
    """
    A reset during the wait for tick 6 makes sample 6 the new hold's.

    A plan offered during the wait for its own first tick (lead < one period) starts exactly there.
    """
    s, world = scheduler(30)
    world.commands[6] = lambda: s.reset(hold(7))
    world.commands[13] = lambda: s.offer(plan(2, 5), 0, 10)
    s.run(world.wait_until)
    assert_grid(world.samples)
    assert tags(world)[:5] == [1] * 5 and tags(world)[5] == 7
    assert tags(world)[11:16] == [2] * 5


def test_a_plan_is_refused_while_another_is_queued_or_running():
    s, world = scheduler(30)
    errors = []

    def busy():
        with pytest.raises(PlanRejected) as exc:
            s.offer(plan(3, 5), 0, 0)
        errors.append(str(exc.value))
    world.actions[2] = lambda: s.offer(plan(2, 5), 0, 2 * PERIOD)
    world.actions[3] = busy      # queued, not started
    world.actions[6] = busy      # running
    s.run(world.wait_until)
    assert len(errors) == 2 and all('busy with another trajectory until' in e for e in errors)
    assert 3 not in tags(world)
    assert_grid(world.samples)


def test_a_start_in_the_past_is_refused():
    s, world = scheduler(5)
    s.run(world.wait_until)
    with pytest.raises(PlanRejected, match='start in the past'):
        s.offer(plan(2, 5), world.now - PERIOD, 0)
    assert s.status.active_end_ns() == 0


def test_a_finished_plan_is_released_once():
    released = []
    world = FakeWorld(T0 - 300_000)
    world.until = 30
    s = StreamScheduler(PERIOD, hold(1, anchor=T0), [STAMP_AT], [world.publish], world.clock_ns,
                        released=released.append)
    world.scheduler = s
    first = plan(2, 5)
    world.actions[3] = lambda: s.offer(first, 0, 0)
    s.run(world.wait_until)
    assert released == [first]


def test_publish_false_stops_the_scheduler():
    """A publisher returns False once publishing is over: run() returns, the tick uncounted."""
    world = FakeWorld(T0)
    calls = []
    s = StreamScheduler(PERIOD, hold(1, anchor=T0), [STAMP_AT],
                        [lambda data: calls.append(data) or len(calls) < 3], world.clock_ns)
    s.run(world.wait_until)
    assert len(calls) == 3 and s.status.snapshot()['ticks'] == 2


def test_status_percentiles_come_from_the_histograms():
    status = StreamStatus()
    for late_us in [10] * 98 + [200, 3000]:
        status.record_tick(5_000, late_us * 1000, 1000, PERIOD)
    out = status.snapshot()
    assert out['ticks'] == 100 and out['late_ticks'] == 0
    assert out['publish_lateness_p50_us'] == 11.0 and out['publish_lateness_p99_us'] == 201.0
    assert out['publish_lateness_max_us'] == 3000.0 and out['tick_cost_p99_us'] == 2.0


def _hammer(path, stop):
    """Write stream figures into the shared file at path until stop is set (another process)."""
    import mmap
    with open(path, 'r+b') as f, mmap.mmap(f.fileno(), StreamStatus.size()) as buffer:
        status = StreamStatus(buffer)
        k = 0
        while not stop.is_set():
            k += 1
            status.record_tick(1000, (k * 7919) % 9_000_000, (k * 104729) % 9_000_000,
                               1_000_000)
        del status


def test_status_snapshot_while_the_stream_process_writes(tmp_path):
    """
    The controller reads the shared figures while another process writes them: never an error.

    Reading the live buffer, numpy raised 'number of non-zero array elements changed during
    function execution' ~90 times a second here (it ended the controller's executor once).
    The writer is a spawned process (this one runs rclpy threads: no fork) on a shared file.
    """
    import mmap
    import multiprocessing
    path = tmp_path / 'status'
    path.write_bytes(bytes(StreamStatus.size()))
    spawn = multiprocessing.get_context('spawn')
    stop = spawn.Event()
    writer = spawn.Process(target=_hammer, args=(str(path), stop))
    writer.start()
    errors, snapshots = [], 0
    with open(path, 'r+b') as f, mmap.mmap(f.fileno(), StreamStatus.size()) as buffer:
        status = StreamStatus(buffer)
        try:
            while not status.slots[StreamStatus.TICKS]:     # the writer has started
                assert writer.is_alive()
            while snapshots < 20000:
                try:
                    status.snapshot()
                except RuntimeError as exc:
                    errors.append(str(exc))
                snapshots += 1
        finally:
            stop.set()
            writer.join(10.0)
            del status
    assert not errors, f'{len(errors)} of {snapshots} snapshots failed: {errors[0]}'


def test_hold_reports_name_what_is_held_once_its_first_sample_is_out():
    first = hold(1, anchor=T0)
    first.generation = 0
    after = hold(102)
    after.generation = 7
    s, world = scheduler(40, first=first)
    world.actions[5] = lambda: s.offer(plan(2, 10, after=after), 0, 2 * PERIOD)
    s.run(world.wait_until)
    start_of_after = next(stamp for tag, _, stamp in world.samples if tag == 102)
    assert world.holds == [(0, T0), (7, start_of_after)]


def test_a_withdrawn_plan_never_starts_and_a_started_one_cannot_be_withdrawn():
    s, world = scheduler(40)
    queued, late = plan(2, 10), plan(3, 10)
    answers = []
    world.actions[3] = lambda: s.offer(queued, 0, 5 * PERIOD)
    world.actions[5] = lambda: answers.append(s.withdraw(queued))
    world.actions[10] = lambda: s.offer(late, 0, PERIOD)
    world.actions[15] = lambda: answers.append(s.withdraw(late))
    s.run(world.wait_until)
    assert answers == [True, False]
    assert 2 not in tags(world) and tags(world).count(3) == 10
    assert_grid(world.samples)


def test_a_reset_is_withdrawn_only_before_its_first_sample():
    s, world = scheduler(30)
    early, later = hold(7), hold(8)
    answers = []

    def reset_then_withdraw():
        s.reset(early)
        answers.append(s.withdraw_reset(early))
    world.actions[5] = reset_then_withdraw
    world.actions[10] = lambda: s.reset(later)
    world.actions[12] = lambda: answers.append(s.withdraw_reset(later))
    s.run(world.wait_until)
    assert answers == [True, False]
    assert 7 not in tags(world) and tags(world)[10:] == [8] * 20
    assert_grid(world.samples)
