# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
When the recorder's runs start and end: a plan starts a run, its tail ends it; the pre-roll.

No rclpy: plans and samples are read from their serialized CDR bytes by `cdr` (the header stamp
of a sample; the span of a `nav_msgs/Path` plan without decoding its poses). Here: the policy
(`RunSplitter`, `Run` and its `RunReport`, `PreRoll`). See docs/recorder.md for the rules.
"""
import bisect
import collections
import dataclasses
import operator
from dataclasses import dataclass, field

import numpy as np

from .cdr import header_stamp_ns, joint_motion, joint_state_layout, string_message_text
from .model_parameters import read_model_parameters
from .run_checks import (describe_holes, find_jumps, Hole, hole_stall, holes_text, Jump,
                         SHOWN_HOLES)

LATE_SAMPLE_WAIT_NS = 2_000_000_000
MOTION_BLOCK = 200   # samples judged for position jumps at once (0.2 s at 1 kHz)
MAX_OFF_STAMPS = 100_000   # off-grid stamps kept per run (a stop re-places them on its grid)


def model_rate_hz(data):
    """
    Return rate_hz of a serialized ~/model_parameters message (std_msgs/String, YAML), or None.

    The controller publishes it latched; its samples are stamped t_start + round(k * 1e9 / rate).
    """
    text = string_message_text(data)
    if text is None:
        return None
    try:
        return read_model_parameters(text).rate_hz
    except ValueError:
        return None


def plan_period_ns(span, rate_hz=None):
    """
    Return the sample period (ns, float) of a plan's grid, or None if it is not known.

    From rate_hz when t_end is on its grid (t_start + round(k * 1e9 / rate_hz)); else from the
    plan itself when it holds one pose per sample (its first step times poses - 1 is t_end -
    t_start); else None.
    """
    duration = span.t_end - span.t_start
    if rate_hz:
        period = 1e9 / rate_hz
        if round(round(duration / period) * period) == duration:
            return period
    if span.poses > 1 and span.step_ns > 0 and span.step_ns * (span.poses - 1) == duration:
        return float(span.step_ns)
    return None


@dataclass
class RunReport:
    """
    What a run file holds of its plan's samples (the stamp topic), written when it closes.

    expected: samples of the plan (None when the period is unknown); recorded: distinct samples
    on the plan's grid (all stamps within [t_start, t_end] when the period is unknown); head:
    samples missing before the first recorded one (unless the sample before the run and the
    first one show the stream skipped them after a stall: `Run.note_previous`, then a hole);
    lost: missing between the first and the last recorded one, in holes (`run_checks.Hole`:
    skipped by the stream after a stall, or lost); tail: missing after the last recorded one;
    jumps: samples whose positions jump (`run_checks.find_jumps`), first_jump the first; why:
    the reason a run that is not complete ended ('' when complete). A run a stop cut
    (`Run.stop`): stopped_at the cut stamp, t_end its rest (the samples expected end there),
    planned_t_end the plan's.
    """

    t_start: int
    t_end: int
    period_ns: float
    expected: int
    recorded: int
    head: int
    lost: int
    tail: int
    holes: list               # every `Hole` between the first and the last recorded sample
    last_stamp: int           # newest sample stamp within [t_start, t_end], -1 if none
    duplicated: int
    off_grid: int
    why: str
    jumps: int = 0
    first_jump: Jump = None
    stopped_at: int = None
    planned_t_end: int = None

    @property
    def complete(self):
        """Return True if every sample is in (without a period: those at t_start and t_end)."""
        if self.expected is None:
            return self.recorded > 0 and self.last_stamp >= self.t_end
        return self.recorded > 0 and self.head == 0 and self.tail == 0 and self.lost == 0

    @property
    def state(self):
        """Return 'complete', 'stopped' (complete to a stop's rest), 'incomplete' or 'failed'."""
        if not self.complete:
            return 'incomplete'
        return 'failed' if self.jumps else 'complete' if self.stopped_at is None else 'stopped'

    @property
    def skipped(self):
        """Return the samples of the holes the stream skipped after a stall."""
        return sum(h.count for h in self.holes if h.skipped)

    @property
    def first_lost(self):
        """Return [(first sample index, count)] of the first holes (up to SHOWN_HOLES)."""
        return [(h.first, h.count) for h in self.holes[:SHOWN_HOLES]]

    def _at(self, stamp):
        t_f = (self.t_end - self.t_start) / 1e9
        return f't = {(stamp - self.t_start) / 1e9:.3f} s of {t_f:.3f} s'

    def describe_stop(self):
        """Return where a stop cut the run and came to rest ('' if none did)."""
        if self.stopped_at is None:
            return ''
        planned = (self.planned_t_end - self.t_start) / 1e9
        return (f'stopped at t = {(self.stopped_at - self.t_start) / 1e9:.3f} s of the planned '
                f'{planned:.3f} s, at rest at t = {(self.t_end - self.t_start) / 1e9:.3f} s')

    def describe(self):
        """Return one sentence: complete, or incomplete or failed with what is wrong where."""
        of = f' of {self.expected}' if self.expected is not None else ''
        counts = f'{self.recorded}{of} samples recorded'
        if self.state == 'complete':
            return f'complete: {counts}'
        if self.state == 'stopped':
            return f'{self.describe_stop()}: {counts} (to the rest)'
        if self.recorded == 0:
            return f'incomplete: no sample of the run recorded ({self.why})'
        parts = [f'{self.state}: {counts}'] + ([self.describe_stop()] if self.stopped_at else [])
        if self.holes:
            parts.append(describe_holes(self.holes))
        if self.expected is not None and self.tail:
            last_k = self.expected - 1 - self.tail
            parts.append(f'none after sample {last_k} ({self._at(self.last_stamp)}): '
                         f'{self.why}')
        elif self.expected is None and self.last_stamp < self.t_end:
            parts.append(f'none after {self._at(self.last_stamp)}: {self.why}')
        if self.head:
            parts.append(f'the first {self.head} are missing')
        if self.first_jump is not None:
            parts.append(self.describe_jumps())
        return '; '.join(parts)

    def describe_lost(self):
        """Return the holes as text, e.g. '3 samples lost (DDS) in 2 holes (samples 10-11, 20)'."""
        return describe_holes(self.holes)

    def describe_jumps(self):
        """Return the first position jump as text, and how many samples jump if several."""
        more = f' ({self.jumps} samples with a position jump)' if self.jumps > 1 else ''
        return self.first_jump.describe() + more

    def custom_data(self, prefix):
        """Return the report as BagMetadata custom_data entries (str -> str)."""
        def unknown(value):
            return '' if value is None else str(value)
        rate = 1e9 / self.period_ns if self.period_ns else None
        return {
            prefix + 'run': self.state,
            prefix + 'run_detail': self.describe(),
            prefix + 'samples_expected': unknown(self.expected),
            prefix + 'samples_recorded': str(self.recorded),
            prefix + 'samples_lost': str(self.lost - self.skipped),
            prefix + 'samples_skipped': str(self.skipped),
            prefix + 'stalls': str(sum(1 for h in self.holes if h.skipped)),
            prefix + 'holes': holes_text(self.holes),
            prefix + 'samples_missing_at_start': str(self.head),
            prefix + 'samples_missing_at_end': str(self.tail),
            prefix + 'position_jumps': str(self.jumps),
            prefix + 'position_jump': '' if self.first_jump is None else self.describe_jumps(),
            prefix + 't_start_ns': str(self.t_start),
            prefix + 't_end_ns': str(self.t_end),
            prefix + 'last_sample_ns': str(self.last_stamp) if self.last_stamp >= 0 else '',
            prefix + 'rate_hz': f'{rate:.12g}' if rate else '',
            prefix + 'stopped_at_ns': '' if self.stopped_at is None else str(self.stopped_at),
            prefix + 'planned_t_end_ns': str(self.planned_t_end or self.t_end),
        }


@dataclass
class Run:
    """
    The run being recorded: its plan key, t_end and when its file closes (ROS time, ns).

    With a period, every sample of the stamp topic is placed on the plan's grid (t_start +
    round(k * period), k < expected): one byte per sample says it was recorded; a hole is
    classified when the sample after it comes (`run_checks.hole_stall`, from the publication
    sequence numbers or the receive times); the samples before the run's first one are when
    the recorder gave the stream's sample before the run (`note_previous`).
    The positions and velocities of the samples (the one just before t_start included) are
    checked for jumps in blocks of MOTION_BLOCK samples (`run_checks.find_jumps`).
    A stop that cut the motion (`stop`) ends the run at the stop's rest: the samples after the
    cut are on the stop's grid (cut + round(j * period)).
    """

    key: tuple
    t_end: int
    close_at: int
    t_start: int = 0
    period_ns: float = None
    last_stamp: int = -1   # newest sample stamp written into the run
    recorded: int = 0
    duplicated: int = 0
    off_grid: int = 0
    last_k: int = -1
    # (stamp, received, sequence) of the stamp topic's sample before the run (note_previous)
    _previous: tuple = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.expected = None
        self._seen = None
        self._newest = (None, None)   # (receive time ns, sequence number) of the newest sample
        self._next = None             # stamp of the first grid sample after the newest one
        self._next_k = 0              # ... and its index
        self._noted = []              # the holes found, in order of first sample
        self._cut = None              # (stamp, index) of the sample a stop cut the motion at
        self._off_stamps = []         # stamps noted off the grid (a stop's grid may hold them)
        self.stopped_at = getattr(self, 'stopped_at', None)    # kept by set_period
        self.planned_t_end = getattr(self, 'planned_t_end', None)
        self.motion = _MotionCheck(self)
        if self.period_ns:
            self.expected = int(round((self.t_end - self.t_start) / self.period_ns)) + 1
            if self.stopped_at is not None:
                k = int(round((self.stopped_at - self.t_start) / self.period_ns))
                self._cut = (self.stopped_at, k)
                self.expected = k + int(round((self.t_end - self.stopped_at) / self.period_ns)) + 1
            self._seen = bytearray(self.expected)

    def _tick(self, k):
        """Return the stamp of grid sample k (after a stop's cut: on the stop's grid), ns."""
        cut = self._cut
        if cut is None or k <= cut[1]:
            return self.t_start + round(k * self.period_ns)
        return cut[0] + round((k - cut[1]) * self.period_ns)

    def _anchor(self, stamp):
        """Return (stamp, index) of the grid's anchor for a stamp: t_start, or a stop's cut."""
        cut = self._cut
        return (self.t_start, 0) if cut is None or stamp <= cut[0] else cut

    def stop(self, cut_ns, rest_ns, close_at):
        """
        End the run at a stop's rest: cut at cut_ns, at rest at rest_ns, closed at close_at (ns).

        The samples expected are those up to the cut on the plan's grid, then the stop's (on
        its own grid from the cut); samples noted after the cut stay where both grids agree.
        """
        if self.stopped_at is not None or not self.t_start <= cut_ns <= self.t_end:
            return
        old_seen, old_tick = self._seen, self._tick
        self.stopped_at, self.planned_t_end = cut_ns, self.t_end
        self.t_end, self.close_at = rest_ns, close_at
        if old_seen is None:
            return
        old = [old_tick(k) for k in range(len(old_seen))] if old_seen.count(1) else []
        k_cut = int(round((cut_ns - self.t_start) / self.period_ns))
        self._cut = (cut_ns, k_cut)
        self.expected = k_cut + int(round((rest_ns - cut_ns) / self.period_ns)) + 1
        self._seen = bytearray(self.expected)
        for k in range(min(len(old_seen), self.expected)):
            self._seen[k] = old_seen[k] and old[k] == self._tick(k)
        for stamp in [t for t in self._off_stamps if t > cut_ns]:   # on the stop's grid?
            k = k_cut + int(round((stamp - cut_ns) / self.period_ns))
            if k < self.expected and self._tick(k) == stamp:
                self.off_grid -= 1
                self._seen[k] = 1
        self.recorded = self._seen.count(1)
        self.last_k = self._seen.rfind(1)
        self._noted = [dataclasses.replace(h, count=min(h.count, self.expected - h.first))
                       for h in self._noted if h.first < self.expected]
        if self._next is not None and self._next_k > k_cut:
            self._next = self._tick(self._next_k)

    def set_period(self, period_ns):
        """Give the grid a period found after the run opened (only before any sample)."""
        if self.period_ns or self.recorded or not period_ns:
            return
        self.period_ns, motion, newest = period_ns, self.motion, self._newest
        self.__post_init__()
        self.motion, self._newest = motion, newest   # the samples before t_start still count

    def note_previous(self, stamp, received=None, sequence=None):
        """
        Give the stamp topic's newest sample taken before the run began (not written into it).

        stamp, received (ns; None: unknown), its publication sequence number (None: unknown).
        It bounds the samples missing before the run's first one: when it and the first one say
        the stream skipped them after a stall (`run_checks.hole_stall`), they are a hole the
        stream skipped, not samples the run merely lacks (its head). Only before any sample,
        and only for a sample before t_start.
        """
        if self.last_stamp < 0 and stamp is not None and stamp < self.t_start:
            self._previous = (stamp, received, sequence)

    def note_samples(self, samples, received=None, sequence=None):
        """
        Record the samples (serialized JointStates) written into the run.

        received: their receive times (ns), sequence: their publication sequence numbers
        (None: unknown, or several publishers). Returns the holes this reveals, [`Hole`]: the
        run's samples between the newest sample so far (one before t_start included) and a
        newer one, classified by `run_checks.hole_stall` (the stamp topic's samples come in
        order; samples received later than older ones fill holes, they open none).
        """
        holes = []
        t_start, t_end, period, seen = self.t_start, self.t_end, self.period_ns, self._seen
        self.motion.add(samples)
        unknown = [None] * len(samples)
        for stamp, when, seq in zip(map(header_stamp_ns, samples), received or unknown,
                                    sequence or unknown):
            if stamp is None:
                continue
            if stamp == self._next and self._next_k < len(seen):
                # The next sample of the grid, the usual case: in order, no hole, not seen yet.
                k = self._next_k
                seen[k] = 1
                self.recorded += 1
                self.last_k, self.last_stamp, self._newest = k, stamp, (when, seq)
                self._next, self._next_k = self._tick(k + 1), k + 1
                continue
            newest = stamp > self.last_stamp
            if newest:
                # A hole only if grid samples of the run lie between (none up to the next one).
                if (seen is not None and stamp >= t_start and self.last_stamp <= t_end
                        and (self._next is None or stamp > self._next)):
                    hole = self._hole_before(stamp, when, seq)
                    if hole is not None:
                        holes.append(hole)
                self.last_stamp, self._newest, self._next = stamp, (when, seq), None
            if not t_start <= stamp <= t_end:
                continue
            if seen is None:
                self.recorded += 1
                continue
            anchor, k0 = self._anchor(stamp)
            k = k0 + int(round((stamp - anchor) / period))
            at = self._tick(k)
            if at != stamp or k >= len(seen):
                self.off_grid += 1
                if len(self._off_stamps) < MAX_OFF_STAMPS:
                    self._off_stamps.append(stamp)
                if newest:   # the first grid sample after it
                    self._next_k = k + 1 if at < stamp else k
                    self._next = self._tick(self._next_k)
                continue
            if seen[k]:
                self.duplicated += 1
                continue
            seen[k] = 1
            self.recorded += 1
            self.last_k = max(self.last_k, k)
            if newest:
                self._next, self._next_k = self._tick(k + 1), k + 1
        return holes

    def _grid_index(self, stamp, after):
        """Return the grid index of the sample at stamp, or of the one after (before) it."""
        anchor, k0 = self._anchor(stamp)
        k = k0 + int(round((stamp - anchor) / self.period_ns))
        at = self._tick(k)
        return k + 1 if after and at < stamp else k - 1 if not after and at > stamp else k

    def _hole_before(self, stamp, received, seq):
        """
        Return the `Hole` of the run's samples between the newest one and stamp, or None.

        Before the run's first sample: the samples before it, from the sample note_previous
        gave, if the stream skipped them after a stall (else None: the head of the report).
        """
        before = self.last_stamp >= 0
        if not before and self._previous is None:
            return None
        last_stamp, newest_received, newest_seq = (
            (self.last_stamp,) + self._newest if before else self._previous)
        first = max(self._grid_index(last_stamp, False) + 1, 0)
        last = min(self._grid_index(stamp, True) - 1, self.expected - 1)
        if last < first:
            return None
        published = (seq - newest_seq - 1 if seq is not None and newest_seq is not None
                     and seq > newest_seq else None)
        gap = received - newest_received if received and newest_received else None
        hole = Hole(first, last - first + 1,
                    hole_stall(last - first + 1, stamp - last_stamp, gap, self.period_ns,
                               published))
        if not before and not hole.skipped:
            return None
        self._noted.append(hole)
        return hole

    def _missing(self, seen):
        """
        Return (head, holes, tail) of the samples seen lacks, with the noted holes' kinds.

        Missing samples at the start (end) that no noted hole covers, i.e. none came before
        (after) them, are the head (tail); the others are holes (`Hole`).
        """
        noted, holes, head, tail = self._noted, [], 0, 0
        starts = [h.first for h in noted]
        k = seen.find(0)
        while k >= 0:
            end = seen.find(1, k)
            end = len(seen) if end < 0 else end
            i = bisect.bisect_right(starts, k) - 1    # the noted hole it is (part of), if any
            hole = noted[i] if i >= 0 and k < starts[i] + noted[i].count else None
            if hole is None and k == 0:
                head = end
            elif hole is None and end == len(seen):
                tail = end - k
            else:
                holes.append(Hole(k, end - k, 0 if hole is None else hole.stall_ns))
            k = seen.find(0, end)
        return head, holes, tail

    def report(self, why):
        """Return the `RunReport` of what was recorded; why: how it ended if cut short."""
        head = tail = 0
        holes = []
        last_in_run = min(self.last_stamp, self.t_end) if self.last_stamp >= self.t_start else -1
        if self._seen is not None:
            if self.recorded:
                head, holes, tail = self._missing(bytes(self._seen))
                last_in_run = self._tick(self.last_k)
            else:
                tail = len(self._seen)
        jumps, first_jump = self.motion.result()
        return RunReport(self.t_start, self.t_end, self.period_ns, self.expected, self.recorded,
                         head, sum(h.count for h in holes), tail, holes, last_in_run,
                         self.duplicated, self.off_grid, why, jumps, first_jump,
                         self.stopped_at, self.planned_t_end)

    def over(self, now, stamped=True):
        """Return True once the tail passed and (if stamped) the sample at t_end is in or late."""
        return now >= self.close_at and (not stamped or self.last_stamp >= self.t_end
                                         or now >= self.close_at + LATE_SAMPLE_WAIT_NS)


class _MotionCheck:
    """
    The position-jump check of a run's samples, in blocks (numpy's cost per call is paid once).

    Samples are kept (references) until MOTION_BLOCK are pending or the report is made, then
    read at once (`cdr.joint_motion`) and judged with the last sample of the previous block.
    """

    def __init__(self, run):
        self.run = run
        self.pending = []
        self.layout = None      # the `cdr.JointStateLayout` of the last block
        self.last = None        # (stamp, q, dq) of the last sample judged, as 1-row arrays
        self.jumps, self.first = 0, None

    def add(self, samples):
        """Keep samples (serialized JointStates, in receive order) for the next block."""
        self.pending += samples
        if len(self.pending) >= MOTION_BLOCK:
            self.check()

    def check(self):
        """Judge the pending samples."""
        samples, self.pending = self.pending, []
        run = self.run
        if not samples or not run.period_ns:
            return
        try:   # each block in the layout of its first sample (the stream's: all the same)
            layout = joint_state_layout(samples[0])
        except (ValueError, UnicodeDecodeError):
            layout = None
        if self.layout is None or layout is None or layout.names != self.layout.names:
            self.last = None
        self.layout = layout
        if layout is None or layout.velocity is None or not layout.joints:
            return                                  # no joints or velocities: nothing to judge
        motion = joint_motion(samples, layout)
        t, q, dq = motion.stamps, motion.q, motion.dq
        if self.last is not None:
            t, q, dq = (np.concatenate([a, b]) for a, b in zip(self.last, (t, q, dq)))
        self.last = (t[-1:], q[-1:], dq[-1:])
        jumps, first = find_jumps(t, q, dq, run.period_ns, run.t_start, run.t_end,
                                  motion.layout.names)
        self.jumps += jumps
        self.first = self.first or first

    def result(self):
        """Return (samples with a jump, the first `Jump`), the pending samples judged."""
        self.check()
        return self.jumps, self.first


class PreRoll:
    """
    Messages received while no run is open, kept for before_s + late_s.

    Samples that overtook the plan message (up to before_s before it), or that a plan message
    delivered late covers (up to late_s later), go into the run it opens. The items are kept
    as they are given; log_time(item) is an item's log time (ns).
    """

    def __init__(self, before_s, late_s=0.0, log_time=operator.itemgetter(0)):
        self.before_ns = int(before_s * 1e9)
        self.window_ns = int((before_s + late_s) * 1e9)
        self.log_time = log_time
        self._items = collections.deque()

    def add_many(self, items):
        """Keep items, oldest first; forget what is older than the window."""
        if self.window_ns <= 0 or not items:
            return
        self._items.extend(items)
        log_time, kept = self.log_time, self._items
        horizon = log_time(items[-1]) - self.window_ns
        while kept and log_time(kept[0]) < horizon:
            kept.popleft()

    def kept_from(self):
        """Return the log time (ns) of the oldest message kept, None if none is."""
        return self.log_time(self._items[0]) if self._items else None

    def take(self, log_time, t_start):
        """
        Return the items of a plan logged at log_time (ns) that starts at t_start, oldest first.

        Those from before_s before the plan message, or before t_start if the plan came later;
        all items are forgotten.
        """
        return self.take_with_previous(log_time, t_start)[0]

    def take_with_previous(self, log_time, t_start, wanted=None):
        """
        Return (`take`'s items, the newest item kept from before them for which wanted(item)).

        The previous item: None without wanted, or when none is kept (the window is before_s +
        late_s long).
        """
        since = min(log_time, t_start) - self.before_ns
        time_of = self.log_time
        items = [item for item in self._items if time_of(item) >= since]
        previous = None
        if wanted is not None:
            previous = next((item for item in reversed(self._items)
                             if time_of(item) < since and wanted(item)), None)
        self._items.clear()
        return items, previous

    def newest(self, wanted):
        """Return the newest item kept for which wanted(item), or None."""
        return next((item for item in reversed(self._items) if wanted(item)), None)


class RunSplitter:
    """
    Per-run policy.

    A new plan whose last sample is still ahead starts a run, and so does one delivered late
    whose samples were kept; the run ends `tail_s` after t_end, once the sample at t_end is in
    (or LATE_SAMPLE_WAIT_NS later).
    """

    def __init__(self, tail_s):
        self.tail_ns = int(tail_s * 1e9)
        self.last_key = None

    def new_run(self, span, now, period_ns=None, kept_from=None):
        """
        Return (the `Run` that span, a PlanSpan, starts at now (ns), a note), or (None, why not).

        why not: '' for a copy of the last plan. A plan that arrives after its end starts a run
        only if the messages kept while no run was open reach back to its start (kept_from, the
        oldest one's log time): the middleware delivered it late, and the note says so; else it
        is the latched plan of a motion that ended before. period_ns: the sample period of the
        plan's grid (`plan_period_ns`), None if unknown.
        """
        if span.key == self.last_key:
            return None, ''
        self.last_key = span.key
        note = ''
        if span.t_end <= now:
            if kept_from is None or kept_from > span.t_start:
                return None, f'plan with t_end {span.t_end} already over; not a new run'
            note = (f'plan with t_end {span.t_end} arrived {(now - span.t_end) * 1e-9:.3f} s '
                    'after its end (delivered late): its run is made from the messages kept '
                    'since its start')
        return Run(span.key, span.t_end, span.t_end + self.tail_ns, span.t_start,
                   period_ns), note
