"""
The stream scheduler on a fake clock.

Deadlines, the hand-over of a plan on the right tick, resets, and no stamp published twice or
skipped, without DDS, processes or real time.

Each fake sample is 24 bytes: int64 tag (which stream), int64 k (row), then int32 sec and uint32
nanosec of its stamp, which the scheduler writes when it publishes the sample, as it does into
the controller's serialized JointState rows.
"""
import numpy as np
import pytest

from primary_controller.core.errors import PlanRejected
from primary_controller.control.stream import (busy_message, queue_refusal, Stream,
                                               StreamScheduler, StreamStatus)
from primary_controller.stamps import format_ns

PERIOD = 1_000_000          # ns: 1 kHz
T0 = 1_000_000_000_000      # ns: the first tick of the first hold stream
STAMP_AT = [16]


def rows(tag, count):
    out = np.zeros((count, 24), dtype=np.uint8)
    out[:, :8] = np.frombuffer(np.int64(tag).tobytes(), np.uint8)
    out[:, 8:16] = np.arange(count, dtype='<i8').view(np.uint8).reshape(count, 8)
    return bytearray(out.tobytes())


def hold(tag, anchor=0):
    return Stream([rows(tag, 1)], [24], anchor_ns=anchor)


def plan(tag, count, after=None):
    return Stream([rows(tag, count)], [24], count, hold=after or hold(tag + 100))


def decode(message):
    tag, k = np.frombuffer(bytes(message[:16]), '<i8')
    sec = np.frombuffer(bytes(message[16:20]), '<i4')[0]
    nanosec = np.frombuffer(bytes(message[20:24]), '<u4')[0]
    return int(tag), int(k), int(sec) * 1_000_000_000 + int(nanosec)


