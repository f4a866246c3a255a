"""
When the recorder's run files open and close: a plan starts a run, its tail ends it.

No rclpy: plans and samples are read from their serialized CDR bytes, only as far as needed (the
header stamp of a sample; the start, end and size of a `nav_msgs/Path` plan, without decoding
its poses: a 600 s plan at 1 kHz holds 600 001 of them). See docs/recorder.md for the policy.
"""
import collections
import struct
from dataclasses import dataclass

import numpy as np
from ..stamps import join_ns, NS_PER_S
from .model_parameters import read_model_parameters

LATE_SAMPLE_WAIT_NS = 2_000_000_000


def header_stamp_ns(data):
    """
    Return header.stamp (ns) of serialized bytes that start with a std_msgs/Header, or None.

    None when the bytes are not CDR.
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from('<iI' if data[1] else '>iI', data, 4)
    return join_ns(sec, nanosec)


@dataclass(frozen=True)
class PlanSpan:
    """A plan message's header stamp (t_start, ns), last pose stamp (t_end), frame and size."""

    t_start: int
    t_end: int
    frame_id: str
    poses: int
    step_ns: int = 0    # stamp of the second pose - stamp of the first (0: fewer than 2)

    @property
    def key(self):
        """Return what makes two plan messages the same plan (a latched copy is not a new run)."""
        return (self.t_start, self.t_end, self.frame_id, self.poses)


class _Cdr:
    """
    A little reader of CDR bytes (a memoryview: nothing is copied).

    Alignment is relative to the payload after the 4-byte encapsulation header.
    """

    def __init__(self, data):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise ValueError('not CDR')
        self.data = memoryview(data).cast('B') if not isinstance(data, bytes) else data
        self.endian = '<' if data[1] else '>'

    @staticmethod
    def align(offset, size):
        return 4 + (offset - 4 + size - 1) // size * size

    def uint32(self, offset):
        if offset + 4 > len(self.data):
            raise ValueError('truncated')
        return struct.unpack_from(self.endian + 'I', self.data, offset)[0]

    def stamp(self, offset):
        offset = self.align(offset, 4)
        if offset + 8 > len(self.data):
            raise ValueError('truncated stamp')
        sec, nanosec = struct.unpack_from(self.endian + 'iI', self.data, offset)
        if nanosec >= NS_PER_S:
            raise ValueError(f'nanosec {nanosec} >= 1e9')
        return join_ns(sec, nanosec), offset + 8

    def string(self, offset):
        offset = self.align(offset, 4)
        length = self.uint32(offset)
        end = offset + 4 + length
        if length == 0 or end > len(self.data):
            raise ValueError('bad string')
        return bytes(self.data[offset + 4:end - 1]).decode('utf-8', 'replace'), end

    def pose_stamped(self, offset):
        """Return (stamp ns, offset after) of a geometry_msgs/PoseStamped at offset."""
        stamp, offset = self.stamp(offset)
        _, offset = self.string(offset)
        offset = self.align(offset, 8) + _POSE_BYTES
        if offset > len(self.data):
            raise ValueError('truncated pose')
        return stamp, offset


_POSE_BYTES = 7 * 8   # geometry_msgs/Pose: position x y z, orientation x y z w (float64)


def _uniform_stride(cdr, first, stride, count):
    """
    Return True if the count PoseStamped from offset first on all take stride bytes.

    Vectorized over the frame-id lengths (one strided numpy view: ~1 ms for 600 000 poses).
    Each of these poses starts 8-byte aligned (the previous one ends with a float64), so a pose
    is 8 (stamp) + 4 (length) + L (frame id) bytes, padded to 8, + 56: equal sizes mean
    equal strides, and pose i starts at first + i * stride.
    """
    if stride % 8 or first + count * stride > len(cdr.data):
        return False
    lengths = np.ndarray((count,), dtype=cdr.endian + 'u4', buffer=cdr.data,
                         offset=first + 8, strides=(stride,))
    sizes = (12 + lengths.astype(np.int64) + 7) // 8 * 8 + _POSE_BYTES
    return bool(np.all(sizes == stride)) and bool(np.all(lengths > 0))


