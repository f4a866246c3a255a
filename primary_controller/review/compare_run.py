# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
compare_run RUN.mcap: check a recorded run against an independent reference.

    compare_run out/runs/run_X/run_X_0.mcap [--tolerance 1e-6] [--json F] [--plots DIR]
                [--csv F] [--namespace /left] [--tracking-bound MM] [--reference pinocchio]
    compare_run out/runs/run_X      # a bag directory: the one file its metadata.yaml lists

Reads only the run file (robot description, model parameters, plan and samples are in it),
prints a table per joint (peak and minimum torque with their times, max and RMS error against
the reference), the motor sizing of the recorded samples (peak |Q|, RMS Q, peak |q'|, peak
|Q q'|, delivered and regenerated energy) and the run facts, and exits 0 when the largest error
is within --tolerance N m, no sample is missing, duplicated or off the grid and no joint
position jumps; else 1 with the reason (2: unreadable, or a bad command line: a numeric
option that is not a finite number in its range, --tolerance and --tracking-bound >= 0,
--run-index a whole number >= 0, is one line naming it and its value). --csv writes the run's
samples of ~/dynamics, one row per sample. A bag directory (as `ros2 bag` takes it) stands for
its one file (metadata.yaml's relative_file_paths, else the one .mcap in it; several: exit 2
naming them). Output into a pipe that closes early (`| head -1`) ends quietly: the rest is not
printed, files are still written, and the exit code is the verdict's.

The reference (`comparison.reference`; the line "reference: ..." of the table and the JSON
facts "reference" (in words) and "reference_route" say which): by default ('independent') the
paper's closed forms of eq. (20)-(24) for the paper's arm ("paper closed forms"), for any other
robot the matrix route of eq. (7)-(13) of `core.dynamics` ("core.dynamics matrix route eq.
(7)-(13)"), not the fast kernels the controller streams; --reference matrix takes the matrix
route for the paper's arm too; --reference pinocchio Pinocchio's rnea of the recorded URDF
("pinocchio rnea VERSION"; the joints the controller locked locked at their recorded positions,
motor inertias as armature, the recorded gravity; `pinocchio_reference`), on the same motion.
Without Pinocchio installed, --reference pinocchio is one line and exit 2.

A position jump (`recording.run_checks`): consecutive recorded samples, the one just before
t_start included when the file holds it (the recorder's pre-roll), whose positions moved more
than their velocities allow by the trapezoid rule (1e-6 rad + 1 % of the step): the stream
moved where its velocities do not. The FAIL line names the joint, the sample, the jump and
what the velocities allowed.

When the run holds the MuJoCo plant's topics (NS/plant/joint_states, NS/plant/tip_pose of
`plant_node`), the tracking of the plan by the plant is reported too (`review.tracking`: max
and RMS joint error, max tip deviation from the planned line, final position error; the figure
tracking.png with --plots); --tracking-bound MM makes it part of the verdict (exit 1 beyond it,
or when the file holds no plant samples of the run).

A file may hold several robots (a recorder with `namespaces`): the robot in namespace NS is the
one of NS/primary_controller/{robot_description,model_parameters,planned_path,dynamics,
joint_states}. With one robot in the file it is taken whatever its namespace; with several,
--namespace picks one (without it: one line naming them, exit 2). A file may hold several
runs of a robot (a continuous recording, a per_run file of queued motions): --run-index K
compares run K (0: the first, the plans in order); the table's line "run K of the N runs in the
file ..." and the JSON facts run_index and runs_in_file say which and how many.

A run cut short (the controller died, the recorder was stopped before t_end) or with holes is
said first: the first line is "incomplete run: ..." and the exit code 3, whatever the
comparison of the recorded part says (it is never PASS with a hole). Holes come from the data:
"N samples skipped after a stall of M ms" when the samples around a hole were received later
than their stamps explain, or when the controller's /diagnostics skip status in the file
(`NS/primary_controller: stream`, skipped_samples, stall_ms) covers it (its message is quoted
then), else "N samples lost (DDS)"; samples missing before the first one recorded, with no
sample before t_start in the file, are a hole only when such a skip status covers them, else
the recorder's word on them is said (its run_detail: "N samples skipped after a stall of M
ms" when the sample before the run and the first one show the stream skipped them, else "the
first N are missing"). A cut short is known from the recorder's metadata
(custom_data `primary_controller.run` in the metadata.yaml next to the file, if it names the
file, else in the file's `rosbag2` record) and from the data (no sample stamped t_end), so a
recovered file is caught too.

A run a stop cut (~/stop, Ctrl-C or deactivate mid-motion: the controller's ~/stops message in
the file names the run's t_start; the recorder closed it "stopped" at the rest): the samples
up to the cut are compared with the plan's reference, those from the cut to the rest with the
stop recomputed from the recorded cut state by eq. (S1)-(S2) and the same route (`stopped`;
the record's cut state must be the recorded cut sample). It is never a PASS of the full line:
when everything matches, the verdict is "STOPPED at T s: the samples before the cut and the
stop segment match the model (max error E N m ...)" and the exit code 4 (JSON: "pass" false,
facts "stopped_at"); an error over --tolerance, a missing sample or a cut state that is not
the recorded one: FAIL, 1. Exit codes: 0 PASS, 1 FAIL, 2 unreadable, 3 incomplete, 4 stopped.
"""
import argparse
import csv
import json
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..recording.run_checks import describe_holes
from .comparison import (compare, grid_indices, reference, ROUTES, run_holes, run_sizing,
                         sizing_rows, verdict)
from .options import BadOption, index, number
from .pinocchio_reference import pinocchio_version
from .run_file import (bag_file, choose_namespace, DYNAMICS_FIELDS, load_run, load_tracking,
                       PLANT_JOINT_STATES, PLANT_TIP, plant_topics, RobotChoiceError, RunFile,
                       RunFileError, run_topics)
from .stopped import cut_reasons, stop_reference, stopped_facts, stopped_line
from .tracking import format_tracking, tracking_failure, write_tracking_figure

SIZING_METHOD = ('core.sizing.motor_sizing on the recorded joint_states samples of the run '
                 '(each stamp once, t from t_start); energies by the trapezoid rule')
SIZING_HEAD = (('peak |Q|', 12), ('RMS Q', 12), ("peak |q'|", 12), ("peak |Q q'|", 13),
               ('delivered', 12), ('regenerated', 13))
RUN_KEY = 'primary_controller.run'            # the recorder's BagMetadata custom_data
RUN_DETAIL_KEY = 'primary_controller.run_detail'
EXIT_PASS, EXIT_FAIL, EXIT_UNREADABLE, EXIT_INCOMPLETE, EXIT_STOPPED = 0, 1, 2, 3, 4


def incomplete_from_metadata(custom_data):
    """Return why the recorder marked the run incomplete, or None."""
    if custom_data.get(RUN_KEY) != 'incomplete':
        return None
    detail = str(custom_data.get(RUN_DETAIL_KEY) or 'the recorder marked it incomplete')
    return detail.removeprefix('incomplete: ') + ' (recorder metadata)'


def incomplete_from_data(run, holes=None):
    """
    Return why the samples show the run incomplete, or None.

    Its holes (`comparison.run_holes`, if not given), then a cut short (none stamped t_end).
    """
    holes = run_holes(run) if holes is None else holes
    t_start, t_end = int(run.plan_t_ns[0]), int(run.grid_ns[-1])
    expected = len(run.grid_ns)
    notes = list(dict.fromkeys(h.note for h in holes if h.note))
    source = (f" (from the data; the controller's /diagnostics: {'; '.join(notes)})" if notes
              else ' (from the data)')
    parts = [describe_holes(holes)] if holes else []
    if len(run.stamps_ns) and int(run.stamps_ns.max()) >= t_end:
        return '; '.join(parts) + source if parts else None
    if not len(run.stamps_ns):
        return f'no sample of the {expected} planned is in the file (from the data)'
    k, off = grid_indices(run)
    recorded = len(set(k[~off & (k >= 0) & (k < expected)].tolist()))
    last = int(run.stamps_ns.max())
    parts = [f'{recorded} of {expected} samples recorded'] + parts
    parts.append(f'none after sample {int(k.max())} (t = {(last - t_start) / 1e9:.3f} s of '
                 f'{(t_end - t_start) / 1e9:.3f} s)')
    return '; '.join(parts) + source


def tracking_json(report, bound_m=None):
    """Return the figures of a `Tracking` as JSON-ready values (m, rad; joint maps by name)."""
    def per_joint(values):
        return {name: float(v) for name, v in zip(report.joint_names, values)}
    out = {'planned_samples': report.planned_samples,
           'matched_samples': report.matched_samples,
           'max_joint_error': per_joint(report.max_joint_error),
           'max_joint_error_t': per_joint(report.max_joint_error_t),
           'rms_joint_error': per_joint(report.rms_joint_error),
           'final_joint_error': per_joint(report.final_joint_error),
           'max_line_deviation_m': report.max_line_deviation,
           'max_line_deviation_t': report.max_line_deviation_t,
           'max_tip_error_m': report.max_tip_error, 'rms_tip_error_m': report.rms_tip_error,
           'final_position_error_m': report.final_position_error}
    if len(report.orientation_error):
        out['max_orientation_error_rad'] = report.max_orientation_error
    if bound_m is not None:
        out['bound_m'] = bound_m
    return out


def csv_columns(joint_names):
    """Return the CSV header: t, then per joint JOINT.q, .dq, .ddq, .Q and the four terms."""
    return ['t'] + [f'{name}.{field}' for name in joint_names for field in DYNAMICS_FIELDS]


def write_csv(run, path):
    """
    Write the run's samples of ~/dynamics as CSV; return the number of rows.

    One row per sample in stamp order: t (s from t_start), then per joint q, q', q'', Q and the
    inertial, Coriolis, centrifugal and gravity terms. Numbers as repr() of the doubles, so that
    float() of a cell gives back the recorded value bit for bit (NaN: a field the message lacks).
    """
    t_start = int(run.plan_t_ns[0])
    order = np.argsort(run.terms_stamps_ns, kind='stable')
    with open(path, 'w', encoding='utf-8', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(csv_columns(run.model.joint_names))
        for i in order:
            t = (int(run.terms_stamps_ns[i]) - t_start) / 1e9
            writer.writerow([repr(t)] + [repr(float(v)) for v in run.dynamics[i].T.ravel()])
    return len(order)


def format_sizing(rows, samples):
    """Return the motor-sizing table of sizing_rows (one line per joint, units last)."""
    lines = [f'motor sizing over the {samples} recorded samples (energies by the trapezoid '
             'rule):',
             'joint'.ljust(10) + ''.join(h.rjust(w) for h, w in SIZING_HEAD) + '  units']
    for r in rows:
        u = r['units']
        lines.append(f'{r["joint"]:<10}{r["peak_torque"]:>12.6g}{r["rms_torque"]:>12.6g}'
                     f'{r["peak_speed"]:>12.6g}{r["peak_power"]:>13.6g}'
                     f'{r["positive_energy"]:>12.6g}{r["regenerated_energy"]:>13.6g}  '
                     f'{u["peak_torque"]}, {u["peak_speed"]}, {u["peak_power"]}, '
                     f'{u["positive_energy"]}')
    return lines


def format_report(facts, joints, ok, reason, tolerance, sizing=None):
    """
    Return the printed report.

    The joint table, the motor sizing (sizing: (rows, samples) of the recorded samples, if any),
    then the run facts and the verdict.
    """
    lines = [f'{"joint":<10}{"peak N m":>12}{"at t s":>10}{"min N m":>12}{"at t s":>10}'
             f'{"max |err| N m":>15}{"at t s":>10}{"sample":>8}{"RMS err N m":>13}']
    for j in joints:
        lines.append(f'{j.name:<10}{j.peak:>12.6f}{j.peak_t:>10.4f}{j.minimum:>12.6f}'
                     f'{j.minimum_t:>10.4f}{j.max_error:>15.3e}{j.max_error_t:>10.4f}'
                     f'{j.max_error_sample:>8d}{j.rms_error:>13.3e}')
    lines.append('')
    if sizing is not None:
        lines += format_sizing(*sizing)
        lines.append('')
    where = '' if facts.get('namespace', '/') == '/' else f' in {facts["namespace"]}'
    lines.append(f'robot: {facts["robot"]}{where}; reference: {facts["reference"]}')
    runs = facts.get('runs_in_file', 1)
    if runs > 1:
        lines.append(f'run {facts["run_index"]} of the {runs} runs in the file (its plans in '
                     f'order): --run-index 0 to {runs - 1} picks one')
    lines.append(f'duration {facts["duration_s"]:.6g} s at {facts["rate_hz"]:g} Hz: '
                 f'{facts["samples_recorded"]} of {facts["samples_expected"]} samples recorded, '
                 f'{len(facts["missing_samples"])} missing, '
                 f'{len(facts["duplicated_samples"])} duplicated, '
                 f'{facts["off_grid_samples"]} off the grid')
    lines.append(f'largest period error (receive times): '
                 f'{facts["largest_period_error_s"] * 1e3:.3f} ms; plan vs eq. (14): '
                 f'{facts["plan_path_deviation_m"]:.3g} m')
    lines.append(_tip_line(facts))
    stop = facts.get('stopped_at')
    if stop is not None:
        withdrawn = len(stop['withdrawn'])
        lines.append(f'stopped by a stop at t = {stop["t_cut_s"]:.6f} s of the planned '
                     f'{stop["planned_duration_s"]:.6g} s: from the recorded cut state to rest '
                     f'in {stop["duration_s"]:.6g} s (asked {stop["stop_time_s"]:.6g} s) by eq. '
                     "(S1)-(S2) (from the cut the tip is checked against that stop's); "
                     f'{withdrawn} queued motion{"s" * (withdrawn != 1)} withdrawn')
    if not ok:
        lines.append(f'FAIL: {reason}')
    elif stop is not None:
        lines.append(stopped_line(facts, joints, tolerance))
    else:
        lines.append(f'PASS: max error within {tolerance:g} N m, no sample missing')
    return '\n'.join(lines)


def _tip_line(facts):
    """Return the report's line of the recorded q's tip against the line of eq. (14)."""
    m, rad = facts.get('tip_deviation_m'), facts.get('tip_rotation_deviation_rad')
    if m is None:
        return 'tip of the recorded q vs eq. (14): no sample'
    turned = '' if rad is None else f', {rad:.3g} rad'
    return (f'tip of the recorded q vs eq. (14) (forward kinematics eq. (1)-(3)): {m:.3g} m'
            f'{turned}')


def main(argv=None):
    """
    Compare one run file; exit 0 (pass), 1 (fail), 2 (unreadable), 3 (incomplete), 4 (stopped).

    2 also when the file holds several robots and --namespace names none of them, a bag
    directory holds several files, --reference pinocchio without Pinocchio, or a numeric
    option is not a finite number in its range (one line). A closed stdout (a pipe) ends the
    output only.
    """
    try:
        args = parse_arguments(argv)
        code = _compare(args)
    except BadOption as exc:
        code = _Stop(EXIT_UNREADABLE, f'compare_run: {exc}').say()
    except _Stop as stop:
        code = stop.say()
    _say(None)     # flush: a reader gone by now is no error either
    return code


def _compare(args):
    """Compare the run file args.run names; return the exit code (raise _Stop to end early)."""
    _check_reference(args.reference)
    path = _run_path(args.run)
    with RunFile(path) as run_file:
        namespace = _chosen_namespace(run_file, args.namespace)
        recorded = incomplete_from_metadata(run_file.custom_data())
        failed = EXIT_INCOMPLETE if recorded else EXIT_UNREADABLE
        msgs, run = _read_run(run_file, args.run_index, namespace, failed, recorded)
    # The holes as the data (and /diagnostics) show them, else the recorder's word, else a cut.
    holes = run_holes(run)
    incomplete = _said_incomplete(incomplete_from_data(run, holes) if holes else
                                  recorded or incomplete_from_data(run, holes))
    failed = EXIT_INCOMPLETE if incomplete else EXIT_UNREADABLE
    if args.csv:
        _export_csv(run, args.csv, failed)
    review = _review(run, namespace, args.tolerance, incomplete, args.reference)
    followed = _plant_tracking(path, run, msgs, failed)
    review = _judge_tracking(review, followed, args.tracking_bound)
    _print_report(review, followed, namespace, args.tolerance)
    if args.json:
        _write_json(args, review, incomplete, followed)
    if args.plots:
        _write_plots(run, review.ref, followed, args.plots)
    if incomplete:
        return EXIT_INCOMPLETE
    if not review.ok:
        return EXIT_FAIL
    return EXIT_PASS if run.stop is None else EXIT_STOPPED


def _say(text, stream=None):
    """
    Print text (None: only flush) to stream (default stdout); quiet once its reader is gone.

    A closed pipe (`compare_run RUN | head -1`): the stream is pointed at /dev/null, so that
    nothing more is said there (not even at exit) and the command goes on to its exit code.
    """
    stream = sys.stdout if stream is None else stream
    try:
        if text is not None:
            print(text, file=stream)
        stream.flush()
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


def _run_path(path):
    """Return the run file of args.run (`run_file.bag_file`: a bag directory's one file)."""
    try:
        return bag_file(path)
    except RunFileError as exc:
        raise _Stop(EXIT_UNREADABLE, f'compare_run: {exc}') from None


def parse_arguments(argv=None):
    """Return compare_run's parsed command line (argv: the arguments, default sys.argv[1:])."""
    p = argparse.ArgumentParser(prog='compare_run', description=__doc__.split('\n\n')[0])
    p.add_argument('run', help='the run file (.mcap)')
    p.add_argument('--tolerance', default='1e-6',
                   help='largest accepted |recorded - reference| torque, N m (default 1e-6; '
                        'finite, >= 0)')
    p.add_argument('--json', metavar='FILE', help='also write the report as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures (matplotlib) into DIR')
    p.add_argument('--csv', metavar='FILE',
                   help='write the run samples (t, then per joint q, dq, ddq, Q and the four '
                        'torque terms, from ~/dynamics) as CSV')
    p.add_argument('--namespace', metavar='NS',
                   help='the robot of namespace NS (e.g. /left) in a file that holds several')
    p.add_argument('--tracking-bound', metavar='MM',
                   help='largest accepted tip deviation of the plant from the planned line, mm '
                        '(finite, >= 0; needs the plant topics in the run; default: reported, '
                        'not judged)')
    p.add_argument('--reference', choices=ROUTES, default='independent',
                   help="independent (default): the paper's closed forms for the paper's arm, "
                        'the matrix route of eq. (7)-(13) (core.dynamics) for any other robot; '
                        "matrix: the matrix route for any robot; pinocchio: Pinocchio's rnea "
                        'of the recorded URDF (Pinocchio installed; else exit 2)')
    p.add_argument('--run-index', default='0',
                   help='which plan of the file, in order (default 0: the first); a plan '
                        'received after its end with none of its samples in the file (a '
                        'latched earlier motion) is not counted')
    return checked_numbers(p.parse_args(argv))


def checked_numbers(args):
    """Return args with the numeric options as numbers; BadOption (one line) if one is not."""
    args.tolerance = number('--tolerance', args.tolerance, 'a torque in N m', low=0.0)
    if args.tracking_bound is not None:
        args.tracking_bound = number('--tracking-bound', args.tracking_bound,
                                     'a distance in mm', low=0.0)
    args.run_index = index('--run-index', args.run_index, 'the run of the file, 0: the first')
    return args


class _Stop(Exception):
    """main ends early: one line to print (stderr, or stdout) and the exit code."""

    def __init__(self, code, line, stdout=False, first=None):
        super().__init__(line)
        self.code, self.line, self.stdout, self.first = code, line, stdout, first

    def say(self):
        """Print the first line (stdout, if any) and the line; return the exit code."""
        if self.first:
            _say(self.first)
        _say(self.line, sys.stdout if self.stdout else sys.stderr)
        return self.code


@dataclass(frozen=True)
class _Review:
    """The comparison of a run: reference, facts, joint reports, verdict and motor sizing."""

    ref: object              # comparison.Reference
    facts: dict
    joints: list             # [JointReport]
    ok: bool
    reason: str
    rows: list               # sizing_rows of the recorded samples ([] without any)
    samples: int             # how many the sizing counts (each stamp once)
    sized: bool              # False: no recorded sample to size


def _chosen_namespace(run_file, namespace):
    """Return the namespace of the robot to compare (`choose_namespace`); exit 2 if none fits."""
    try:
        return choose_namespace(run_file.path, namespace, run_file)
    except RobotChoiceError as exc:
        raise _Stop(EXIT_UNREADABLE, f'compare_run: {exc}') from None


def _said_incomplete(reason):
    """Print 'incomplete run: reason' first, if reason; return reason."""
    if reason:
        _say(f'incomplete run: {reason}')
    return reason


def _read_run(run_file, run_index, namespace, failed, incomplete=None):
    """
    Return (messages by topic, `RecordedRun`) of the robot in namespace; exit failed if not.

    incomplete: what the recorder said of the run, said first if the run cannot be read.
    """
    first = f'incomplete run: {incomplete}' if incomplete else None
    try:
        msgs = run_file.messages(run_topics(namespace))     # the file's one pass
        return msgs, load_run(run_file.path, run_index, namespace, msgs)
    except (OSError, RunFileError) as exc:
        raise _Stop(failed, f'compare_run: {exc}', first=first) from None
    except Exception as exc:  # a damaged file: mcap's errors, CRC mismatches
        raise _Stop(failed, f'compare_run: {run_file.path}: cannot read the run '
                            f'({type(exc).__name__}: {exc})', first=first) from None


def _export_csv(run, path, failed):
    """Write the run's ~/dynamics samples as CSV to path and say so; exit failed if it cannot."""
    try:
        rows = write_csv(run, path)
    except OSError as exc:
        raise _Stop(failed, f'compare_run: cannot write {path}: {exc.strerror or exc}') from None
    _say(f'csv: {path} ({rows} samples)')


def _check_reference(route):
    """Exit 2 (one line) when the reference route needs Pinocchio and it is not installed."""
    if route != 'pinocchio':
        return
    try:
        pinocchio_version()
    except ImportError as exc:
        raise _Stop(EXIT_UNREADABLE, f'compare_run: --reference pinocchio: Pinocchio is not '
                                     f'installed ({exc}; pip install pin)') from None


def _review(run, namespace, tolerance, incomplete, route='independent'):
    """Return the `_Review` of the run against its reference (route, tolerance N m)."""
    try:
        ref = reference(run, route)
        if run.stop is not None:     # to the cut the plan's, then the stop's (`stopped`)
            ref = stop_reference(run, ref)
    except ValueError as exc:   # an inconsistent run: plan vs rate, unreachable plan
        raise _Stop(EXIT_INCOMPLETE if incomplete else EXIT_FAIL,
                    f'FAIL: no reference for the recorded plan: {exc}', stdout=True) from None
    facts, joints = compare(run, ref)
    facts['namespace'] = namespace
    facts['stopped_at'] = None if run.stop is None else stopped_facts(
        run, (int(run.plan_t_ns[-1]) - int(run.plan_t_ns[0])) / 1e9)
    ok, reason = verdict(facts, joints, tolerance)
    if run.stop is not None:
        reasons = cut_reasons(run)
        ok, reason = ok and not reasons, '; '.join(([reason] if reason else []) + reasons)
    sizing, samples = run_sizing(run)
    rows = sizing_rows(run, sizing) if sizing is not None else []
    return _Review(ref, facts, joints, ok, reason, rows, samples, sizing is not None)


def _plant_tracking(path, run, msgs, failed):
    """Return the plant's `Tracking` of the run (None without plant samples); exit failed."""
    try:
        return load_tracking(path, run, msgs)
    except RunFileError as exc:
        raise _Stop(failed, f'compare_run: {exc}') from None


def _judge_tracking(review, followed, bound_mm):
    """Return the review with the tracking in its verdict when bound_mm (mm) is given."""
    if bound_mm is None or not review.ok:
        return review
    if followed is None:
        reason = (f'no plant samples ({PLANT_JOINT_STATES}, {PLANT_TIP}) in the run for '
                  '--tracking-bound')
    else:
        reason = tracking_failure(followed, bound_mm * 1e-3)
    return review if reason is None else replace(review, ok=False, reason=reason)


def _print_report(review, followed, namespace, tolerance):
    """Print the plant's tracking (if any), then the report of `format_report`."""
    if followed is not None:
        _say(f'tracking by the plant ({", ".join(plant_topics(namespace))}):')
        _say(format_tracking(followed))
        _say('')
    report = format_report(review.facts, review.joints, review.ok, review.reason, tolerance,
                           (review.rows, review.samples) if review.sized else None)
    for line in report.split('\n'):
        _say(line)


def _write_json(args, review, incomplete, followed):
    """Write the report as JSON to args.json (the verdict, facts, joints, sizing, tracking)."""
    bound_m = None if args.tracking_bound is None else args.tracking_bound * 1e-3
    with open(args.json, 'w', encoding='utf-8') as f:
        json.dump({'file': args.run, 'tolerance': args.tolerance,
                   'pass': review.ok and review.facts['stopped_at'] is None,
                   'reason': review.reason, 'complete': not incomplete,
                   'incomplete': incomplete or '', 'facts': review.facts,
                   'joints': [j.__dict__ for j in review.joints],
                   'motor_sizing': {'samples': review.samples, 'method': SIZING_METHOD,
                                    'joints': review.rows},
                   'tracking': None if followed is None else
                   tracking_json(followed, bound_m)}, f, indent=2)


def _write_plots(run, ref, followed, out_dir):
    """Write the figures (`plots.write_figures`, and tracking.png with a plant) into out_dir."""
    from .plots import write_figures
    for path in write_figures(run, ref, out_dir):
        _say(f'figure: {path}')
    if followed is not None:
        path = write_tracking_figure(followed, Path(out_dir) / 'tracking.png',
                                     f'{run.robot}: plan vs plant')
        _say(f'figure: {path}')


if __name__ == '__main__':
    sys.exit(main())
