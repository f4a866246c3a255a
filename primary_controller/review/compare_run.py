"""
compare_run RUN.mcap: check a recorded run against an independent reference.

    compare_run out/runs/run_X/run_X_0.mcap [--tolerance 1e-6] [--json F] [--plots DIR]
                [--csv F] [--namespace /left] [--tracking-bound MM]

Reads only the run file (robot description, model parameters, plan and samples are in it),
prints a table per joint (peak and minimum torque with their times, max and RMS error against
the reference), the motor sizing of the recorded samples (peak |Q|, RMS Q, peak |q'|, peak
|Q q'|, delivered and regenerated energy) and the run facts, and exits 0 when the largest error
is within --tolerance N m and no sample is missing, duplicated or off the grid; else 1 with the
reason (2: unreadable). --csv writes the run's samples of ~/dynamics, one row per sample.

When the run holds the MuJoCo plant's topics (NS/plant/joint_states, NS/plant/tip_pose of
`plant_node`), the tracking of the plan by the plant is reported too (`review.tracking`: max
and RMS joint error, max tip deviation from the planned line, final position error; the figure
tracking.png with --plots); --tracking-bound MM makes it part of the verdict (exit 1 beyond it,
or when the file holds no plant samples of the run).

A file may hold several robots (a recorder with `namespaces`): the robot in namespace NS is the
one of NS/robot_description, NS/primary_controller/{model_parameters,planned_path,dynamics} and
NS/joint_states. With one robot in the file it is taken whatever its namespace; with several,
--namespace picks one (without it: one line naming them, exit 2).

A run cut short (the controller died, the recorder was stopped before t_end) is said first: the
first line is "incomplete run: ..." and the exit code 3, whatever the comparison of the recorded
part says. Known from the recorder's metadata (custom_data `primary_controller.run` in the
metadata.yaml next to the file, if it names the file, else in the file's `rosbag2` record) and
from the data (no sample stamped t_end), so a recovered file is caught too.
"""
import argparse
import csv
import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .comparison import compare, grid_indices, reference, run_sizing, sizing_rows, verdict
from .run_file import (choose_namespace, DYNAMICS_FIELDS, load_run, load_tracking,
                       PLANT_JOINT_STATES, PLANT_TIP, plant_topics, RobotChoiceError, RunFile,
                       RunFileError, run_topics)
from .tracking import format_tracking, tracking_failure, write_tracking_figure

SIZING_METHOD = ('core.sizing.motor_sizing on the recorded joint_states samples of the run '
                 '(each stamp once, t from t_start); energies by the trapezoid rule')
SIZING_HEAD = (('peak |Q|', 12), ('RMS Q', 12), ("peak |q'|", 12), ("peak |Q q'|", 13),
               ('delivered', 12), ('regenerated', 13))
RUN_KEY = 'primary_controller.run'            # the recorder's BagMetadata custom_data
RUN_DETAIL_KEY = 'primary_controller.run_detail'
EXIT_PASS, EXIT_FAIL, EXIT_UNREADABLE, EXIT_INCOMPLETE = 0, 1, 2, 3


def incomplete_from_metadata(custom_data):
    """Return why the recorder marked the run incomplete, or None."""
    if custom_data.get(RUN_KEY) != 'incomplete':
        return None
    detail = str(custom_data.get(RUN_DETAIL_KEY) or 'the recorder marked it incomplete')
    return detail.removeprefix('incomplete: ') + ' (recorder metadata)'


def incomplete_from_data(run):
    """Return why the samples show the run cut short (none stamped t_end), or None."""
    t_start, t_end = int(run.plan_t_ns[0]), int(run.plan_t_ns[-1])
    expected = len(run.plan_t_ns)
    if len(run.stamps_ns) and int(run.stamps_ns.max()) >= t_end:
        return None
    if not len(run.stamps_ns):
        return f'no sample of the {expected} planned is in the file (from the data)'
    k, off = grid_indices(run)
    recorded = len(set(k[~off & (k >= 0) & (k < expected)].tolist()))
    last = int(run.stamps_ns.max())
    return (f'{recorded} of {expected} samples recorded; none after sample {int(k.max())} '
            f'(t = {(last - t_start) / 1e9:.3f} s of {(t_end - t_start) / 1e9:.3f} s) '
            '(from the data)')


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
    lines.append(f'duration {facts["duration_s"]:.6g} s at {facts["rate_hz"]:g} Hz: '
                 f'{facts["samples_recorded"]} of {facts["samples_expected"]} samples recorded, '
                 f'{len(facts["missing_samples"])} missing, '
                 f'{len(facts["duplicated_samples"])} duplicated, '
                 f'{facts["off_grid_samples"]} off the grid')
    lines.append(f'largest period error (receive times): '
                 f'{facts["largest_period_error_s"] * 1e3:.3f} ms; plan vs eq. (14): '
                 f'{facts["plan_path_deviation_m"]:.3g} m')
    lines.append(f'PASS: max error within {tolerance:g} N m, no sample missing' if ok
                 else f'FAIL: {reason}')
    return '\n'.join(lines)


