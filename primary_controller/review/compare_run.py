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
import yaml
from mcap.reader import make_reader
from mcap.records import Channel
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message

from ..core.errors import ModelError
from ..recording.model_parameters import read_model_parameters
from ..ros.messages import message_class, stamp_ns
from .arrays import (header_stamps, in_window, joint_columns, JointNamesError, path_arrays,
                     tracking_input)
from .comparison import (compare, grid_indices, RecordedRun, reference, run_sizing,
                         sizing_rows, verdict)
from .tracking import format_tracking, tracking, tracking_failure, write_tracking_figure

JOINT_STATES = '/joint_states'                 # as in the root namespace; see robot_topics
DYNAMICS = '/primary_controller/dynamics'
PLAN = '/primary_controller/planned_path'
MODEL_PARAMETERS = '/primary_controller/model_parameters'
DESCRIPTION = '/robot_description'
PLANT_JOINT_STATES = '/plant/joint_states'     # plant_node's outputs (node plant)
PLANT_TIP = '/plant/tip_pose'
CSV_FIELDS = ('q', 'dq', 'ddq', 'Q', 'inertial', 'coriolis', 'centrifugal', 'gravity')
SIZING_METHOD = ('core.sizing.motor_sizing on the recorded joint_states samples of the run '
                 '(each stamp once, t from t_start); energies by the trapezoid rule')
SIZING_HEAD = (('peak |Q|', 12), ('RMS Q', 12), ("peak |q'|", 12), ("peak |Q q'|", 13),
               ('delivered', 12), ('regenerated', 13))
RUN_KEY = 'primary_controller.run'            # the recorder's BagMetadata custom_data
RUN_DETAIL_KEY = 'primary_controller.run_detail'
EXIT_PASS, EXIT_FAIL, EXIT_UNREADABLE, EXIT_INCOMPLETE = 0, 1, 2, 3


class RunFileError(ValueError):
    """The file is not a usable run file; the message says what is missing."""


class RobotChoiceError(ValueError):
    """The file holds several robots and none was chosen, or not the one asked for."""


def normalize_namespace(name):
    """Return a namespace as /a/b ('/' for the root) from 'a/b', '/a/b/' or '/'."""
    return '/' + name.strip('/')


def robot_topics(namespace='/'):
    """Return {root name: name in the namespace} of the topics a run of one robot holds."""
    prefix = '' if namespace == '/' else namespace
    return {t: prefix + t for t in (JOINT_STATES, DYNAMICS, PLAN, MODEL_PARAMETERS,
                                    DESCRIPTION)}


class RunFile:
    """
    A run file opened once, one MCAP reader for its channels, metadata and messages.

    A file that cannot be opened or is not MCAP still gives its channels (none) and the
    recorder's custom_data (from the metadata.yaml next to it); `messages` raises the error.
    """

    def __init__(self, path):
        self.path = path
        self._file = self._reader = self._error = None
        try:
            self._file = open(path, 'rb')
            self._reader = make_reader(self._file, validate_crcs=True)
        except Exception as exc:  # noqa: B902 -- raised by messages(), where the read is said
            self._error = exc

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def close(self):
        """Close the file."""
        if self._file is not None:
            self._file.close()

    def topics(self):
        """Return the topics of the file's channels (its summary, else a pass over its records)."""
        if isinstance(self._error, OSError):
            raise self._error
        try:
            summary = None if self._reader is None else self._reader.get_summary()
        except Exception:  # noqa: B902 -- no footer or summary (a cut file): read the records
            summary = None
        if summary is not None:
            return {channel.topic for channel in summary.channels.values()}
        self._file.seek(0)
        topics = set()
        try:
            for record in StreamReader(self._file).records:
                if isinstance(record, Channel):
                    topics.add(record.topic)
        except Exception:  # noqa: B902 -- a damaged tail: what was read so far
            pass
        return topics

    def custom_data(self):
        """
        Return the custom_data the recorder wrote for the file ({} if none).

        From the metadata.yaml next to the file if it names the file, else from the file's
        rosbag2 metadata record (a recovered file has neither: {}).
        """
        path = Path(self.path)
        try:
            meta = yaml.safe_load((path.parent / 'metadata.yaml').read_text(encoding='utf-8'))
            info = meta['rosbag2_bagfile_information']
            if path.name in (info.get('relative_file_paths') or []):
                return dict(info.get('custom_data') or {})
        except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
            pass
        try:
            for record in self._reader.iter_metadata():
                if record.name == 'rosbag2':
                    info = yaml.safe_load(record.metadata.get('serialized_metadata', ''))
                    return dict(info.get('custom_data') or {})
        except Exception:  # noqa: B902 -- no readable record (or no reader): the data will tell
            pass
        return {}

    def messages(self, topics):
        """Return {topic: [(log_time_ns, msg)]} of the wanted topics, CRCs checked."""
        if self._error is not None:
            raise self._error
        out = {t: [] for t in topics}
        classes = {}
        for schema, channel, message in self._reader.iter_messages(topics=list(topics)):
            cls = classes.get(schema.name)
            if cls is None:
                cls = classes[schema.name] = message_class(schema.name)
            out[channel.topic].append((message.log_time, deserialize_message(message.data, cls)))
        return out


