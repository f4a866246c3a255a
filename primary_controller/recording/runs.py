"""
When the recorder's runs start and end: a plan starts a run, its tail ends it; the pre-roll.

No rclpy: plans and samples are read from their serialized CDR bytes by `cdr` (the header stamp
of a sample; the span of a `nav_msgs/Path` plan without decoding its poses). Here: the policy
(`RunSplitter`, `Run` and its `RunReport`, `PreRoll`). See docs/recorder.md for the rules.
"""
import collections
import operator
from dataclasses import dataclass

from .cdr import header_stamp_ns, string_message_text
from .model_parameters import read_model_parameters

LATE_SAMPLE_WAIT_NS = 2_000_000_000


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
        since = min(log_time, t_start) - self.before_ns
        time_of = self.log_time
        items = [item for item in self._items if time_of(item) >= since]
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
