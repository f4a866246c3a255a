# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The checks of a run's samples that the recorder and compare_run share: holes and jumps.

No rclpy (numpy). A *hole* is samples of the plan's grid missing between two recorded ones
(the one before t_start and the one after t_end included). The controller's stream skips the
samples whose deadline passed more than `max_late_periods` ago after a stall (the stream
process frozen or starved) and goes on at the sample due now: they were never published, so
the publication sequence numbers around the hole have no gap (the recorder sees them); without
them, the receive times of the samples around such a hole are further apart, or closer
together, than their stamps by more than STALL_PERIODS periods (seen: the sample before the
hole delivered at the end of the stall, with the one after it). Samples published and never
recorded (DDS, a queue overflow) are lost: a sequence gap as large as the hole, receive times
as stamped.

A *position jump*: consecutive samples (at most MAX_STEP_PERIODS periods apart: a hole is not
judged by it) whose positions moved more than their velocities allow by the trapezoid rule,
|q[k+1] - q[k] - dt (q'[k] + q'[k+1]) / 2| > JUMP_ABS + JUMP_REL dt (|q'[k]| + |q'[k+1]|) / 2.
The quintic motion of a plan meets it by orders of magnitude (~1e-8 rad at 1 kHz); a stream
that moves where its velocities do not (a plan started from another configuration than the one
the stream held) does not. Units: the joint's (rad, or m for a prismatic joint).
"""
from dataclasses import dataclass

import numpy as np

STALL_PERIODS = 10       # receive spacing beyond what the stamps explain that makes a stall
JUMP_ABS = 1e-6          # rad (m): the jump tolerance's absolute part
JUMP_REL = 0.01          # ... and its part relative to the step the velocities allow
MAX_STEP_PERIODS = 1.5   # consecutive samples further apart than this are not judged
SHOWN_HOLES = 5          # holes named in a text (the first ones)


@dataclass(frozen=True)
class Hole:
    """Samples missing on the grid: first index, count, and the stall (ns) if skipped."""

    first: int
    count: int
    stall_ns: int = 0     # > 0: skipped by the stream after a stall this long; 0: lost (DDS)
    note: str = ''        # what explains it besides the data (compare_run: /diagnostics)

    @property
    def skipped(self):
        """Return True if the stream skipped these samples after a stall."""
        return self.stall_ns > 0

    @property
    def span(self):
        """Return its samples as text, '400-649' (one sample: '400')."""
        last = self.first + self.count - 1
        return f'{self.first}-{last}' if last > self.first else f'{self.first}'


def hole_stall(count, stamp_gap_ns, receive_gap_ns, period_ns, published=None):
    """
    Return the stall (ns) after which the stream skipped a hole of count samples, 0 if lost.

    stamp_gap_ns, receive_gap_ns: from the sample before the hole to the one after it, in
    stamps and in receive times (None: unknown); published: the messages the publisher sent
    between the two (publication sequence numbers; None: unknown). Skipped when fewer were
    published than the hole holds; without sequence numbers, when the two receive times are
    more than STALL_PERIODS periods further apart or closer together than their stamps (the
    stream was silent, then went on: the sample before the hole delivered late, or the ones
    after it). The stall: the longer of the two gaps, less one period.
    """
    if published is not None:
        skipped = published < count
    else:
        skipped = (receive_gap_ns is not None
                   and abs(receive_gap_ns - stamp_gap_ns) > STALL_PERIODS * period_ns)
    if not skipped:
        return 0
    return max(1, int(round(max(stamp_gap_ns, receive_gap_ns or 0) - period_ns)))


def _samples(count):
    return f'{count} sample{"" if count == 1 else "s"}'


def describe_holes(holes):
    """
    Return the holes as text: counts per kind, then where the first ones are.

    E.g. '250 samples skipped after a stall of 351 ms, 11 samples lost (DDS) in 2 holes
    (samples 100-109, 200, 400-649)'.
    """
    parts = []
    skipped = [h for h in holes if h.skipped]
    lost = [h for h in holes if not h.skipped]
    if skipped:
        longest = max(h.stall_ns for h in skipped) / 1e6
        stalls = (f'a stall of {longest:.0f} ms' if len(skipped) == 1
                  else f'{len(skipped)} stalls (the longest {longest:.0f} ms)')
        parts.append(f'{_samples(sum(h.count for h in skipped))} skipped after {stalls}')
    if lost:
        where = f' in {len(lost)} holes' if len(lost) > 1 else ''
        parts.append(f'{_samples(sum(h.count for h in lost))} lost (DDS){where}')
    shown = ', '.join(h.span for h in holes[:SHOWN_HOLES])
    more = ', ...' if len(holes) > SHOWN_HOLES else ''
    which = 'sample' if len(holes) == 1 and holes[0].count == 1 else 'samples'
    return f'{", ".join(parts)} ({which} {shown}{more})'


def holes_text(holes, limit=SHOWN_HOLES):
    """Return the first holes with their kind, e.g. '400-649 skipped (stall 351 ms), 700 lost'."""
    return ', '.join(f'{h.span} skipped (stall {h.stall_ns / 1e6:.0f} ms)' if h.skipped
                     else f'{h.span} lost' for h in holes[:limit])


@dataclass(frozen=True)
class Jump:
    """A position jump between two consecutive samples (see the module docstring)."""

    joint: str
    sample: int          # grid index of the later sample
    t_s: float           # its time from t_start, s
    q0: float
    q1: float
    dq0: float
    dq1: float
    dt_s: float

    @property
    def allowed(self):
        """Return the step the velocities allow (trapezoid rule)."""
        return self.dt_s * (self.dq0 + self.dq1) / 2

    @property
    def tolerance(self):
        """Return how far from the allowed step the positions may move."""
        return JUMP_ABS + JUMP_REL * self.dt_s * (abs(self.dq0) + abs(self.dq1)) / 2

    def describe(self, unit=''):
        """Return one sentence naming the joint, the sample, the jump and what was allowed."""
        u = f' {unit}' if unit else ''
        return (f'position jump of {self.joint} at sample {self.sample} (t = {self.t_s:.3f} s): '
                f'q {self.q0:.6g} -> {self.q1:.6g}{u} in {self.dt_s * 1e3:.6g} ms, where its '
                f'velocities {self.dq0:.6g} -> {self.dq1:.6g}{u + "/s" if u else ""} allow a '
                f'step of {self.allowed:.6g}{u} within {self.tolerance:.3g}{u}')


def find_jumps(t_ns, q, dq, period_ns, t_start, t_end, names):
    """
    Return (samples with a position jump, the first `Jump` or None) of consecutive samples.

    t_ns (m,) stamps in receive order, q, dq (m, n); a pair is judged when its later sample
    is within [t_start, t_end] (ns) and the two are more than 0 and at most MAX_STEP_PERIODS
    periods (period_ns) apart; pairs with a value that is not finite are not judged.
    """
    if len(t_ns) < 2 or not q.shape[1] or not period_ns:
        return 0, None
    t_ns = np.asarray(t_ns, dtype=np.int64)
    dt = np.diff(t_ns)
    later = t_ns[1:]
    judged = (later >= t_start) & (later <= t_end) & (dt > 0) & (dt <= MAX_STEP_PERIODS
                                                                 * period_ns)
    dt_s = (dt * 1e-9)[:, None]
    with np.errstate(all='ignore'):
        speed = (np.abs(dq[1:]) + np.abs(dq[:-1])) / 2
        off = np.abs(q[1:] - q[:-1] - dt_s * (dq[1:] + dq[:-1]) / 2)
        bad = (off > JUMP_ABS + JUMP_REL * dt_s * speed) & np.isfinite(speed)
    bad &= judged[:, None]
    rows = np.flatnonzero(bad.any(axis=1))
    if not len(rows):
        return 0, None
    i = int(rows[0])
    j = int(np.flatnonzero(bad[i])[0])
    sample = int(round((int(later[i]) - t_start) / period_ns))
    first = Jump(names[j], sample, (int(later[i]) - t_start) / 1e9, float(q[i, j]),
                 float(q[i + 1, j]), float(dq[i, j]), float(dq[i + 1, j]), float(dt_s[i, 0]))
    return len(rows), first
