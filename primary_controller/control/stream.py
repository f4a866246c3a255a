# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The fixed-rate stream: one pre-serialized sample per topic and tick, against absolute deadlines.

No rclpy and no threads: the clock, the wait and the publish calls are given to the
`StreamScheduler`, so its rules are tested with a fake clock (deadlines t = anchor + round(k
period), never "sleep one period"; a plan handed over starts on the right tick; a reset takes
over from the next one; no stamp is published twice). It runs in the stream process
(`stream_process`), where commands (a plan, a reset, a withdrawal) are handled between two
ticks, on the tick thread itself: nothing is shared, so nothing is locked.

Motions queue up (FIFO), at most `max_queued_motions` accepted and not finished, the running one
included. A plan is queued when its start stamp is at or after the end stamp (its last sample)
of the last accepted one; a "start now" (requested start 0) or an earlier start is refused as
busy while anything is queued or running. At the seam, no stamp twice and none missing:

- a start exactly at the previous end stamp: the new plan's first sample replaces the previous
  plan's last one (the same state: a quintic ends at rest, q' = q'' = 0, Q = G(q), and the new
  plan starts from that configuration; only the dynamics' time_from_start says which);
- a later start: the previous plan's last sample goes out, then its goal is held on the grid
  (end + k period) up to the new start; a start on a tick of that grid replaces the hold sample
  of that stamp, a start between two ticks goes out at its own stamp.

A hold is reported (`on_hold`) when its first sample is out: one that the next queued plan
replaces before that (a start at the end stamp, or within a period of it) was never held and
is not reported; the last plan's hold always is.

Late samples are not replayed: after a stall (the process frozen, or starved by the machine),
when the next sample's deadline passed more than `max_late_periods` periods ago, every sample
already due is skipped and the stream goes on with the next one at its own deadline, on the same
grid, as ros2_control's joint_trajectory_controller samples its trajectory at the current time.
The skip is counted and reported (`on_skip`): a consumer that applies each command as it
arrives never gets seconds of stale torques in a burst. A shorter lateness is caught up. The
lateness is checked when the tick wakes and again immediately before each topic's write, so
that a freeze between the two (or a slow write) does not let a long-due row out: a row late by
then is dropped with the rest of its sample, and the skip starts at that sample.

A sample's stamp is written into its serialized bytes when it is published (the deadline is the
stamp), so a plan is handed over unstamped and "start now" is decided here, at the first tick
of the grid after the requested lead. The counters and histograms the controller reports on
/diagnostics are written into a `StreamStatus` (shared memory in the stream process).