def channel_topics(path):
    """Return the topics of a file's channels (its summary, else a pass over its records)."""
    with RunFile(path) as run_file:
        return run_file.topics()


def robot_namespaces(topics):
    """Return the namespaces (sorted) of the robots in topics: NS/primary_controller/..."""
    found = set()
    for topic in topics:
        for suffix in (PLAN, MODEL_PARAMETERS):
            if topic.endswith(suffix):
                found.add(normalize_namespace(topic[:-len(suffix)]))
    return sorted(found)


def choose_namespace(path, namespace=None, run_file=None):
    """
    Return the namespace of the robot to compare in a file.

    namespace: the one asked for (None: the only robot of the file, or the root if the file
    names none). Raises RobotChoiceError when the file holds several and none was asked for,
    or not the one asked for; a file whose channels cannot be listed is left to load_run.
    run_file: the file's `RunFile`, if open already.
    """
    asked = None if namespace is None else normalize_namespace(namespace)
    try:
        found = robot_namespaces(channel_topics(path) if run_file is None else run_file.topics())
    except OSError:
        found = []
    if not found:
        return asked or '/'
    if asked is None:
        if len(found) > 1:
            raise RobotChoiceError(f'{path} holds {len(found)} robots, namespaces '
                                   f'{", ".join(found)}: choose one with --namespace')
        return found[0]
    if asked not in found:
        raise RobotChoiceError(f'{path}: no robot in namespace {asked} (the file holds '
                               f'namespaces {", ".join(found)})')
    return asked


def read_messages(path, topics):
    """Return {topic: [(log_time_ns, msg)]} of the wanted topics, CRCs checked."""
    with RunFile(path) as run_file:
        return run_file.messages(topics)


def recorder_custom_data(path):
    """Return the custom_data the recorder wrote for a run file ({} if none; `RunFile`)."""
    with RunFile(path) as run_file:
        return run_file.custom_data()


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


def _dynamics_values(dyn, model):
    """
    Return (M', 8, n): q, q', q'', Q (points[0]) and the four terms (points[1..4].effort).

    Columns in the chain's joint order (by the messages' joint_names); NaN where a message lacks
    a field.
    """
    out = np.full((len(dyn), len(CSV_FIELDS), model.n), np.nan)
    fields = [(0, 'positions'), (0, 'velocities'), (0, 'accelerations'), (0, 'effort'),
              (1, 'effort'), (2, 'effort'), (3, 'effort'), (4, 'effort')]
    for i, msg in enumerate(dyn):
        names = list(msg.joint_names) or list(model.joint_names)
        cols = joint_columns(names, model.joint_names)
        if cols is None:
            continue
        for f, (point, attr) in enumerate(fields):
            if point < len(msg.points):
                values = getattr(msg.points[point], attr)
                if len(values) == len(names):
                    out[i, f] = np.asarray(values, dtype=float)[cols]
    return out


def plant_topics(namespace='/'):
    """Return the names in the namespace of the plant's joint states and tip pose topics."""
    prefix = '' if namespace == '/' else namespace
    return [prefix + PLANT_JOINT_STATES, prefix + PLANT_TIP]


def run_topics(namespace='/'):
    """Return every topic compare_run reads of the robot in namespace (one pass over a file)."""
    return list(robot_topics(namespace).values()) + plant_topics(namespace)


