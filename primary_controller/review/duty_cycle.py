# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The duty cycle of `size_motors`: recorded runs read into one cycle of joint-state samples.

`read_run_file` reads a run file's robot (`RunSamples`: its model's joints and motor inertias,
its runs, every joint-state sample once by stamp, and q'' where ~/dynamics recorded it);
`build_cycle` puts the files together (`Cycle`): from the first run's start to the last run's
end (or --cycle S s, the last pose held after it), each stamp once, a gap in the files held at
the sample before it (a gap where the arm moves is an incomplete run), q'' differentiated from
q' where a sample has none. Whatever is unusable is `BadRuns`, one line. The run files are
read through `run_file` (its topic names, its rule for what a run is, its recorded model).
"""
from dataclasses import dataclass

import numpy as np

from ..core.drives import AT_REST, hold_gaps
from .arrays import header_stamps, joint_columns
from .run_file import (bag_file, choose_namespace, DYNAMICS, JOINT_STATES, load_run,
                       RobotChoiceError, robot_topics, run_spans, RunFile, RunFileError)

MCAP_MAGIC = b'\x89MCAP0\r\n'
MAX_STEP_PERIODS = 1.5      # a step between samples longer than this many periods is a gap


class BadRuns(ValueError):
    """The runs cannot make a duty cycle; the message is the one line to print."""


# ------------------------------------------------------------------------------ the run files

@dataclass(frozen=True)
class RunSamples:
    """A run file's robot: its model, runs and every joint-state sample, by stamp."""

    path: str
    joint_names: tuple
    motor_inertias: np.ndarray      # (n,) kg m^2 the model adds to A_ii (0: none)
    rate_hz: float
    runs: tuple                     # ((t_start, t_end) ns, ...) of its plans
    stamps_ns: np.ndarray           # (M,) int64, increasing, each once
    q: np.ndarray                   # (M, n) in joint_names order
    dq: np.ndarray
    Q: np.ndarray
    ddq: np.ndarray                 # (M, n) recorded on ~/dynamics; NaN where not