def plan_span(data):
    """
    Return the `PlanSpan` of a serialized nav_msgs/Path, or raise ValueError.

    Cheap for any size, without decoding the poses: when the poses from the second on all take
    the same number of bytes (checked over every pose's frame-id length at once, with numpy),
    the last one is read at its offset; otherwise (frame ids of different padded lengths) the
    poses are walked reading only their frame-id lengths (~0.5 us per pose).
    """
    cdr = _Cdr(data)
    t_start, offset = cdr.stamp(4)
    frame_id, offset = cdr.string(offset)
    offset = cdr.align(offset, 4)
    count = cdr.uint32(offset)
    offset += 4
    if count == 0:
        return PlanSpan(t_start, t_start, frame_id, 0)
    t_first, second = cdr.pose_stamped(offset)
    if count == 1:
        return PlanSpan(t_start, t_first, frame_id, 1)
    t_second, third = cdr.pose_stamped(second)
    step = t_second - t_first
    if count == 2:
        return PlanSpan(t_start, t_second, frame_id, 2, step)
    stride = third - second
    if _uniform_stride(cdr, second, stride, count - 1):
        t_end, _ = cdr.pose_stamped(second + (count - 2) * stride)
        return PlanSpan(t_start, t_end, frame_id, count, step)
    data, endian, unpack, end = cdr.data, cdr.endian + 'I', struct.unpack_from, len(cdr.data)
    offset = third
    for _ in range(count - 3):   # to the start of the last pose
        if offset + 12 > end:
            raise ValueError('truncated pose')
        (length,) = unpack(endian, data, offset + 8)   # offset: 8-aligned (see above)
        offset = 4 + (offset + 12 + length - 4 + 7) // 8 * 8 + _POSE_BYTES
    t_end, _ = cdr.pose_stamped(offset)
    return PlanSpan(t_start, t_end, frame_id, count, step)


def plan_first_stamp(data):
    """Return the stamp (ns) of a serialized nav_msgs/Path's first pose, None if it has none."""
    cdr = _Cdr(data)
    _, offset = cdr.stamp(4)
    _, offset = cdr.string(offset)
    offset = cdr.align(offset, 4)
    if cdr.uint32(offset) == 0:
        return None
    return cdr.pose_stamped(offset + 4)[0]


