"""
size_motors: the drive of each joint over a duty cycle against its data sheet (issue 21).

    size_motors RUN.mcap [more runs ...] --motors motors.yaml [--json F] [--csv F]
                [--plots DIR] [--cycle S] [--namespace NS]

The cycle runs from the first run's start (t = 0) to the last run's end (or for --cycle S s, the
last pose held after the last run: the dwell before the cycle starts again), over every recorded
sample of the robot's joint states in between: the motions and what the stream publishes
between them (the held pose, q' = 0, and the holding torque Q = G(q) there). A gap in the files
(between two files, or a hole in one) is held: the pose and the holding torque of the sample
before it stand until the sample after it, and the report says so; a gap where the arm moves
(a run cut short, samples lost mid-motion) cannot be held and is bad input. Joint accelerations
q'' are the recorded ones (NS/primary_controller/dynamics), differentiated from q' where a
sample has none. motors.yaml maps each joint to its drive (`core.drives.Drive`): gear_ratio N,
efficiency (0, 1], rotor_inertia J (optional, kg m^2), rated_torque, peak_torque (N m),
max_speed (rad/s), all motor side, and an optional torque_speed curve [[w, tau], ...]. The
motor's torque and speed are those of `core.drives` (its docstring: the efficiency convention,
and the rotor inertia counted once when the model's motor_inertias carry it).

Per joint: RMS and peak motor torque, peak and RMS motor speed, peak power, the margin to each
rating, the worst operating points (time, speed, torque) and PASS/FAIL. Exit 0 when every joint
is within its ratings, 1 when one is not (named), 2 on bad input (one line). --json writes the
report, --csv the cycle's operating points (t, per joint w, tau, P; 'held' rows fill gaps),
--plots per joint the points on the torque-speed plane over the envelope and tau(t).
"""
import argparse
import csv
import difflib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.drives import AT_REST, Drive, hold_gaps, joint_duty, motor_speed, motor_torque
from .arrays import header_stamps, joint_columns
from .run_file import (bag_file, choose_namespace, DYNAMICS, JOINT_STATES, load_run,
                       RobotChoiceError, robot_topics, RunFile, RunFileError)

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2
MCAP_MAGIC = b'\x89MCAP0\r\n'
REQUIRED = ('gear_ratio', 'efficiency', 'rated_torque', 'peak_torque', 'max_speed')
KEYS = REQUIRED + ('rotor_inertia', 'torque_speed')
MAX_STEP_PERIODS = 1.5      # a step between samples longer than this many periods is a gap
CONVENTION = ("motor torque tau = Q_L/(N eta) + N J q'' while the motor drives (Q_L q' >= 0, "
              "holding included), Q_L eta/N + N J q'' while it is driven back; Q_L = Q - I_m "
              "q'' (I_m: the model's motor_inertias); motor speed w = N q'")
IDLE = ("between motions the stream publishes the held pose with q' = 0 and Q = G(q), its "
        'holding torque: those samples count as recorded')


class BadInput(ValueError):
    """The command's input is unusable; the message is the one line to print."""


# ------------------------------------------------------------------------------ motors.yaml

