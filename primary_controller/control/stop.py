# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's stop (~/stop): which motion it cuts, at which sample, and the stop it runs.

Pure, as `stream.StreamScheduler`: the session keeps the accepted motions (`Accepted`) and
hands them in with the stamp the stop should take effect at; `cut_point` picks the motion the
stream runs then and the first sample of it not out by then, on its own grid; `stop_samples`
gives the stop from that sample's state (q, q', q'') to rest, eq. (S1)-(S2) of
`core.stopping`, with that state itself as its first sample (the seam rule of the stream: a
plan's first sample takes the place of the sample it starts at), and the torques of eq.
(7)-(13) from the same model; `stop_record` says what a stop did (the `recording.stops`
message the node publishes on ~/stops). `stop_time_refusal`: why a stop_time is too short for
the effort limits at a held state (at configure and at a run-time set).
"""
from dataclasses import dataclass, fields

import numpy as np

from ..core.dynamics import TorqueTerms
from ..core.fast.dynamics import generalized_forces
from ..core.stopping import stop_plan, stop_time_shortfall
from ..recording.stops import StopRecord
from ..stamps import format_ns
from .grid import first_at_or_after, tick_ns
from .plan_request import numbers_text


@dataclass(frozen=True)
class Accepted:
    """A motion handed to the stream: its grid, samples and what the stream held before it."""

    t_start: int           # ns, the stamp of sample 0
    command: int           # the stream command that queued it
    q: np.ndarray          # (N, n)
    dq: np.ndarray         # (N, n)
    ddq: np.ndarray        # (N, n)
    before: tuple          # (generation, q) of the hold it starts from
    is_stop: bool = False  # a stop's deceleration (a second stop lets it run)

    def tick_ns(self, k, period_ns):
        """Return the stamp of sample k (the stream's grid, `grid.tick_ns`)."""
        return tick_ns(self.t_start, k, period_ns)

    def t_end(self, period_ns):
        """Return the stamp of the last sample, ns."""
        return self.tick_ns(len(self.q) - 1, period_ns)


@dataclass(frozen=True)
class StopSamples:
    """A stop as the rows factory takes a plan: samples k = 0..K, the first the cut state."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    terms: TorqueTerms
    duration: float
    notes: tuple


def live(accepted, now_ns, period_ns):
    """Return the accepted motions not finished at now_ns (ns), in start order."""
    return [a for a in accepted if a.t_end(period_ns) >= now_ns]


def cut_point(accepted, at_ns, period_ns):
    """
    Return (motion, k): the motion the stream runs at at_ns and its first sample at or after.

    A motion's first sample takes the place of the last of the one before it (a seam), so at a
    seam the later motion is the one cut. None when no motion runs at at_ns (idle, or only
    motions that start later).
    """
    found = None
    for motion in sorted(accepted, key=lambda a: a.t_start):
        if motion.t_start <= at_ns <= motion.t_end(period_ns):
            found = motion
    if found is None:
        return None
    k = first_at_or_after(found.t_start, period_ns, at_ns)
    return found, min(k, len(found.q) - 1)


def stop_samples(model, q0, dq0, ddq0, stop_time, rate_hz):
    """Return the `StopSamples` from (q0, q'0, q''0) (n,) to rest within stop_time s (S1-S2)."""
    stop = stop_plan(model, q0, dq0, ddq0, stop_time, rate_hz)
    first = [np.asarray(v, dtype=float)[None] for v in (q0, dq0, ddq0)]
    seam = generalized_forces(model, *first)             # the cut sample's own torques
    terms = TorqueTerms(*(np.vstack([getattr(seam, f.name), getattr(stop.terms, f.name)])
                          for f in fields(TorqueTerms)))
    q, dq, ddq = (np.vstack([a, b]) for a, b in zip(first, (stop.q, stop.dq, stop.ddq)))
    return StopSamples(np.concatenate([[0.0], stop.t]), q, dq, ddq, terms, stop.duration,
                       stop.notes)


def stop_time_refusal(model, q, stop_time, rate_hz, where):
    """Return why stop_time s is too short for the effort limits at q (n,), '' when it is not."""
    short = stop_time_shortfall(model, q, stop_time, rate_hz)
    if short is None:
        return ''
    j = short.joint
    return (f'stop_time={stop_time!r}: too short for the effort limits at {where}: a stop from '
            f'the velocity limits in {stop_time:g} s needs |Q| = {short.torque:.6g} at joint '
            f'{model.joint_names[j]!r}, over its effort limit {model.effort[j]:.6g}; the '
            f'shortest that works there is {short.minimum:.6g} s')


def effort_note(model, stop):
    """Return '; ...' naming the stop's largest |Q| over an effort limit, '' when within them."""
    ratio = np.abs(stop.terms.Q) / model.effort
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] <= 1.0:
        return ''
    return (f'; the stop needs |Q| = {abs(stop.terms.Q[k, j]):.6g} at joint '
            f'{model.joint_names[j]!r} at {stop.t[k]:.6g} s, over its effort limit '
            f'{model.effort[j]:.6g}')


def stop_record(motion, k, stop, rest_ns, stop_time, rate_hz, withdrawn):
    """
    Return the `StopRecord` of a stop: motion (`Accepted`) cut at sample k by stop.

    stop: its `StopSamples` (first sample: the cut state), rest_ns its last stamp; motion None:
    idle (nothing cut). withdrawn: the `Accepted` motions it withdrew. stop_time s, rate_hz Hz.
    """
    gone = tuple(int(a.t_start) for a in withdrawn)
    if motion is None:
        return StopRecord(None, None, None, 0.0, float(stop_time), float(rate_hz), withdrawn=gone)
    return StopRecord(int(motion.t_start), int(motion.tick_ns(k, 1e9 / rate_hz)), int(rest_ns),
                      float(stop.duration), float(stop_time), float(rate_hz),
                      *(tuple(float(v) for v in row)
                        for row in (stop.q[0], stop.dq[0], stop.ddq[0], stop.q[-1])), gone)


def withdrawn_text(withdrawn):
    """Return '; N queued motion(s) withdrawn' for a stop's answer ('' for none)."""
    if not withdrawn:
        return ''
    return f'; {withdrawn} queued motion{"s" if withdrawn != 1 else ""} withdrawn'


def already_stopping(motion, period_ns, stop_time, rate_hz):
    """Return (rest ns, answer, record) of a stop asked while a stop runs: its rest, no cut."""
    rest_ns, q_rest = motion.t_end(period_ns), numbers_text(motion.q[-1])
    text = f'already stopping: at rest at {format_ns(rest_ns)} s at q = {q_rest}'
    return rest_ns, text, stop_record(None, 0, None, 0, stop_time, rate_hz, ())