class FakeWorld:
    """
    A clock that moves only while the scheduler waits, and the commands that arrive meanwhile.

    Each wait ends `late` ns after its deadline (a random amount up to it when rng is given), as
    real wake-ups do. commands[i]() runs during the i-th wait, halfway to its deadline, and
    actions[n]() right after the n-th sample: what the controller sends between two ticks; the
    wait then returns early, as the stream process's does after a command.
    """

    def __init__(self, now, late=0, rng=None):
        self.now = now
        self.late = late
        self.rng = rng
        self.waits = 0
        self.commands = {}
        self.samples = []
        self.until = None
        self.scheduler = None
        self.actions = {}
        self.stalls = {}    # sample count -> ns: the wait after that many samples ends so late

    def clock_ns(self):
        return self.now

    def wait_until(self, deadline):
        self.waits += 1
        action = self.actions.pop(len(self.samples), None)
        if action is not None:   # right after the sample that many: as a command between ticks
            action()
            return False
        command = self.commands.pop(self.waits, None)
        if command is not None:
            self.now = max(self.now, (self.now + deadline) // 2)
            command()
            return False
        extra = int(self.rng.integers(0, self.late + 1)) if self.rng is not None else self.late
        extra += self.stalls.pop(len(self.samples), 0)     # the process was frozen meanwhile
        self.now = max(self.now, deadline + extra)
        return True

    def publish(self, data):
        self.samples.append(decode(data))
        if len(self.samples) >= self.until:
            self.scheduler.stop()
        return True


def scheduler(until, late=0, rng=None, first=None, max_late_periods=None):
    world = FakeWorld(T0 - 300_000, late, rng)
    world.until = until
    world.holds, world.skips = [], []
    s = StreamScheduler(PERIOD, first or hold(1, anchor=T0), [STAMP_AT], [world.publish],
                        world.clock_ns, max_late_periods=max_late_periods,
                        monotonic_ns=world.clock_ns,
                        on_hold=lambda stream, t: world.holds.append((stream.generation, t)),
                        on_skip=lambda *skip: world.skips.append(skip))
    world.scheduler = s
    return s, world


def assert_grid(samples):
    stamps = np.array([stamp for _, _, stamp in samples])
    assert np.all(np.diff(stamps) == PERIOD), np.unique(np.diff(stamps))


def tags(world):
    return [tag for tag, _, _ in world.samples]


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


# ------------------------------------------------------------------ late samples: the skip rule
LIMIT = 10       # max_late_periods of these tests


def stamps_of(world):
    return np.array([stamp for _, _, stamp in world.samples])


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


# ------------------------------------------------------------------ queued motions
def queued_scheduler(until, **kwargs):
    """Return a scheduler whose released plans and hold reports are kept (world.released)."""
    s, world = scheduler(until, **kwargs)
    world.released = []
    s.released = world.released.append
    return s, world


def generation_plan(tag, count, generation):
    """Return a plan whose hold reports generation (its command id)."""
    after = hold(tag + 100)
    after.generation = generation
    return plan(tag, count, after=after)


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


# ------------------------------------------------------------------ the last command
def stop_plan(tag, count):
    """Return a plan whose stop rows (its G rows) are tagged tag + 50."""
    p = plan(tag, count)
    p.stop_rows = rows(tag + 50, count)
    p.hold.stop_rows = rows(tag + 150, 1)
    return p


def stop_scheduler(until, **kwargs):
    first = hold(1, anchor=T0)
    first.stop_rows = rows(51, 1)
    s, world = queued_scheduler(until, first=first, **kwargs)
    s.stop_topic = 0
    return s, world


def last(s):
    row = s.last_command()
    return None if row is None else decode(row)[:2]


@pytest.mark.parametrize('stop_after, expected', [
    (2, (51, 0)),          # idle: the first hold's G row
    (7, (52, 4)),          # mid-motion: A's G row of its 5th sample
    (11, (52, 8)),         # A's 9th sample out (its 10th will be B's first)
    (12, (53, 0)),         # B's first sample, at A's end stamp: A released
    (21, (53, 9)),         # B's last sample out, B released: its row was kept
    (22, (153, 0)),        # B's hold
])
def test_the_last_command_is_the_g_row_of_the_last_published_sample(stop_after, expected):
    s, world = stop_scheduler(stop_after)
    a, b = stop_plan(2, 10), stop_plan(3, 10)

    def offers():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a), 0)
    world.actions[2] = offers
    s.run(world.wait_until)
    assert len(world.samples) == stop_after
    assert last(s) == expected
    assert world.released == [a, b][:(stop_after >= 12) + (stop_after >= 21)]


def test_the_last_command_after_a_skip_is_the_g_row_of_the_sample_before_it():
    """A stall skips A's rest and its end: A is released, its last published row is kept."""
    s, world = stop_scheduler(30, max_late_periods=LIMIT)
    a = stop_plan(2, 20)
    world.actions[2] = lambda: s.offer(a, 0, PERIOD)
    world.stalls[7] = 40 * PERIOD           # 2 hold samples and A's 0-4 out, then the stall

    def stop_at_the_skip(samples, *_):
        world.skips.append(samples)
        s.stop()                            # a stop handled right after the skip
    s.on_skip = stop_at_the_skip
    s.run(world.wait_until)
    assert world.released == [a] and world.skips and last(s) == (52, 4)


@pytest.mark.parametrize('command', ['zero', 'nan'])
def test_zero_and_nan_are_their_fixed_row_and_none_is_nothing(command):
    s, world = stop_scheduler(8)
    s.stop_command, s.stop_row = command, b'fixed row'
    world.actions[2] = lambda: s.offer(stop_plan(2, 10), 0, PERIOD)
    s.run(world.wait_until)
    assert s.last_command() == b'fixed row'
    s.stop_command = 'none'
    assert s.last_command() is None
    s.stop_command, s.stop_topic = 'hold', None      # no effort topic
    assert s.last_command() is None


def test_nothing_published_is_no_last_command():
    s, world = stop_scheduler(5)
    assert s.last_command() is None