def _number(path, field, value, low=None, low_open=True, high=None):
    """Return value as a float, or raise BadInput naming field unless low < value <= high."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise BadInput(f'{path}: {field}={value!r}: expected a number')
    too_low = low is not None and (value <= low if low_open else value < low)
    if too_low or high is not None and value > high:
        bounds = ' and '.join(b for b in (
            low is not None and f'{">" if low_open else ">="} {low:g}',
            high is not None and f'<= {high:g}') if b)
        raise BadInput(f'{path}: {field}={value!r}: expected a number {bounds}')
    return float(value)


def _curve(path, field, value):
    """Return the torque_speed curve ((w, tau), ...) or raise BadInput naming field."""
    if not isinstance(value, list) or not value or not all(
            isinstance(p, list) and len(p) == 2 for p in value):
        raise BadInput(f'{path}: {field}={value!r}: expected a list of [speed, torque] points')
    points = tuple((_number(path, f'{field}[{k}] speed', w, 0.0, False),
                    _number(path, f'{field}[{k}] torque', tau, 0.0, False))
                   for k, (w, tau) in enumerate(value))
    for k in range(1, len(points)):
        if points[k][0] <= points[k - 1][0]:
            raise BadInput(f'{path}: {field}[{k}] speed={points[k][0]:g}: expected speeds '
                           f'increasing (after {points[k - 1][0]:g})')
    return points


def _drive(path, joint, entry):
    """Return the `Drive` of a joint's entry of motors.yaml, or raise BadInput."""
    if not isinstance(entry, dict):
        raise BadInput(f'{path}: {joint}={entry!r}: expected a mapping of {", ".join(KEYS)}')
    for key in entry:
        if key not in KEYS:
            near = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f'did you mean {near[0]}?' if near else f'known keys: {", ".join(KEYS)}'
            raise BadInput(f'{path}: {joint}.{key}: unknown key ({hint})')
    for key in REQUIRED:
        if key not in entry:
            raise BadInput(f'{path}: {joint}.{key}: missing')
    f = f'{joint}.'
    drive = Drive(gear_ratio=_number(path, f + 'gear_ratio', entry['gear_ratio'], 0.0),
                  efficiency=_number(path, f + 'efficiency', entry['efficiency'], 0.0,
                                     high=1.0),
                  rated_torque=_number(path, f + 'rated_torque', entry['rated_torque'], 0.0),
                  peak_torque=_number(path, f + 'peak_torque', entry['peak_torque'], 0.0),
                  max_speed=_number(path, f + 'max_speed', entry['max_speed'], 0.0),
                  rotor_inertia=_number(path, f + 'rotor_inertia',
                                        entry.get('rotor_inertia', 0.0), 0.0, False),
                  torque_speed=(_curve(path, f + 'torque_speed', entry['torque_speed'])
                                if 'torque_speed' in entry else ()))
    if drive.rated_torque > drive.peak_torque:
        raise BadInput(f'{path}: {joint}.rated_torque={drive.rated_torque:g}: expected at most '
                       f'peak_torque={drive.peak_torque:g}')
    return drive


