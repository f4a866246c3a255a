# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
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
is within its ratings, 1 when one is not (named), 2 on bad input (one line: a run file, the
motors file, an output, or --cycle that is not a finite number > 0 s). --json writes the
report, --csv the cycle's operating points (t, per joint w, tau, P; 'held' rows fill gaps),
--plots per joint the points on the torque-speed plane over the envelope and tau(t).

Here: each joint's drive over the cycle (`JointSizing`), the report (text, JSON, CSV), the
figures and the command; the cycle is read by `duty_cycle`, motors.yaml by `motors_file`.
"""
import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.drives import Drive, joint_duty, motor_speed, motor_torque
from .duty_cycle import BadRuns, build_cycle, read_run_file
from .motors_file import BadMotors, match_joints, read_motors
from .options import BadOption, number

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2
CONVENTION = ("motor torque tau = Q_L/(N eta) + N J q'' while the motor drives (Q_L q' >= 0, "
              "holding included), Q_L eta/N + N J q'' while it is driven back; Q_L = Q - I_m "
              "q'' (I_m: the model's motor_inertias); motor speed w = N q'")
IDLE = ("between motions the stream publishes the held pose with q' = 0 and Q = G(q), its "
        'holding torque: those samples count as recorded')


class BadOutput(ValueError):
    """An output the command line names cannot be written; the message is the line to print."""


BAD_INPUT = (BadRuns, BadMotors, BadOutput, BadOption)     # exit 2, one line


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
        duty = joint_duty(cycle.t, speed, tau, drive)
        _finite_figures(name, duty)
        out.append(JointSizing(name, drive, said, source, speed, tau, duty))
    return out


def _finite_figures(name, duty):
    """Raise BadRuns when a joint's figures are not finite (never a verdict on nan or inf)."""
    figures = {'RMS torque': duty.rms_torque, 'peak torque': duty.peak_torque,
               'peak speed': duty.peak_speed, 'RMS speed': duty.rms_speed,
               'peak power': duty.peak_power}
    bad = [f'{what} {value}' for what, value in figures.items() if not math.isfinite(value)]
    if bad:
        raise BadRuns(f'{name}: {", ".join(bad)} over the cycle: the samples of the runs hold '
                      'values that are not finite (or too large to add up); not sized')


# ------------------------------------------------------------------------------ the report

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
    for row, (what, p) in enumerate(s.duty.worst.items()):
        ax.plot(p.speed, p.torque, 'kx', ms=7)
        # labels on rows of their own: two worst points are often neighbours
        ax.annotate(what, (p.speed, p.torque), fontsize=7, xytext=(8, 4 - 10 * row),
                    textcoords='offset points', arrowprops={'arrowstyle': '-', 'lw': 0.5})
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
    p.add_argument('--cycle', metavar='S',
                   help="the cycle's length, s from the first run's start (default: to the "
                        "last run's end; finite, > 0, not shorter than the runs); after the "
                        'last run the arm holds its last pose')
    p.add_argument('--namespace', metavar='NS',
                   help='the robot of namespace NS in files that hold several')
    return p.parse_args(argv)


def size(args):
    """Return (cycle, sized) of the command line's files and motors (BAD_INPUT: one line)."""
    cycle_s = None if args.cycle is None else number('--cycle', args.cycle,
                                                     "the cycle's length in s", above=0.0)
    drives = read_motors(args.motors)
    files = [read_run_file(path, args.namespace) for path in args.runs]
    cycle = build_cycle(files, cycle_s)
    return cycle, size_joints(cycle, match_joints(args.motors, drives,
                                                  cycle.files[0].joint_names))


def _write_outputs(args, cycle, sized):
    """Write --json, --csv, --plots and say where; BadOutput when one cannot be written."""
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
        raise BadOutput(f'cannot write {exc.filename}: {exc.strerror or exc}') from None


def main(argv=None):
    """Size the motors; exit 0 (every joint within its ratings), 1 (one is not), 2 (input)."""
    args = parse_arguments(argv)
    try:
        cycle, sized = size(args)
        *report, verdict = format_report(cycle, sized)
        print('\n'.join(report))
        _write_outputs(args, cycle, sized)
        print(verdict)
    except BAD_INPUT as exc:
        print(f'size_motors: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_FAIL if any(s.duty.exceeded for s in sized) else EXIT_PASS


if __name__ == '__main__':
    sys.exit(main())