def _open_mcap(path):
    """Return the run file a command line names (bag directory: its file); BadRuns if none."""
    try:
        path = bag_file(path)
        with open(path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
    except RunFileError as exc:
        raise BadRuns(str(exc)) from None
    except OSError as exc:
        raise BadRuns(f'{path}: cannot read the run file: {exc.strerror or exc}') from None
    if head != MCAP_MAGIC:
        raise BadRuns(f'{path}: not an MCAP file (it starts with {head[:8]!r})')
    return path


def _by_stamp(msgs):
    """Return the messages (log time, msg) by header stamp, each stamp once (the first)."""
    stamps = header_stamps([m for _, m in msgs])
    _, first = np.unique(stamps, return_index=True)
    return stamps[first], [msgs[i][1] for i in first]


def _recorded_ddq(dyn_msgs, stamps, joint_names):
    """Return q'' (M, n) at stamps (M,) from ~/dynamics messages, NaN where a sample has none."""
    out = np.full((len(stamps), len(joint_names)), np.nan)
    dyn_stamps, dyn = _by_stamp(dyn_msgs)
    rows = np.searchsorted(stamps, dyn_stamps)
    for row, stamp, msg in zip(rows, dyn_stamps, dyn):
        cols = joint_columns(msg.joint_names, joint_names)
        if row < len(stamps) and stamps[row] == stamp and cols is not None and msg.points:
            values = msg.points[0].accelerations
            if len(values) == len(msg.joint_names):
                out[row] = np.asarray(values, dtype=float)[cols]
    return out


def read_run_file(path, namespace=None):
    """Return the `RunSamples` of the robot (namespace: as compare_run's) of a run file."""
    path = _open_mcap(path)
    try:
        with RunFile(path) as run_file:
            ns = choose_namespace(path, namespace, run_file)
            topics = robot_topics(ns)
            msgs = run_file.messages(list(topics.values()))
            first = load_run(path, 0, ns, msgs)
            runs = run_spans(msgs, ns)
    except (RobotChoiceError, RunFileError) as exc:
        raise BadRuns(str(exc)) from None
    except Exception as exc:  # noqa: B902 -- a damaged file: mcap's errors, CRC mismatches
        raise BadRuns(f'{path}: cannot read the run ({type(exc).__name__}: {exc})') from None
    names = tuple(first.model.joint_names)
    stamps, js = _by_stamp(msgs[topics[JOINT_STATES]])
    cols = [joint_columns(m.name, names) for m in js]
    bad = [k for k, c in enumerate(cols) if c is None or len(js[k].velocity) != len(js[k].name)
           or len(js[k].effort) != len(js[k].name)]
    if bad:
        m = js[bad[0]]
        raise BadRuns(f'{path}: {topics[JOINT_STATES]}: a sample with names {list(m.name)}, '
                      f'{len(m.velocity)} velocities and {len(m.effort)} efforts (the chain: '
                      f'{", ".join(names)})')

    def column(attr):
        return np.array([np.asarray(getattr(m, attr), dtype=float)[c]
                         for m, c in zip(js, cols)]).reshape(len(js), len(names))

    return RunSamples(path, names, np.asarray(first.model.motor_inertias, dtype=float),
                      float(first.rate_hz), runs, stamps, column('position'),
                      column('velocity'), column('effort'),
                      _recorded_ddq(msgs[topics[DYNAMICS]], stamps, names))


# ------------------------------------------------------------------------------ the cycle

@dataclass(frozen=True)
class Cycle:
    """The duty cycle over the files: samples from the first run's start to the last's end."""

    files: tuple            # RunSamples, by first run
    t0_ns: int              # the first run's start (t = 0)
    t: np.ndarray           # (M',) s from t0, the held copies included
    q: np.ndarray           # (M', n)
    dq: np.ndarray
    ddq: np.ndarray         # recorded, else differentiated from q'
    Q: np.ndarray
    held: np.ndarray        # (M',) bool: a copy that holds a gap
    ddq_recorded: int       # samples whose q'' is the recorded one (of the recorded samples)
    samples: int            # recorded samples in the cycle (each stamp once)
    overlap: int            # samples found in more than one file (counted once)
    gaps: tuple             # dicts: t_from, t_to (s), between (file names), q, Q held
    notes: tuple            # what else to say (pose or holding torque changing over a gap)


def _same_robot(files):
    """Raise BadRuns unless the files have the same joints and motor inertias."""
    a = files[0]
    for b in files[1:]:
        if b.joint_names != a.joint_names:
            raise BadRuns(f'{b.path}: joints {", ".join(b.joint_names)} differ from those of '
                          f'{a.path} ({", ".join(a.joint_names)})')
        if not np.array_equal(b.motor_inertias, a.motor_inertias):
            raise BadRuns(f'{b.path}: motor_inertias {b.motor_inertias.tolist()} differ from '
                          f'those of {a.path} ({a.motor_inertias.tolist()})')


def _accelerations(run):
    """Return q'' (M, n) of a file: recorded, differentiated from q' (by stamp) where NaN."""
    ddq = run.ddq.copy()
    missing = np.isnan(ddq)
    if missing.any():
        if len(run.stamps_ns) < 2:
            ddq[missing] = 0.0
        else:
            ddq[missing] = np.gradient(run.dq, run.stamps_ns * 1e-9, axis=0)[missing]
    return ddq


def _window(files):
    """Return the cycle's (t0, t1) ns and its recorded samples, each stamp once, by stamp."""
    t0 = min(r[0] for f in files for r in f.runs)
    t1 = max(r[1] for f in files for r in f.runs)
    parts = [(f.stamps_ns, np.full(len(f.stamps_ns), k), f.q, f.dq, _accelerations(f), f.Q,
              ~np.isnan(f.ddq).any(axis=1)) for k, f in enumerate(files)]
    stamps, origin, q, dq, ddq, Q, rec = (np.concatenate(p) for p in zip(*parts))
    inside = (stamps >= t0) & (stamps <= t1)
    order = np.argsort(stamps[inside], kind='stable')
    keep = np.flatnonzero(inside)[order]
    unique, first = np.unique(stamps[keep], return_index=True)
    keep_once = keep[first]
    overlap = len(keep) - len(keep_once)
    return t0, t1, unique, origin[keep_once], q[keep_once], dq[keep_once], ddq[keep_once], \
        Q[keep_once], rec[keep_once], overlap


def _changes(values, i, bound):
    """Return the joint whose values (M, n) change most from sample i to i + 1 if > bound."""
    change = np.abs(values[i + 1] - values[i])
    return int(np.argmax(change)) if np.max(change) > bound else None


def _gap_record(files, origin, t, q, dq, Q, gap, joint_names):
    """Return (the gap's dict for the report, notes); BadRuns if the arm moves over it."""
    i, t_from, t_to = gap
    a, b = files[origin[i]].path, files[origin[i + 1]].path
    where = f'in {a}' if a == b else f'between {a} and {b}'
    moving = max(np.max(np.abs(dq[i])), np.max(np.abs(dq[i + 1])))
    if moving > AT_REST:
        raise BadRuns(f'no sample from t = {t_from:.4f} to {t_to:.4f} s of the cycle ({where}) '
                      f"while the arm moves (|q'| = {moving:.3g}): a run is incomplete, the "
                      'cycle cannot be sized')
    notes, span, names = [], f'the gap at t = {t_from:.4f} .. {t_to:.4f} s', joint_names
    j = _changes(q, i, 1e-6)
    if j is not None:
        notes.append(f'warning: over {span} the pose changes ({names[j]}: {q[i, j]:.6g} -> '
                     f'{q[i + 1, j]:.6g}): a motion or a ~/reset that is not in the files')
    j = _changes(Q, i, 1e-9)
    if j is not None:
        notes.append(f'note: the holding torque changes over {span} ({names[j]}: '
                     f'{Q[i, j]:.6g} -> {Q[i + 1, j]:.6g}); the one before it is held')
    return {'t_from': t_from, 't_to': t_to, 'where': where, 'q': q[i].tolist(),
            'Q': Q[i].tolist()}, notes


def _covered(t0, t1, stamps, period_ns):
    """Raise BadRuns unless the samples reach the cycle's start and end (within a period)."""
    if not len(stamps):
        raise BadRuns('no joint-state sample of the runs is in the files')
    if stamps[0] - t0 > period_ns / 2 or t1 - stamps[-1] > period_ns / 2:
        raise BadRuns(f'the samples cover t = {(stamps[0] - t0) / 1e9:.4f} .. '
                      f'{(stamps[-1] - t0) / 1e9:.4f} s of the cycle 0 .. {(t1 - t0) / 1e9:.4f}'
                      ' s (first run start to last run end): a run is incomplete')


def build_cycle(files, cycle_s=None):
    """
    Return the `Cycle` of the `RunSamples` of the files (gaps held), or raise BadRuns.

    cycle_s: the cycle's length, s from the first run's start (None: to the last run's end);
    the time after the last run's end is held at its last pose (the dwell before the cycle
    starts again).
    """
    files = tuple(sorted(files, key=lambda f: min(r[0] for r in f.runs)))
    _same_robot(files)
    t0, t1, stamps, origin, q, dq, ddq, Q, rec, overlap = _window(files)
    period = 1.0 / min(f.rate_hz for f in files)
    _covered(t0, t1, stamps, period * 1e9)
    t = (stamps - t0) * 1e-9
    samples = len(t)
    if cycle_s is not None:
        if not np.isfinite(cycle_s) or cycle_s <= 0:
            raise BadRuns(f"--cycle {cycle_s:g}: expected the cycle's length in s, a finite "
                          'number > 0')
        if cycle_s < t[-1] - 1e-9:
            raise BadRuns(f"--cycle {cycle_s:g}: shorter than the runs (from the first run's "
                          f"start to the last run's end: {t[-1]:.6g} s)")
        if cycle_s > t[-1] + MAX_STEP_PERIODS * period:
            t, origin = np.append(t, cycle_s), np.append(origin, origin[-1])
            q, dq, ddq, Q = (np.vstack([v, v[-1:]]) for v in (q, dq, ddq, Q))
    rows_t, rows, held, gaps = hold_gaps(t, np.hstack([q, dq, ddq, Q]),
                                         MAX_STEP_PERIODS * period, period)
    held[-1] |= len(t) > samples            # the end of --cycle: a copy too
    records, notes = [], []
    for gap in gaps:
        record, said = _gap_record(files, origin, t, q, dq, Q, gap, files[0].joint_names)
        if gap[0] + 1 == samples:
            record['where'] = "after the last run's end, to the end of --cycle"
        records.append(record)
        notes += said
    return Cycle(files, t0, rows_t, *np.split(rows, 4, axis=1), held=held,
                 ddq_recorded=int(np.count_nonzero(rec)), samples=samples, overlap=overlap,
                 gaps=tuple(records), notes=tuple(notes))