def read_motors(path):
    """Return {joint: Drive} of a motors.yaml, or raise BadInput (one line naming the field)."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise BadInput(f'{path}: cannot read the motors file: {exc.strerror or exc}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BadInput(f'{path}: not YAML ({exc})'.replace('\n', ' ')) from None
    if not isinstance(data, dict) or not data:
        raise BadInput(f'{path}: expected a mapping of joint names to drives, got '
                       f'{type(data).__name__}')
    return {str(joint): _drive(path, joint, entry) for joint, entry in data.items()}


def match_joints(path, drives, joint_names):
    """Return the drives in joint_names order; BadInput for a joint missing or unknown."""
    for joint in drives:
        if joint not in joint_names:
            near = difflib.get_close_matches(joint, joint_names, n=1)
            hint = f'did you mean {near[0]}? ' if near else ''
            raise BadInput(f"{path}: {joint}: not a joint of the runs ({hint}the runs' joints: "
                           f'{", ".join(joint_names)})')
    for joint in joint_names:
        if joint not in drives:
            raise BadInput(f"{path}: {joint}: missing (the runs' joints: "
                           f'{", ".join(joint_names)})')
    return [drives[joint] for joint in joint_names]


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
    """Return the run file a command line names (bag directory: its file); BadInput if none."""
    try:
        path = bag_file(path)
        with open(path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
    except RunFileError as exc:
        raise BadInput(str(exc)) from None
    except OSError as exc:
        raise BadInput(f'{path}: cannot read the run file: {exc.strerror or exc}') from None
    if head != MCAP_MAGIC:
        raise BadInput(f'{path}: not an MCAP file (it starts with {head[:8]!r})')
    return path


def _runs_of(path, namespace, msgs):
    """Return (the first `RecordedRun`, ((t_start, t_end) ns of each run, ...))."""
    runs = [load_run(path, 0, namespace, msgs)]
    while True:
        try:
            runs.append(load_run(path, len(runs), namespace, msgs))
        except RunFileError:      # no more plans (the first call checked the rest)
            break
    return runs[0], tuple((int(r.plan_t_ns[0]), int(r.plan_t_ns[-1])) for r in runs)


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
            first, runs = _runs_of(path, ns, msgs)
    except (RobotChoiceError, RunFileError) as exc:
        raise BadInput(str(exc)) from None
    except Exception as exc:  # noqa: B902 -- a damaged file: mcap's errors, CRC mismatches
        raise BadInput(f'{path}: cannot read the run ({type(exc).__name__}: {exc})') from None
    names = tuple(first.model.joint_names)
    stamps, js = _by_stamp(msgs[topics[JOINT_STATES]])
    cols = [joint_columns(m.name, names) for m in js]
    bad = [k for k, c in enumerate(cols) if c is None or len(js[k].velocity) != len(js[k].name)
           or len(js[k].effort) != len(js[k].name)]
    if bad:
        m = js[bad[0]]
        raise BadInput(f'{path}: {topics[JOINT_STATES]}: a sample with names {list(m.name)}, '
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
    """Raise BadInput unless the files have the same joints and motor inertias."""
    a = files[0]
    for b in files[1:]:
        if b.joint_names != a.joint_names:
            raise BadInput(f'{b.path}: joints {", ".join(b.joint_names)} differ from those of '
                           f'{a.path} ({", ".join(a.joint_names)})')
        if not np.array_equal(b.motor_inertias, a.motor_inertias):
            raise BadInput(f'{b.path}: motor_inertias {b.motor_inertias.tolist()} differ from '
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
    """Return (the gap's dict for the report, notes); BadInput if the arm moves over it."""
    i, t_from, t_to = gap
    a, b = files[origin[i]].path, files[origin[i + 1]].path
    where = f'in {a}' if a == b else f'between {a} and {b}'
    moving = max(np.max(np.abs(dq[i])), np.max(np.abs(dq[i + 1])))
    if moving > AT_REST:
        raise BadInput(f'no sample from t = {t_from:.4f} to {t_to:.4f} s of the cycle ({where}) '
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
    """Raise BadInput unless the samples reach the cycle's start and end (within a period)."""
    if not len(stamps):
        raise BadInput('no joint-state sample of the runs is in the files')
    if stamps[0] - t0 > period_ns / 2 or t1 - stamps[-1] > period_ns / 2:
        raise BadInput(f'the samples cover t = {(stamps[0] - t0) / 1e9:.4f} .. '
                       f'{(stamps[-1] - t0) / 1e9:.4f} s of the cycle 0 .. {(t1 - t0) / 1e9:.4f}'
                       ' s (first run start to last run end): a run is incomplete')


def build_cycle(files, cycle_s=None):
    """
    Return the `Cycle` of the `RunSamples` of the files (gaps held), or raise BadInput.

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
        if cycle_s < t[-1] - 1e-9:
            raise BadInput(f"--cycle {cycle_s:g}: shorter than the runs (from the first run's "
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


# ------------------------------------------------------------------------------ the drives

@dataclass(frozen=True)
class JointSizing:
    """A joint's drive over the cycle: the drive used, its rotor inertia said, w, tau, duty."""

    name: str
    drive: Drive            # motors.yaml's, rotor_inertia the one used (the model's if none)
    rotor: str              # which rotor inertia was counted, and how (one line)
    rotor_source: str       # 'model', 'motors.yaml', 'model and motors.yaml', 'none'
    speed: np.ndarray       # (M',) rad/s
    torque: np.ndarray      # (M',) N m
    duty: object            # core.drives.JointDuty


def rotor_inertia_used(drive, motor_inertia):
    """Return (the drive with the rotor inertia used, what was done, its source)."""
    N, J, I_m = drive.gear_ratio, drive.rotor_inertia, float(motor_inertia)
    if I_m > 0.0 and J > 0.0:
        same = math.isclose(N * N * J, I_m, rel_tol=1e-9)
        return drive, (f"rotor inertia in the model's motor_inertias (I_m = {I_m:g} "
                       f'kg m^2 at the joint) and in the motors file (J = {J:g} kg m^2, N^2 J = '
                       f'{N * N * J:g} kg m^2{", the same" if same else ", differs"}): I_m q\'\' '
                       "taken out of Q, the motor's N J q'' added once with the motors file's "
                       'J'), 'model and motors.yaml'
    if I_m > 0.0:
        return Drive(**{**drive.__dict__, 'rotor_inertia': I_m / (N * N)}), (
            f"rotor inertia in the model's motor_inertias (I_m = {I_m:g} kg m^2 at the "
            "joint), not in the motors file: not added twice (I_m q'' taken out of Q and "
            f"counted on the motor side as N J q'', J = I_m/N^2 = {I_m / (N * N):g} kg m^2)"), \
            'model'
    if J > 0.0:
        return drive, (f'rotor inertia J = {J:g} kg m^2 from the motors file, added as '
                       f"N J q'' (reflected to the joint N^2 J = {N * N * J:g} kg m^2); the "
                       'model carries none'), 'motors.yaml'
    return drive, 'no rotor inertia (none in the motors file, none in the model)', \
        'none'


def size_joints(cycle, drives):
    """Return a `JointSizing` per joint of the cycle; drives: `Drive`s in the joints' order."""
    out = []
    for j, name in enumerate(cycle.files[0].joint_names):
        I_m = cycle.files[0].motor_inertias[j] if len(cycle.files[0].motor_inertias) else 0.0
        drive, said, source = rotor_inertia_used(drives[j], I_m)
        speed = motor_speed(cycle.dq[:, j], drive.gear_ratio)
        tau = motor_torque(cycle.Q[:, j], cycle.dq[:, j], cycle.ddq[:, j], drive, I_m)
        out.append(JointSizing(name, drive, said, source, speed, tau,
                               joint_duty(cycle.t, speed, tau, drive)))
    return out


# ------------------------------------------------------------------------------ the report

RATINGS = (('rated_torque', 'rms_torque', 'N m'), ('peak_torque', 'peak_torque', 'N m'),
           ('max_speed', 'peak_speed', 'rad/s'))
TABLE = (('joint', 10, ''), ('RMS |tau|', 11, 'N m'), ('rated', 8, 'N m'), ('margin', 8, ''),
         ('peak |tau|', 12, 'N m'), ('peak', 8, 'N m'), ('margin', 8, ''),
         ('peak |w|', 11, 'rad/s'), ('max', 8, 'rad/s'), ('margin', 8, ''),
         ('RMS |w|', 11, 'rad/s'), ('peak |P|', 11, 'W'), ('verdict', 9, ''))


def _percent(value):
    """Return a margin as a percentage ('-inf %' when a point is outside a curve)."""
    return f'{value * 100:.1f}%' if math.isfinite(value) else '-inf'


def _row(s):
    """Return the table row of a `JointSizing`."""
    d, m, dr = s.duty, s.duty.margins, s.drive
    cells = [s.name, f'{d.rms_torque:.6g}', f'{dr.rated_torque:g}', _percent(m['rated_torque']),
             f'{d.peak_torque:.6g}', f'{dr.peak_torque:g}', _percent(m['peak_torque']),
             f'{d.peak_speed:.6g}', f'{dr.max_speed:g}', _percent(m['max_speed']),
             f'{d.rms_speed:.6g}', f'{d.peak_power:.6g}', 'FAIL' if d.exceeded else 'PASS']
    widths = [w for _, w, _ in TABLE[1:]]
    return cells[0].ljust(TABLE[0][1]) + ''.join(c.rjust(w) for c, w in zip(cells[1:], widths))


def _worst(s):
    """Return the line of a joint's worst operating points."""
    parts = [f'{what} t = {p.t:.4f} w = {p.speed:.6g} tau = {p.torque:.6g}'
             for what, p in s.duty.worst.items()]
    if 'torque_speed' in s.duty.margins:
        parts[-1] += f' (curve margin {_percent(s.duty.margins["torque_speed"])})'
    return f'  {s.name}: ' + '; '.join(parts)


def format_report(cycle, sized):
    """Return the printed report of a cycle and its `JointSizing`s (lines, the verdict last)."""
    last_end = max(b for f in cycle.files for _, b in f.runs)
    end = ("the last run's end" if cycle.t[-1] <= (last_end - cycle.t0_ns) / 1e9
           else "the end of --cycle, the last pose held after the last run's end")
    lines = [f'size_motors: a cycle of {sum(len(f.runs) for f in cycle.files)} run(s) in '
             f"{len(cycle.files)} file(s), {cycle.t[-1]:.4f} s from the first run's start (t = "
             f'0, ROS time {cycle.t0_ns // 10**9}.{cycle.t0_ns % 10**9:09d} s) to {end}']
    for f in cycle.files:
        runs = ', '.join(f'{(a - cycle.t0_ns) / 1e9:.4f} .. {(b - cycle.t0_ns) / 1e9:.4f} s'
                         for a, b in f.runs)
        lines.append(f'  {f.path}: {len(f.runs)} run(s) at t = {runs}')
    lines.append(IDLE)
    twice = f' ({cycle.overlap} more in two files, counted once)' if cycle.overlap else ''
    held = f'{len(cycle.gaps)} gap(s) held:' if cycle.gaps else 'no gap'
    lines.append(f'{cycle.samples} recorded samples{twice}; {held}')
    for g in cycle.gaps:
        lines.append(f"  held t = {g['t_from']:.4f} .. {g['t_to']:.4f} s "
                     f"({g['t_to'] - g['t_from']:.4f} s, {g['where']}) at the pose q = "
                     f"{_vector(g['q'])} of its start with its holding torque Q = "
                     f"{_vector(g['Q'])}")
    lines += list(cycle.notes)
    lines.append(f"q'': recorded (~/dynamics) at {cycle.ddq_recorded} of {cycle.samples} "
                 'samples' + (", differentiated from q' at the others"
                              if cycle.ddq_recorded < cycle.samples else ''))
    lines.append(CONVENTION)
    for s in sized:
        curve = (f', torque_speed curve of {len(s.drive.torque_speed)} points'
                 if s.drive.torque_speed else '')
        lines.append(f'{s.name}: N = {s.drive.gear_ratio:g}, eta = {s.drive.efficiency:g}'
                     f'{curve}; {s.rotor}')
    lines.append('')
    lines.append(TABLE[0][0].ljust(TABLE[0][1])
                 + ''.join(h.rjust(w) for h, w, _ in TABLE[1:]))
    lines.append((''.ljust(TABLE[0][1]) + ''.join(u.rjust(w) for _, w, u in TABLE[1:]))
                 .rstrip())
    lines += [_row(s) for s in sized]
    lines.append('worst operating points (t s, motor speed w rad/s, motor torque tau N m):')
    lines += [_worst(s) for s in sized]
    failed = [s for s in sized if s.duty.exceeded]
    if failed:
        lines.append('FAIL: ' + '; '.join(f'{s.name}: {", ".join(s.duty.exceeded)}'
                                          for s in failed))
    else:
        lines.append('PASS: every joint within its ratings')
    return lines


def _vector(values):
    """Return [a, b, ...] of a list of numbers, 6 significant digits."""
    return '[' + ', '.join(f'{v:.6g}' for v in values) + ']'


def report_json(cycle, sized, motors_path):
    """Return the report as JSON-ready values."""
    return {
        'files': [{'path': f.path, 'runs': [{'t_start_ns': a, 't_end_ns': b} for a, b in f.runs]}
                  for f in cycle.files],
        'motors': str(motors_path), 'cycle_start_ns': cycle.t0_ns,
        'cycle_duration_s': float(cycle.t[-1]), 'samples': cycle.samples,
        'samples_in_two_files': cycle.overlap, 'ddq_recorded_samples': cycle.ddq_recorded,
        'between_motions': IDLE, 'gaps_held': list(cycle.gaps), 'notes': list(cycle.notes),
        'convention': CONVENTION,
        'joints': [{'joint': s.name, 'drive': {**s.drive.__dict__,
                                               'torque_speed': [list(p) for p in
                                                                s.drive.torque_speed]},
                    'rotor_inertia': {'source': s.rotor_source, 'said': s.rotor},
                    'rms_torque': s.duty.rms_torque, 'peak_torque': s.duty.peak_torque,
                    'peak_speed': s.duty.peak_speed, 'rms_speed': s.duty.rms_speed,
                    'peak_power': s.duty.peak_power,
                    'margins': {k: (v if math.isfinite(v) else None)
                                for k, v in s.duty.margins.items()},
                    'worst': {k: p.__dict__ for k, p in s.duty.worst.items()},
                    'pass': not s.duty.exceeded, 'exceeded': list(s.duty.exceeded)}
                   for s in sized],
        'pass': not any(s.duty.exceeded for s in sized)}


def write_csv(cycle, sized, path):
    """Write the cycle's operating points: t, per joint w, tau, P, and held (0/1); rows."""
    with open(path, 'w', encoding='utf-8', newline='') as f:
        out = csv.writer(f)
        out.writerow(['t'] + [f'{s.name}.{c}' for s in sized for c in ('w', 'tau', 'P')]
                     + ['held'])
        for k, t in enumerate(cycle.t):
            out.writerow([repr(float(t))] + [repr(float(v)) for s in sized for v in (
                s.speed[k], s.torque[k], s.speed[k] * s.torque[k])] + [int(cycle.held[k])])
    return len(cycle.t)


def write_plots(cycle, sized, out_dir):
    """Write per joint torque_speed_JOINT.png and torque_time_JOINT.png; return their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in sized:
        for name, draw in ((f'torque_speed_{s.name}.png', _plane),
                           (f'torque_time_{s.name}.png', _over_time)):
            fig, ax = plt.subplots(figsize=(7, 4.5))
            draw(ax, cycle, s)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc='best')
            fig.tight_layout()
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            paths.append(out / name)
    return paths


def _plane(ax, cycle, s):
    """Draw a joint's operating points (w, tau) over the motor's envelope, four quadrants."""
    d = s.drive
    w = [-d.max_speed, -d.max_speed, d.max_speed, d.max_speed, -d.max_speed]
    for level, style, label in ((d.peak_torque, 'C3-', 'peak torque / max speed'),
                                (d.rated_torque, 'C2--', 'rated torque')):
        ax.plot(w, [-level, level, level, -level, -level], style, lw=1.2, label=label)
    if d.torque_speed:
        c = np.asarray(d.torque_speed)
        cw = np.concatenate([c[:, 0], [c[-1, 0]]])
        ct = np.concatenate([c[:, 1], [0.0]])
        for sw in (1, -1):
            for st in (1, -1):
                ax.plot(sw * cw, st * ct, 'C1-', lw=1.2,
                        label='torque_speed curve' if sw == st == 1 else None)
    ax.plot(s.speed[~cycle.held], s.torque[~cycle.held], '.', ms=2, color='C0',
            label='operating points (recorded samples)')
    for what, p in s.duty.worst.items():
        ax.plot(p.speed, p.torque, 'kx', ms=7)
        ax.annotate(what, (p.speed, p.torque), fontsize=7, xytext=(4, 4),
                    textcoords='offset points')
    ax.set(title=f'{s.name}: motor operating points over the envelope',
           xlabel='motor speed w [rad/s]', ylabel='motor torque tau [N·m]')


def _over_time(ax, cycle, s):
    """Draw a joint's motor torque over the cycle with the rated (and RMS) lines."""
    d = s.drive
    ax.plot(cycle.t, s.torque, color='C0', lw=1.0, label='motor torque tau')
    if cycle.held.any():
        ax.plot(cycle.t[cycle.held], s.torque[cycle.held], 'o', ms=3, mfc='none', color='0.4',
                label='held copies (a gap held at the sample before it)')
    for sign in (1, -1):
        ax.axhline(sign * d.rated_torque, color='C2', ls='--', lw=1.0,
                   label='rated torque' if sign > 0 else None)
    for sign in (1, -1):
        ax.axhline(sign * d.peak_torque, color='C3', ls='-', lw=1.0,
                   label='peak torque' if sign > 0 else None)
    ax.axhline(s.duty.rms_torque, color='C1', ls=':', lw=1.0,
               label=f'RMS over the cycle {s.duty.rms_torque:.3g} N·m')
    ax.set(title=f'{s.name}: motor torque over the cycle', xlabel='t [s] from the first run',
           ylabel='tau [N·m]')


# ------------------------------------------------------------------------------ the command

def parse_arguments(argv=None):
    """Return size_motors' parsed command line (argv: default sys.argv[1:])."""
    p = argparse.ArgumentParser(prog='size_motors', description=__doc__.split('\n\n')[0])
    p.add_argument('runs', nargs='+', metavar='RUN', help='run files (.mcap or bag directories)'
                   ' of the cycle, in any order')
    p.add_argument('--motors', required=True, metavar='FILE',
                   help="motors.yaml: each joint's gear_ratio, efficiency, rated_torque, "
                        'peak_torque, max_speed (motor side), rotor_inertia, torque_speed')
    p.add_argument('--json', metavar='FILE', help='also write the report as JSON')
    p.add_argument('--csv', metavar='FILE', help='write the operating points of the cycle')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures (matplotlib) into DIR')
    p.add_argument('--cycle', type=float, metavar='S',
                   help="the cycle's length, s from the first run's start (default: to the "
                        "last run's end); after the last run the arm holds its last pose")
    p.add_argument('--namespace', metavar='NS',
                   help='the robot of namespace NS in files that hold several')
    return p.parse_args(argv)


def size(args):
    """Return (cycle, sized) of the command line's files and motors; BadInput if unusable."""
    drives = read_motors(args.motors)
    files = [read_run_file(path, args.namespace) for path in args.runs]
    cycle = build_cycle(files, args.cycle)
    return cycle, size_joints(cycle, match_joints(args.motors, drives,
                                                  cycle.files[0].joint_names))


def _write_outputs(args, cycle, sized):
    """Write --json, --csv, --plots and say where; BadInput when one cannot be written."""
    try:
        if args.json:
            with open(args.json, 'w', encoding='utf-8') as f:
                json.dump(report_json(cycle, sized, args.motors), f, indent=2)
        if args.csv:
            print(f'csv: {args.csv} ({write_csv(cycle, sized, args.csv)} points)')
        if args.plots:
            for path in write_plots(cycle, sized, args.plots):
                print(f'figure: {path}')
    except OSError as exc:
        raise BadInput(f'cannot write {exc.filename}: {exc.strerror or exc}') from None


def main(argv=None):
    """Size the motors; exit 0 (every joint within its ratings), 1 (one is not), 2 (input)."""
    args = parse_arguments(argv)
    try:
        cycle, sized = size(args)
        *report, verdict = format_report(cycle, sized)
        print('\n'.join(report))
        _write_outputs(args, cycle, sized)
        print(verdict)
    except BadInput as exc:
        print(f'size_motors: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_FAIL if any(s.duty.exceeded for s in sized) else EXIT_PASS


if __name__ == '__main__':
    sys.exit(main())
