# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What the controller knows of its stream process: stalls, skipped samples, what it holds.

No rclpy and no clock of its own: the controller's watchdog thread calls `check` with the
monotonic time and the stream's last tick (`StreamStatus.last_tick_ns`, CLOCK_MONOTONIC); the
stream's events (`stream_protocol.Held`, `Skipped`) go to `on_held` and `on_skipped`. Each
returns what is worth saying on /diagnostics, so that the rules are tested on a fake clock:

- a stall: no tick for longer than stall_s (the process frozen, killed by SIGSTOP, or starved):
  `check` says it once when it starts ("stream stalled for N ms since ..."), `stalled` gives the
  reason plans are refused meanwhile, and `check` says when ticks come back (the stall's length,
  how many stalls so far, the longest);
- skipped samples (the stream did not replay what a stall made late): how many, after how long;
- the configuration the stream holds, with the id of the command that made it (generation):
  the controller plans from it, not from its own belief.
"""
import threading
from dataclasses import dataclass, field

import numpy as np


@dataclass
class StallReport:
    """A change of the stream's health: started (a stall began) or ended (ticks came back)."""

    started: bool
    since_ns: int        # CLOCK_MONOTONIC time of the last tick before the stall
    duration_ns: int     # how long the stall has lasted (started) or lasted (ended)
    stalls: int          # stalls so far, this one included once it ended
    longest_ns: int      # the longest stall so far


@dataclass
class StreamHealth:
    """Stall, skip and hold bookkeeping of one stream process (thread-safe)."""

    stall_ns: int
    q: np.ndarray                    # what the stream holds (rad or m), from its Held events
    generation: int = 0              # the command id that made that hold (0: the first one)
    stalls: int = 0
    longest_ns: int = 0
    skipped: int = 0                 # samples skipped after stalls
    skips: int = 0
    stalled_since_ns: int = None     # CLOCK_MONOTONIC ns of the last tick, while stalled
    lock: threading.Condition = field(default_factory=threading.Condition, repr=False)

    def check(self, now_ns, last_tick_ns):
        """Return a `StallReport` when a stall starts or ends at now_ns, else None."""
        if not last_tick_ns:          # not ticking yet
            return None
        with self.lock:
            age = now_ns - last_tick_ns
            if self.stalled_since_ns is None:
                if age <= self.stall_ns:
                    return None
                self.stalled_since_ns = last_tick_ns
                return StallReport(True, last_tick_ns, age, self.stalls, self.longest_ns)
            if last_tick_ns == self.stalled_since_ns:
                return None
            duration = last_tick_ns - self.stalled_since_ns
            self.stalls += 1
            self.longest_ns = max(self.longest_ns, duration)
            since, self.stalled_since_ns = self.stalled_since_ns, None
            return StallReport(False, since, duration, self.stalls, self.longest_ns)

    def stalled(self, now_ns):
        """Return for how long (ns) the stream has not ticked at now_ns while stalled, else 0."""
        with self.lock:
            return 0 if self.stalled_since_ns is None else now_ns - self.stalled_since_ns

    def on_skipped(self, samples):
        """Count samples the stream skipped after a stall."""
        with self.lock:
            self.skipped += samples
            self.skips += 1

    def on_held(self, q, generation):
        """Take what the stream holds from now on, and the command that made it."""
        with self.lock:
            self.q = np.array(q, dtype=float)
            self.generation = generation
            self.lock.notify_all()

    def held(self, generation, timeout_s):
        """
        Return (q, generation) of the stream's hold, waiting up to timeout_s for `generation`.

        A plan's hold is reported at its first sample, a period after the plan's last one:
        asked in between, the stream's own report is waited for, not assumed.
        """
        with self.lock:
            self.lock.wait_for(lambda: self.generation >= generation, timeout_s)
            return self.q.copy(), self.generation

    def figures(self):
        """Return the figures for /diagnostics: stalls, the longest (ms), skipped samples."""
        with self.lock:
            return {'stalls': self.stalls, 'longest_stall_ms': self.longest_ns * 1e-6,
                    'skipped_samples': self.skipped, 'skips': self.skips}