def main(argv=None):
    """
    Compare one run file; exit 0 (pass), 1 (fail), 2 (unreadable) or 3 (incomplete run).

    2 also when the file holds several robots and --namespace names none of them (one line).
    """
    args = parse_arguments(argv)
    try:
        with RunFile(args.run) as run_file:
            namespace = _chosen_namespace(run_file, args.namespace)
            incomplete = _said_incomplete(incomplete_from_metadata(run_file.custom_data()))
            failed = EXIT_INCOMPLETE if incomplete else EXIT_UNREADABLE
            msgs, run = _read_run(run_file, args.run_index, namespace, failed)
        incomplete = incomplete or _said_incomplete(incomplete_from_data(run))
        if args.csv:
            _export_csv(run, args.csv, failed)
        review = _review(run, namespace, args.tolerance, incomplete)
        followed = _plant_tracking(args.run, run, msgs, failed)
    except _Stop as stop:
        return stop.say()
    review = _judge_tracking(review, followed, args.tracking_bound)
    _print_report(review, followed, namespace, args.tolerance)
    if args.json:
        _write_json(args, review, incomplete, followed)
    if args.plots:
        _write_plots(run, review.ref, followed, args.plots)
    if incomplete:
        return EXIT_INCOMPLETE
    return EXIT_PASS if review.ok else EXIT_FAIL


def parse_arguments(argv=None):
    """Return compare_run's parsed command line (argv: the arguments, default sys.argv[1:])."""
    p = argparse.ArgumentParser(prog='compare_run', description=__doc__.split('\n\n')[0])
    p.add_argument('run', help='the run file (.mcap)')
    p.add_argument('--tolerance', type=float, default=1e-6,
                   help='largest accepted |recorded - reference| torque, N m (default 1e-6)')
    p.add_argument('--json', metavar='FILE', help='also write the report as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures (matplotlib) into DIR')
    p.add_argument('--csv', metavar='FILE',
                   help='write the run samples (t, then per joint q, dq, ddq, Q and the four '
                        'torque terms, from ~/dynamics) as CSV')
    p.add_argument('--namespace', metavar='NS',
                   help='the robot of namespace NS (e.g. /left) in a file that holds several')
    p.add_argument('--tracking-bound', type=float, metavar='MM',
                   help='largest accepted tip deviation of the plant from the planned line, mm '
                        '(needs the plant topics in the run; default: reported, not judged)')
    p.add_argument('--run-index', type=int, default=0,
                   help='which plan of the file, in order (default 0: the first); a plan '
                        'received after its end with none of its samples in the file (a '
                        'latched earlier motion) is not counted')
    return p.parse_args(argv)


class _Stop(Exception):
    """main ends early: one line to print (stderr, or stdout) and the exit code."""

    def __init__(self, code, line, stdout=False):
        super().__init__(line)
        self.code, self.line, self.stdout = code, line, stdout

    def say(self):
        """Print the line; return the exit code."""
        print(self.line, file=sys.stdout if self.stdout else sys.stderr)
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
        print(f'incomplete run: {reason}', flush=True)
    return reason


def _read_run(run_file, run_index, namespace, failed):
    """Return (messages by topic, `RecordedRun`) of the robot in namespace; exit failed if not."""
    try:
        msgs = run_file.messages(run_topics(namespace))     # the file's one pass
        return msgs, load_run(run_file.path, run_index, namespace, msgs)
    except (OSError, RunFileError) as exc:
        raise _Stop(failed, f'compare_run: {exc}') from None
    except Exception as exc:  # a damaged file: mcap's errors, CRC mismatches
        raise _Stop(failed, f'compare_run: {run_file.path}: cannot read the run '
                            f'({type(exc).__name__}: {exc})') from None


def _export_csv(run, path, failed):
    """Write the run's ~/dynamics samples as CSV to path and say so; exit failed if it cannot."""
    try:
        rows = write_csv(run, path)
    except OSError as exc:
        raise _Stop(failed, f'compare_run: cannot write {path}: {exc.strerror or exc}') from None
    print(f'csv: {path} ({rows} samples)')


def _review(run, namespace, tolerance, incomplete):
    """Return the `_Review` of the run against its reference (tolerance N m); exit if none."""
    try:
        ref = reference(run)
    except ValueError as exc:   # an inconsistent run: plan vs rate, unreachable plan
        raise _Stop(EXIT_INCOMPLETE if incomplete else EXIT_FAIL,
                    f'FAIL: no reference for the recorded plan: {exc}', stdout=True) from None
    facts, joints = compare(run, ref)
    facts['namespace'] = namespace
    ok, reason = verdict(facts, joints, tolerance)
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
        print(f'tracking by the plant ({", ".join(plant_topics(namespace))}):')
        print(format_tracking(followed))
        print()
    print(format_report(review.facts, review.joints, review.ok, review.reason, tolerance,
                        (review.rows, review.samples) if review.sized else None))


def _write_json(args, review, incomplete, followed):
    """Write the report as JSON to args.json (the verdict, facts, joints, sizing, tracking)."""
    bound_m = None if args.tracking_bound is None else args.tracking_bound * 1e-3
    with open(args.json, 'w', encoding='utf-8') as f:
        json.dump({'file': args.run, 'tolerance': args.tolerance,
                   'pass': review.ok, 'reason': review.reason, 'complete': not incomplete,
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
        print(f'figure: {path}')
    if followed is not None:
        path = write_tracking_figure(followed, Path(out_dir) / 'tracking.png',
                                     f'{run.robot}: plan vs plant')
        print(f'figure: {path}')


if __name__ == '__main__':
    sys.exit(main())