def load_run(path, run_index=0, namespace='/', msgs=None):
    """
    Return the `RecordedRun` number run_index (0 = first plan) of the robot in namespace.

    Plans received after their end with none of their samples in the file (latched copies of
    earlier motions) are not counted.

    msgs: `read_messages` of the file for at least robot_topics(namespace), if read already.
    """
    topics = robot_topics(namespace)
    if msgs is None:
        msgs = read_messages(path, list(topics.values()))
    for topic in (DESCRIPTION, MODEL_PARAMETERS, PLAN, JOINT_STATES):
        if not msgs[topics[topic]]:
            raise RunFileError(f'{path}: no message on {topics[topic]}')
    params, model = _recorded_model(path, msgs, topics)
    joint_msgs = msgs[topics[JOINT_STATES]]
    joint_stamps = header_stamps([m for _, m in joint_msgs])
    t_ns, x, R = path_arrays(_plan_of_run(path, msgs[topics[PLAN]], joint_stamps,
                                          run_index).poses)
    in_plan = (joint_stamps >= t_ns[0]) & (joint_stamps <= t_ns[-1])
    js = [pair for pair, inside in zip(joint_msgs, in_plan) if inside]
    q, dq, Q = _joint_samples(path, [m for _, m in js], model)
    dyn = in_window([m for _, m in msgs[topics[DYNAMICS]]], t_ns[0], t_ns[-1])
    values = _dynamics_values(dyn, model)      # ~/dynamics decoded once: q'' and the terms too
    return RecordedRun(
        robot=model.name, model=model, rate_hz=params.rate_hz, plan_t_ns=t_ns, plan_x=x,
        plan_R=R, stamps_ns=joint_stamps[in_plan],
        receive_ns=np.array([log for log, _ in js], dtype=np.int64), q=q, dq=dq, Q=Q,
        ddq=values[:, 2], terms=values[:, 4:], terms_stamps_ns=header_stamps(dyn),
        dynamics=values, namespace=namespace)


def _recorded_model(path, msgs, topics):
    """Return (ModelParameters, ChainModel) of the last recorded parameters and description."""
    model_topic = topics[MODEL_PARAMETERS]
    try:
        params = read_model_parameters(msgs[model_topic][-1][1].data)
    except ValueError as exc:
        raise RunFileError(f'{path}: {model_topic}: {exc}') from None
    try:
        model = params.chain(msgs[topics[DESCRIPTION]][-1][1].data)
    except ModelError as exc:
        raise RunFileError(f'{path}: the recorded robot description is invalid: {exc}') from None
    return params, model


def _plan_of_run(path, plan_msgs, joint_stamps, run_index):
    """Return the nav_msgs/Path of run run_index among (log_time ns, Path) plan_msgs."""
    # A plan received after its last sample without any of its samples in the file (the latched
    # plan of a motion over before the recording began) is not a run of it; one delivered late
    # whose samples are in is (the recorder's rule, RunSplitter.new_run). joint_stamps (M,) ns.
    plans, starts, over = [], set(), 0
    for log_time, plan in plan_msgs:
        if not plan.poses:
            continue
        t0, t1 = stamp_ns(plan.poses[0].header.stamp), stamp_ns(plan.poses[-1].header.stamp)
        if t0 in starts:
            continue
        if t1 <= log_time and not np.any((joint_stamps >= t0) & (joint_stamps <= t1)):
            over += 1
            continue
        plans.append(plan)
        starts.add(t0)
    if not 0 <= run_index < len(plans):
        older = (f' (and {over} received after its end, none of its samples in the file: not '
                 'a run)') if over else ''
        raise RunFileError(f'{path}: run {run_index} requested, the file has {len(plans)} '
                           f'plan(s){older}')
    return plans[run_index]


def _joint_samples(path, js, model):
    """Return q, q', Q (M, n) of the M JointState messages js, columns in the chain's order."""
    cols = joint_columns(js[0].name if js else model.joint_names, model.joint_names)
    if cols is None:
        raise RunFileError(f'{path}: the JointState names {list(js[0].name)} do not contain '
                           f'the chain joints {list(model.joint_names)}')

    def column(attr):
        if not js:
            return np.zeros((0, model.n))
        return np.array([getattr(m, attr) for m in js])[:, cols]

    return column('position'), column('velocity'), column('effort')


def load_tracking(path, run, msgs=None):
    """
    Return the `Tracking` of the run's plan by the plant recorded with it, or None.

    None when the file holds no plant sample (NS/plant/joint_states and NS/plant/tip_pose,
    matched by stamp) within the plan; the planned q are the recorded joint_states positions.
    msgs: `read_messages` of the file for at least those two topics, if read already.
    """
    joint_topic, tip_topic = plant_topics(run.namespace)
    if msgs is None:
        msgs = read_messages(path, [joint_topic, tip_topic])
    six = run.model.task_dim == 6       # a position-only chain plans no orientation
    try:
        arrays = tracking_input(run.plan_t_ns, run.plan_x, run.plan_R if six else None, run.q,
                                run.stamps_ns, [m for _, m in msgs[joint_topic]],
                                [m for _, m in msgs[tip_topic]], run.model.joint_names)
    except JointNamesError as exc:
        raise RunFileError(f'{path}: {joint_topic} {exc}') from None
    return tracking(**arrays) if len(arrays['plant_t_ns']) else None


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
    return ['t'] + [f'{name}.{field}' for name in joint_names for field in CSV_FIELDS]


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