def string_message_text(data):
    """Return the text of a serialized std_msgs/String, or None if the bytes are not one."""
    try:
        cdr = _Cdr(data)
        length = cdr.uint32(4)
        if length == 0 or 8 + length > len(cdr.data):
            return None
        return bytes(cdr.data[8:8 + length - 1]).decode('utf-8')
    except (ValueError, UnicodeDecodeError):
        return None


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
    samples missing before the first recorded one; lost: missing between the first and the
    last recorded one; tail: missing after the last recorded one; why: the reason a run that
    is not complete ended ('' when complete).
    """

    t_start: int
    t_end: int
    period_ns: float
    expected: int
    recorded: int
    head: int
    lost: int
    tail: int
    first_lost: list          # up to 5 (first sample index, count) of the holes
    last_stamp: int           # newest sample stamp within [t_start, t_end], -1 if none
    duplicated: int
    off_grid: int
    why: str

    @property
    def complete(self):
        """Return True if the samples at t_start and t_end (and, with a period, all) are in."""
        if self.expected is None:
            return self.recorded > 0 and self.last_stamp >= self.t_end
        return self.recorded > 0 and self.head == 0 and self.tail == 0

    def _at(self, stamp):
        t_f = (self.t_end - self.t_start) / 1e9
        return f't = {(stamp - self.t_start) / 1e9:.3f} s of {t_f:.3f} s'

    def describe(self):
        """Return one sentence: complete, or incomplete with the counts and where it stopped."""
        of = f' of {self.expected}' if self.expected is not None else ''
        counts = f'{self.recorded}{of} samples recorded'
        if self.complete:
            return f'complete: {counts}'
        if self.recorded == 0:
            return f'incomplete: no sample of the run recorded ({self.why})'
        parts = [f'incomplete: {counts}']
        if self.expected is not None and self.tail:
            last_k = self.expected - 1 - self.tail
            parts.append(f'none after sample {last_k} ({self._at(self.last_stamp)}): '
                         f'{self.why}')
        elif self.expected is None and self.last_stamp < self.t_end:
            parts.append(f'none after {self._at(self.last_stamp)}: {self.why}')
        if self.head:
            parts.append(f'the first {self.head} are missing')
        return '; '.join(parts)

    def describe_lost(self):
        """Return the holes as text, e.g. '3 samples lost in 2 holes (first: samples 10-11)'."""
        holes = ', '.join(f'{k}-{k + n - 1}' if n > 1 else f'{k}' for k, n in self.first_lost)
        return f'{self.lost} samples lost in the run (first holes at samples {holes})'

    def custom_data(self, prefix):
        """Return the report as BagMetadata custom_data entries (str -> str)."""
        def unknown(value):
            return '' if value is None else str(value)
        rate = 1e9 / self.period_ns if self.period_ns else None
        return {
            prefix + 'run': 'complete' if self.complete else 'incomplete',
            prefix + 'run_detail': self.describe(),
            prefix + 'samples_expected': unknown(self.expected),
            prefix + 'samples_recorded': str(self.recorded),
            prefix + 'samples_lost': str(self.lost),
            prefix + 'samples_missing_at_start': str(self.head),
            prefix + 'samples_missing_at_end': str(self.tail),
            prefix + 't_start_ns': str(self.t_start),
            prefix + 't_end_ns': str(self.t_end),
            prefix + 'last_sample_ns': str(self.last_stamp) if self.last_stamp >= 0 else '',
            prefix + 'rate_hz': f'{rate:.12g}' if rate else '',
        }


@dataclass
class Run:
    """
    The run being recorded: its plan key, t_end and when its file closes (ROS time, ns).

    With a period, every sample of the stamp topic is placed on the plan's grid (t_start +
    round(k * period), k < expected): one byte per sample says it was recorded.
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

    def __post_init__(self):
        self.expected = None
        self._seen = None
        if self.period_ns:
            self.expected = int(round((self.t_end - self.t_start) / self.period_ns)) + 1
            self._seen = bytearray(self.expected)

    def set_period(self, period_ns):
        """Give the grid a period found after the run opened (only before any sample)."""
        if self.period_ns or self.recorded or not period_ns:
            return
        self.period_ns = period_ns
        self.__post_init__()

    def note_samples(self, samples):
        """
        Record the samples (serialized, header first) written into the run.

        Returns the holes this reveals, [(first sample index, count)]: samples skipped between
        the newest recorded one and a later one (the stamp topic's samples come in order).
        """
        holes = []
        t_start, t_end, period, seen = self.t_start, self.t_end, self.period_ns, self._seen
        for stamp in map(header_stamp_ns, samples):
            if stamp is None:
                continue
            if stamp > self.last_stamp:
                self.last_stamp = stamp
            if not t_start <= stamp <= t_end:
                continue
            if seen is None:
                self.recorded += 1
                continue
            k = int(round((stamp - t_start) / period))
            if round(k * period) != stamp - t_start or k >= len(seen):
                self.off_grid += 1
                continue
            if seen[k]:
                self.duplicated += 1
                continue
            seen[k] = 1
            self.recorded += 1
            if k > self.last_k + 1 and self.last_k >= 0:
                holes.append((self.last_k + 1, k - self.last_k - 1))
            self.last_k = max(self.last_k, k)
        return holes

    def report(self, why):
        """Return the `RunReport` of what was recorded; why: how it ended if cut short."""
        head = lost = tail = 0
        first_lost = []
        last_in_run = min(self.last_stamp, self.t_end) if self.last_stamp >= self.t_start else -1
        if self._seen is not None:
            seen = bytes(self._seen)
            if self.recorded:
                first = seen.index(1)
                head, tail = first, len(seen) - 1 - self.last_k
                lost = seen.count(0, first, self.last_k + 1)
                k = first
                while len(first_lost) < 5:
                    k = seen.find(0, k, self.last_k + 1)
                    if k < 0:
                        break
                    end = seen.find(1, k, self.last_k + 1)
                    first_lost.append((k, end - k))
                    k = end
                last_in_run = self.t_start + round(self.last_k * self.period_ns)
            else:
                tail = len(seen)
        return RunReport(self.t_start, self.t_end, self.period_ns, self.expected, self.recorded,
                         head, lost, tail, first_lost, last_in_run, self.duplicated,
                         self.off_grid, why)

    def over(self, now, stamped=True):
        """Return True once the tail passed and (if stamped) the sample at t_end is in or late."""
        return now >= self.close_at and (not stamped or self.last_stamp >= self.t_end
                                         or now >= self.close_at + LATE_SAMPLE_WAIT_NS)


class PreRoll:
    """
    Messages received while no run is open, kept for before_s + late_s.

    Samples that overtook the plan message (up to before_s before it), or that a plan message
    delivered late covers (up to late_s later), go into the run it opens.
    """

    def __init__(self, before_s, late_s=0.0):
        self.before_ns = int(before_s * 1e9)
        self.window_ns = int((before_s + late_s) * 1e9)
        self._items = collections.deque()

    def add_many(self, timed_items):
        """Keep (log_time, item) pairs, oldest first; forget what is older than the window."""
        if self.window_ns <= 0 or not timed_items:
            return
        self._items.extend(timed_items)
        horizon = timed_items[-1][0] - self.window_ns
        while self._items and self._items[0][0] < horizon:
            self._items.popleft()

    def kept_from(self):
        """Return the log time (ns) of the oldest message kept, None if none is."""
        return self._items[0][0] if self._items else None

    def take(self, log_time, t_start):
        """
        Return the items of a plan logged at log_time (ns) that starts at t_start, oldest first.

        Those from before_s before the plan message, or before t_start if the plan came later;
        all items are forgotten.
        """
        since = min(log_time, t_start) - self.before_ns
        items = [item for t, item in self._items if t >= since]
        self._items.clear()
        return items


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