When the stream ends, `last_command` gives the one row to publish on the effort command topic
(`stop_command`: 'hold' the holding torque G(q) of the last published sample, from the rows a
plan carries for it; 'zero', 'nan' a fixed row; 'none' nothing).
"""
from collections import deque
from dataclasses import dataclass
import struct
import time

import numpy as np

from ..core.errors import PlanRejected
from ..stamps import format_ns, split_ns
from .grid import first_at_or_after, tick_ns

STAMP = struct.Struct('<iI')   # builtin_interfaces/Time in CDR: int32 sec, uint32 nanosec
DEFAULT_MAX_QUEUED_MOTIONS = 16   # the controller's max_queued_motions default
STOP_COMMANDS = ('hold', 'zero', 'nan', 'none')   # the last effort command, when the stream ends


@dataclass(eq=False)
class Stream:
    """
    `count` serialized samples per topic on the grid anchor_ns + round(k period).

    buffers: per topic, a writable buffer of count rows of row_sizes[t] bytes (an mmap, so
    that a slice is the bytes a publisher takes); hold: the hold stream that follows a plan,
    None for a hold stream (one sample, repeated with a new stamp at every tick); q and
    generation: what a hold stream holds and which command made it (reported by `on_hold`);
    stop_rows: count rows in the layout of the scheduler's stop topic (the effort commands), the
    holding torque G(q) of each sample: what `last_command` publishes when the stream ends
    after that sample (a hold's own effort row, G(q) of what it holds; None: no stop topic).
    """

    buffers: list
    row_sizes: list
    count: int = 1
    anchor_ns: int = 0
    hold: 'Stream' = None
    q: tuple = ()          # a hold stream's configuration (rad or m), as the controller sent it
    generation: int = 0    # the command that made it (its id): the controller's bookkeeping
    stop_rows: object = None

    @property
    def is_hold(self):
        """Return True for an idle stream holding one configuration."""
        return self.hold is None


class StreamStatus:
    """
    Counters and histograms of the stream, in a buffer the controller reads (int64 slots).

    Slots: ticks, late ticks (woke more than a period late), the largest wake and publish
    lateness (ns), the end stamp of the last accepted plan not finished (queued or running; 0
    when idle), the monotonic time of the last tick (CLOCK_MONOTONIC ns, the controller's
    watchdog reads it), the samples skipped after stalls and the skips, the motions accepted
    and not finished (the running one included), then two histograms of 1 us bins (the last
    bin holds everything above): publish lateness (deadline -> the last publish call of the
    tick returned) and tick cost (woke -> published). Each slot is one aligned 8-byte word,
    written by the stream process only.
    """

    (TICKS, LATE_TICKS, MAX_WAKE_NS, MAX_PUBLISH_NS, ACTIVE_END_NS, LAST_TICK_NS, SKIPPED,
     SKIPS, QUEUED) = range(9)
    HEADER = 16
    BINS = 10_000

    def __init__(self, buffer=None):
        if buffer is None:
            buffer = bytearray(self.size())
        self.buffer = buffer
        self.slots = memoryview(buffer).cast('B').cast('q')
        self._publish_at = self.HEADER
        self._cost_at = self.HEADER + self.BINS

    @classmethod
    def size(cls):
        """Return the bytes of the buffer."""
        return 8 * (cls.HEADER + 2 * cls.BINS)

    def record_tick(self, wake_ns, publish_ns, cost_ns, period_ns, monotonic_ns=0):
        """Count one tick: woke wake_ns and returned publish_ns after its deadline."""
        slots = self.slots
        slots[self.LAST_TICK_NS] = monotonic_ns
        slots[0] += 1
        if wake_ns > period_ns:
            slots[1] += 1
        if wake_ns > slots[2]:
            slots[2] = wake_ns
        if publish_ns > slots[3]:
            slots[3] = publish_ns
        slots[self._publish_at + min(max(publish_ns, 0) // 1000, self.BINS - 1)] += 1
        slots[self._cost_at + min(max(cost_ns, 0) // 1000, self.BINS - 1)] += 1

    def record_skip(self, samples):
        """Count a skip of `samples` late samples."""
        self.slots[self.SKIPPED] += samples
        self.slots[self.SKIPS] += 1

    def last_tick_ns(self):
        """Return the CLOCK_MONOTONIC time (ns) of the last tick, 0 before the first."""
        return self.slots[self.LAST_TICK_NS]

    def set_queue(self, end_ns, motions):
        """Publish the end stamp of the last accepted plan (0: idle) and the motions not done."""
        self.slots[self.ACTIVE_END_NS] = end_ns
        self.slots[self.QUEUED] = motions

    def active_end_ns(self):
        """Return the end stamp of the last accepted plan (queued or running), 0 when idle."""
        return self.slots[self.ACTIVE_END_NS]

    def queued_motions(self):
        """Return how many accepted motions are not finished, the running one included."""
        return self.slots[self.QUEUED]

    def snapshot(self):
        """
        Return the figures as a dict: ticks, late_ticks, max lateness, percentiles (us).

        Percentiles are the upper edge of their 1 us bin, over every tick since the start. The
        stream process writes the buffer meanwhile: the figures come from one copy of it (numpy
        on the live buffer raised 'number of non-zero array elements changed', in the status
        timer, which ended the controller's executor).
        """
        values = np.frombuffer(self.buffer, dtype=np.int64,
                               count=self.HEADER + 2 * self.BINS).copy()
        out = {'ticks': int(values[self.TICKS]), 'late_ticks': int(values[self.LATE_TICKS]),
               'max_lateness_us': float(values[self.MAX_WAKE_NS] * 1e-3),
               'skipped_samples': int(values[self.SKIPPED]), 'skips': int(values[self.SKIPS]),
               'queued_motions': int(values[self.QUEUED])}
        for name, start, peak in (('publish_lateness', self._publish_at, self.MAX_PUBLISH_NS),
                                  ('tick_cost', self._cost_at, None)):
            hist = values[start:start + self.BINS]
            total = int(hist.sum())
            if not total:
                continue
            cumulative = np.cumsum(hist)
            for p in (50, 99):
                out[f'{name}_p{p}_us'] = float(np.searchsorted(cumulative, total * p / 100) + 1)
            out[f'{name}_max_us'] = float(values[peak] * 1e-3 if peak is not None
                                          else np.flatnonzero(hist)[-1] + 1)
        return out


def busy_message(end_ns):
    """Return the reason a plan is refused while another one runs until end_ns (ns)."""
    return (f'busy with another trajectory until {format_ns(end_ns)} s (ROS time, its last '
            'sample)')


def queue_refusal(requested_start, end_ns, motions, max_queued_motions):
    """
    Return why a plan starting at requested_start (ns, 0: now) cannot be queued, '' if it can.

    end_ns: the end stamp of the last accepted motion not finished (0: idle, nothing to wait
    for); motions: those accepted and not finished, the running one included. The stream's rule
    (`StreamScheduler.offer`), and the controller's check before it plans (from `StreamStatus`).
    """
    if not end_ns:
        return ''
    if requested_start == 0 or requested_start < end_ns:
        return f'{busy_message(end_ns)}; a motion that starts at or after it is queued'
    if motions >= max_queued_motions:
        return (f'too many motions: {motions} queued or running, the most max_queued_motions '
                f'({max_queued_motions}) allows; the last ends at {format_ns(end_ns)} s (ROS '
                'time)')
    return ''


class StreamScheduler:
    """
    Publishes one sample per tick of the grid; takes plans, resets and withdrawals between ticks.

    period_ns: float; hold: the first (idle) Stream; stamp_offsets[t]: the offsets in a row of
    topic t where its stamp goes; publishers[t](data) publishes a row of topic t (returns False
    when publishing is over); clock_ns() -> int (system time, ns); monotonic_ns() -> int (the
    watchdog's clock); released(stream) is called when a plan's buffers are no longer needed;
    status: a `StreamStatus`; max_late_periods: when the next sample is due more than this many
    periods ago, every sample due is skipped (None: never); on_hold(stream, stamp_ns) when a
    hold stream's first sample is out (its q and generation: what the stream holds from then
    on); on_skip(samples, late_ns, first_ns, last_ns) after late samples were skipped;
    max_queued_motions: accepted motions not finished (the running one included) beyond which a
    plan is refused; stop_topic: the topic of `last_command` (the effort commands; None: none);
    stop_command: one of STOP_COMMANDS; stop_row: the row of 'zero' or 'nan'.
    """

    def __init__(self, period_ns, hold, stamp_offsets, publishers, clock_ns=time.time_ns,
                 released=None, status=None, max_late_periods=None,
                 monotonic_ns=time.monotonic_ns, on_hold=None, on_skip=None,
                 max_queued_motions=DEFAULT_MAX_QUEUED_MOTIONS, stop_topic=None,
                 stop_command='hold', stop_row=None):
        if max_queued_motions < 1:
            raise ValueError(f'max_queued_motions {max_queued_motions}: at least 1')
        if stop_command not in STOP_COMMANDS:
            raise ValueError(f'stop_command {stop_command!r}: one of {", ".join(STOP_COMMANDS)}')
        if stop_command in ('zero', 'nan') and stop_topic is not None and stop_row is None:
            raise ValueError(f'stop_command {stop_command!r} needs its row')
        self.period_ns = float(period_ns)
        self.stream, self.k = hold, 0
        self.queue = deque()         # accepted plans that have not started yet, in start order
        self.max_queued_motions = int(max_queued_motions)
        self.stamp_offsets = [tuple(offsets) for offsets in stamp_offsets]
        self.publishers = list(publishers)
        self.clock_ns = clock_ns
        self.monotonic_ns = monotonic_ns
        self.released = released or (lambda stream: None)
        self.status = status or StreamStatus()
        self.late_limit_ns = (None if max_late_periods is None
                              else int(round(max_late_periods * self.period_ns)))
        self.on_hold = on_hold or (lambda stream, stamp_ns: None)
        self.on_skip = on_skip or (lambda samples, late_ns, first_ns, last_ns: None)
        self.stop_topic = stop_topic
        self.stop_command = stop_command
        self.stop_row = stop_row
        self._reported_hold = None   # the hold stream last reported by on_hold
        self._reset_undo = None      # (hold, stream, k) of a reset whose first tick is not out
        self._last_stream = None     # the stream and sample last published (None: not yet,
        self._last_k = 0             # or its plan was released: then _last_row)
        self._last_row = None        # the stop row of that sample, kept when its plan went
        self.last_published_ns = 0   # the stamp of the last sample out (0: none yet)
        self.running = True

    def tick_ns(self, stream, k):
        """Return the deadline (and stamp) of sample k of stream."""
        return tick_ns(stream.anchor_ns, k, self.period_ns)

    def end_ns(self, plan):
        """Return the stamp of a plan's last sample."""
        return self.tick_ns(plan, plan.count - 1)

    def next_deadline(self):
        """Return the deadline of the next sample to publish."""
        deadline = self.tick_ns(self.stream, self.k)
        queue = self.queue
        if queue and queue[0].anchor_ns < deadline:
            return queue[0].anchor_ns
        return deadline

    def last_accepted(self):
        """Return the last accepted plan not finished (queued, else running), None when idle."""
        if self.queue:
            return self.queue[-1]
        return None if self.stream.is_hold else self.stream

    def motions(self):
        """Return how many accepted plans are not finished, the running one included."""
        return len(self.queue) + (0 if self.stream.is_hold else 1)

    # ------------------------------------------------------------- commands, between ticks
    def busy_reason(self):
        """Return why a reset cannot be taken now ('' when idle): a plan queued or running."""
        last = self.last_accepted()
        return '' if last is None else busy_message(self.end_ns(last))

    def offer(self, plan, requested_start, lead_ns):
        """
        Queue a plan stream and return its start t_start (ns), or raise PlanRejected.

        requested_start: 0 for "start now", i.e. the first tick of the hold grid at least
        lead_ns from now, when nothing is queued or running; else the start stamp, which must
        lie ahead, and at or after the end stamp of the last accepted plan (the seam rule: see
        the module's docstring), with fewer than max_queued_motions accepted and not finished.
        """
        last = self.last_accepted()
        refused = queue_refusal(requested_start, 0 if last is None else self.end_ns(last),
                                self.motions(), self.max_queued_motions)
        if refused:
            raise PlanRejected(refused)
        now = self.clock_ns()
        if requested_start == 0:
            held = self.stream
            k = max(self.k, int(np.ceil((now + lead_ns - held.anchor_ns) / self.period_ns)))
            while self.tick_ns(held, k) < now + lead_ns:
                k += 1
            t_start = self.tick_ns(held, k)
        elif requested_start <= now:
            raise PlanRejected(f'start in the past: the plan was ready at {format_ns(now)} s, '
                               f'after the requested start {format_ns(requested_start)} s')
        else:
            t_start = int(requested_start)
        plan.anchor_ns = t_start
        plan.hold.anchor_ns = self.end_ns(plan) + int(round(self.period_ns))
        self.queue.append(plan)
        self._set_status()
        return t_start

    def withdraw(self, plan):
        """
        Drop the last queued plan before its first sample; return False if it is not that.

        Only the last: a plan queued behind another starts from where that one ends (and the
        controller withdraws the command it just sent, which is the last). False when the plan
        started (or is gone), or when another was queued after it.
        """
        if not self.queue or self.queue[-1] is not plan:
            return False
        self.queue.pop()
        self._set_status()
        self.released(plan)
        return True

    def cut(self, plan, at_ns, target_start_ns):
        """
        Stop: a motion ends at its sample stamped at_ns and plan (a stop) runs from there.

        target_start_ns: the start stamp of the motion to cut (running or queued); plan's first
        sample is that motion's sample at at_ns (the same state: the seam rule), which must not
        be out yet. Every plan queued after the target is withdrawn. Return (at_ns, the number
        withdrawn), or raise PlanRejected. plan None: nothing runs, every queued plan is
        withdrawn (refused when a motion runs after all); return (0, the number withdrawn).
        """
        if plan is None:
            if not self.stream.is_hold:
                raise PlanRejected('a motion started meanwhile: try again')
            return 0, self._withdraw_after(None)
        if at_ns < self.next_deadline():
            raise PlanRejected(f'too late: the sample at {format_ns(at_ns)} s is out already')
        chain = [self.stream, *self.queue]
        target = next((p for p in chain if not p.is_hold and p.anchor_ns == target_start_ns),
                      None)
        if target is None:
            raise PlanRejected(f'the motion that started at {format_ns(target_start_ns)} s is '
                               'neither running nor queued (it ended)')
        m = (at_ns - target.anchor_ns) / self.period_ns
        k = int(round(m))
        if abs(m - k) > 1e-6 or not 0 <= k < target.count or self.tick_ns(target, k) != at_ns:
            raise PlanRejected(f'{format_ns(at_ns)} s is not a sample of the motion that '
                               f'started at {format_ns(target_start_ns)} s')
        withdrawn = self._withdraw_after(target)
        if k == 0 and target is not self.stream:   # not started: the stop takes its place
            self.queue.remove(target)
            self.released(target)
            withdrawn += 1
        else:
            target.count = k + 1
            target.hold.anchor_ns = self.end_ns(target) + int(round(self.period_ns))
        plan.anchor_ns = at_ns
        plan.hold.anchor_ns = self.end_ns(plan) + int(round(self.period_ns))
        self.queue.append(plan)
        self._set_status()
        return at_ns, withdrawn

    def _withdraw_after(self, target):
        """Withdraw every queued plan after target (None: every one); return how many."""
        keep = []
        for plan in list(self.queue):
            keep.append(plan)
            if plan is target:
                break
        if target is None or target is self.stream:
            keep = []
        dropped = [plan for plan in self.queue if plan not in keep]
        self.queue = deque(keep)
        for plan in dropped:
            self.released(plan)
        self._set_status()
        return len(dropped)

    def reset(self, hold):
        """Hold a new stream from the next tick on (return ''), or return why not (busy)."""
        busy = self.busy_reason()
        if not busy:
            hold.anchor_ns = self.next_deadline()
            self._reset_undo = (hold, self.stream, self.k)
            self.stream, self.k = hold, 0
        return busy

    def withdraw_reset(self, hold):
        """Undo a reset whose first sample is not out yet; return False if it is (or unknown)."""
        if self._reset_undo is None or self._reset_undo[0] is not hold:
            return False
        _, self.stream, self.k = self._reset_undo
        self._reset_undo = None
        return True

    def stop(self):
        """Make run() return before its next tick."""
        self.running = False

    def last_command(self):
        """
        Return the row to publish on the stop topic once the stream ends, or None for nothing.

        'hold': the stop row (G(q)) of the last published sample, mid-motion included; 'zero',
        'nan': stop_row; 'none', no stop topic, or nothing published yet: None.
        """
        if self.stop_topic is None or self.stop_command == 'none':
            return None
        if self._last_stream is None and self._last_row is None:
            return None          # nothing was published: no command to end
        if self.stop_command != 'hold':
            return self.stop_row
        if self._last_stream is None:
            return self._last_row
        return self._stop_row_of(self._last_stream, self._last_k)

    # ------------------------------------------------------------- ticks
    def run(self, wait_until):
        """
        Tick until stop() or until a publisher returns False.

        wait_until(deadline_ns) returns True at the deadline, or False early when it handled a
        command (which may change the next deadline).
        """
        while self.running:
            deadline = self.next_deadline()
            if wait_until(deadline) and self.running and not self.publish_due(deadline):
                return

    def publish_due(self, deadline):
        """
        Publish the sample due at deadline (the clock reached it); return False to stop.

        A deadline more than the late limit ago is not published: every sample due by now is
        skipped (counted, on_skip) and the next one goes out at its own deadline. The limit is
        checked again immediately before each topic's write (a write, or a freeze of the
        process, may take long): a row late by then is not written, nor the rows after it, and
        the skip starts at this sample (the rows written before it, of the first topics, are
        out: the skip names every sample of which a row was dropped).
        """
        woke = time.perf_counter_ns()
        now = self.clock_ns()
        wake_late = now - deadline
        limit = self.late_limit_ns
        if limit is not None and wake_late > limit:
            self._skip(now, wake_late)
            return True
        queue = self.queue
        if queue and queue[0].anchor_ns <= deadline:
            # The next plan's first sample is due at or before this tick: it replaces the hold
            # sample, or the last sample of the plan before it (the seam).
            self._start_next()
        stream, k = self.stream, self.k
        sec, nanosec = split_ns(deadline)
        clock = self.clock_ns
        written = 0
        for buffer, size, offsets, publish in zip(stream.buffers, stream.row_sizes,
                                                  self.stamp_offsets, self.publishers):
            start = k * size if stream.hold is not None else 0
            for offset in offsets:
                STAMP.pack_into(buffer, start + offset, sec, nanosec)
            row = buffer[start:start + size]
            if limit is not None:
                late = clock() - deadline
                if late > limit:       # late by now: this row and the rest are not written
                    if written:
                        self._last_stream, self._last_k = stream, k
                        self.last_published_ns = deadline
                    self._skip(late + deadline, late)
                    return True
            if publish(row) is False:
                return False
            written += 1
        self._last_stream, self._last_k = stream, k
        self.last_published_ns = deadline
        done = time.perf_counter_ns()
        self.status.record_tick(wake_late, self.clock_ns() - deadline, done - woke,
                                self.period_ns, self.monotonic_ns())
        self._reset_undo = None      # its first sample is out: the reset stands
        if stream.is_hold:
            if stream is not self._reported_hold:
                self._reported_hold = stream
                self.on_hold(stream, deadline)
            self.k = k + 1
        elif k + 1 < stream.count:
            self.k = k + 1
        else:
            self._finish_plan(stream)
        return True

    def _skip(self, now, late_ns):
        """Skip every sample due by now (the current one first); count and report the skip."""
        samples, first_ns, last_ns = self._skip_late(now + 1)
        self.status.record_skip(samples)
        self.on_skip(samples, late_ns, first_ns, last_ns)

    def _set_status(self):
        """Write the end of the last accepted plan and the motions not finished (status)."""
        last = self.last_accepted()
        self.status.set_queue(0 if last is None else self.end_ns(last), self.motions())

    def _stop_row_of(self, stream, k):
        """Return the bytes of sample k's stop row (None: the stream carries none)."""
        rows = stream.stop_rows
        if rows is None:
            return None
        size = stream.row_sizes[self.stop_topic]
        start = k * size if stream.hold is not None else 0
        return rows[start:start + size]

    def _release(self, plan):
        """Release a plan's buffers, keeping the stop row of its sample if it was the last out."""
        if plan is self._last_stream:
            row = None if self.stop_topic is None else self._stop_row_of(plan, self._last_k)
            self._last_row = None if row is None else bytes(row)
            self._last_stream = None
        self.released(plan)

    def _start_next(self):
        """
        Start the first queued plan: its first sample is the next one out.

        When a plan runs, that sample takes the place of the plan's last one (the seam: the
        same state), and the plan is done.
        """
        previous = self.stream
        self.stream, self.k = self.queue.popleft(), 0
        if not previous.is_hold:
            self._release(previous)
        self._set_status()

    def _finish_plan(self, plan):
        """Hold a plan's final configuration on the grid: its last sample is out (or skipped)."""
        self.stream, self.k = plan.hold, 0
        self._set_status()
        self._release(plan)

    def _first_at_or_after(self, stream, k, t_ns):
        """Return the first sample index >= k of stream whose tick is at or after t_ns."""
        return first_at_or_after(stream.anchor_ns, self.period_ns, t_ns, k)

    def _skip_late(self, limit_ns):
        """
        Skip every sample due before limit_ns; return (samples, first stamp, last stamp).

        Through the whole queue, as publishing would have gone: the hold samples before a plan's
        start, the plan's own samples, its end (then the hold after it) or the seam with the
        next plan (whose first sample takes the place of its last); arithmetic, not sample by
        sample.
        """
        samples, first_ns, last_ns = 0, None, None
        self._reset_undo = None
        while True:
            stream, k, queue = self.stream, self.k, self.queue
            starts = bool(queue) and queue[0].anchor_ns < limit_ns
            until = queue[0].anchor_ns if starts else limit_ns
            j = self._first_at_or_after(stream, k, until)
            ends = not stream.is_hold and j >= stream.count
            j = min(j, stream.count) if not stream.is_hold else j
            if j > k:
                first_ns = self.tick_ns(stream, k) if first_ns is None else first_ns
                last_ns = self.tick_ns(stream, j - 1)
                samples += j - k
            self.k = j
            if ends:
                self._finish_plan(stream)
            elif starts:
                self._start_next()
            else:
                return samples, first_ns, last_ns
