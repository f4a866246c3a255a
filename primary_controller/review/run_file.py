# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A recorded run file read into a `RecordedRun`, and the plant's samples into `Tracking`.

`RunFile` opens the file once (one MCAP reader: its channels, the recorder's custom_data from
the metadata.yaml next to it or the file's rosbag2 record, the messages with CRCs checked). The
robots of a file are found by namespace (NS/primary_controller/...) and one is chosen.
`load_run` reads the run of a plan: the recorded robot description and model parameters, the
plan, the joint_states and ~/dynamics samples within it (a plan received after its end with
none of its samples in the file is a latched copy, not a run: the recorder's rule).
`load_tracking` matches the plant's samples with it. A file lacking what a run needs raises
`RunFileError`, a robot not chosen `RobotChoiceError` (one line each); compare_run, the
command, prints them.
"""
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap.records import Channel
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message

from ..core.errors import ModelError
from ..recording.model_parameters import read_model_parameters
from ..recording.stops import read_stop
from ..ros.messages import message_class, stamp_ns
from .arrays import (header_stamps, in_window, joint_columns, JointNamesError, path_arrays,
                     tracking_input)
from .comparison import RecordedRun, StreamSkip
from .tracking import tracking

JOINT_STATES = '/primary_controller/joint_states'   # as in the root namespace; see robot_topics
DYNAMICS = '/primary_controller/dynamics'
PLAN = '/primary_controller/planned_path'
MODEL_PARAMETERS = '/primary_controller/model_parameters'
DESCRIPTION = '/primary_controller/robot_description'
STOPS = '/primary_controller/stops'            # the controller's stops (recording.stops)
PLANT_JOINT_STATES = '/plant/joint_states'     # plant_node's outputs (node plant)
PLANT_TIP = '/plant/tip_pose'
DIAGNOSTICS = '/diagnostics'                   # shared by every robot
STREAM_STATUS = 'primary_controller: stream'   # the controller's status of its stream (NS/...)
SKIP_KEYS = ('first_skipped_ns', 'last_skipped_ns', 'skipped_samples', 'stall_ms')
# the rows of RecordedRun.dynamics, per joint (and compare_run's CSV columns of each joint)
DYNAMICS_FIELDS = ('q', 'dq', 'ddq', 'Q', 'inertial', 'coriolis', 'centrifugal', 'gravity')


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
                                    DESCRIPTION, STOPS)}


def plant_topics(namespace='/'):
    """Return the names in the namespace of the plant's joint states and tip pose topics."""
    prefix = '' if namespace == '/' else namespace
    return [prefix + PLANT_JOINT_STATES, prefix + PLANT_TIP]


def run_topics(namespace='/'):
    """Return every topic compare_run reads of the robot in namespace (one pass over a file)."""
    return list(robot_topics(namespace).values()) + plant_topics(namespace) + [DIAGNOSTICS]


def stream_status_name(namespace='/'):
    """Return the name of the controller's stream status on /diagnostics ('left/...: stream')."""
    return STREAM_STATUS if namespace == '/' else f'{namespace.strip("/")}/{STREAM_STATUS}'


def stream_skips(diagnostics, namespace='/'):
    """
    Return the `StreamSkip`s of the robot's controller among (log time, DiagnosticArray).

    Its stream statuses with the keys of a skip (skipped_samples, stall_ms, first_skipped_ns,
    last_skipped_ns); others (its 1 Hz status, a dead stream's ERROR) are not skips.
    """
    name, skips = stream_status_name(namespace), []
    for _, array in diagnostics:
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name != name or not all(key in values for key in SKIP_KEYS):
                continue
            try:
                skips.append(StreamSkip(int(values['first_skipped_ns']),
                                        int(values['last_skipped_ns']),
                                        int(values['skipped_samples']),
                                        float(values['stall_ms']), status.message))
            except ValueError:
                continue
    return tuple(skips)


def bag_file(path):
    """
    Return the run file a command line names: the file, or the one .mcap of a bag directory.

    A directory is a rosbag2 bag (as `ros2 bag` and rosbags take it): the relative_file_paths
    of its metadata.yaml, else the .mcap files in it; it must name exactly one (RunFileError).
    """
    path = Path(path)
    if not path.is_dir():
        return str(path)
    try:
        info = yaml.safe_load((path / 'metadata.yaml').read_text(encoding='utf-8'))
        files = list(info['rosbag2_bagfile_information']['relative_file_paths'])
        whence = 'its metadata.yaml lists'
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        files = sorted(p.name for p in path.glob('*.mcap'))
        whence = 'the bag directory holds'
    if not files:
        raise RunFileError(f'{path}: no .mcap file in the bag directory')
    if len(files) > 1:
        raise RunFileError(f'{path}: {whence} {len(files)} files '
                           f'({", ".join(map(str, files))}): name one of them')
    inside = path / str(files[0])
    # rosbag2 before Humble wrote the paths relative to the bag's parent directory.
    return str(inside if inside.exists() or not (path.parent / str(files[0])).exists()
               else path.parent / str(files[0]))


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

    def bag_info(self):
        """
        Return the rosbag2 BagMetadata the recorder wrote for the file ({} if none).

        From the metadata.yaml next to the file if it names the file, else from the file's
        rosbag2 metadata record (a recovered file has neither: {}).
        """
        path = Path(self.path)
        try:
            meta = yaml.safe_load((path.parent / 'metadata.yaml').read_text(encoding='utf-8'))
            info = meta['rosbag2_bagfile_information']
            if path.name in (info.get('relative_file_paths') or []):
                return info
        except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
            pass
        try:
            for record in self._reader.iter_metadata():
                if record.name == 'rosbag2':
                    info = yaml.safe_load(record.metadata.get('serialized_metadata', ''))
                    return info if isinstance(info, dict) else {}
        except Exception:  # noqa: B902 -- no readable record (or no reader): the data will tell
            pass
        return {}

    def custom_data(self):
        """Return the custom_data the recorder wrote for the file ({} if none; `bag_info`)."""
        return dict(self.bag_info().get('custom_data') or {})

    def _topic_types(self):
        """Return {topic: type} of the bag's metadata (for channels written without schema)."""
        types = {}
        for entry in self.bag_info().get('topics_with_message_count') or []:
            try:
                types[entry['topic_metadata']['name']] = entry['topic_metadata']['type']
            except (KeyError, TypeError):
                continue
        return types

    def messages(self, topics):
        """
        Return {topic: [(log_time_ns, msg)]} of the wanted topics, CRCs checked.

        A channel without schema (recorded where its .msg was not installed) is read as the
        type the bag's metadata gives it; without one, RunFileError names the topic.
        """
        if self._error is not None:
            raise self._error
        out = {t: [] for t in topics}
        classes, types = {}, None
        for schema, channel, message in self._reader.iter_messages(topics=list(topics)):
            name = schema.name if schema is not None else None
            if name is None:
                types = self._topic_types() if types is None else types
                name = types.get(channel.topic)
                if name is None:
                    raise RunFileError(f'{self.path}: {channel.topic} has no schema and the bag '
                                       'metadata gives no type for it')
            cls = classes.get(name)
            if cls is None:
                cls = classes[name] = message_class(name)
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
    joint_msgs = msgs[topics[JOINT_STATES]]
    joint_stamps = header_stamps([m for _, m in joint_msgs])
    plan_log_ns, plan, runs_in_file = _plan_of_run(path, msgs[topics[PLAN]], joint_stamps,
                                                   run_index)
    params, model = _recorded_model(path, msgs, topics, plan_log_ns)
    t_ns, x, R = path_arrays(plan.poses)
    stop = _stop_of(path, msgs.get(topics[STOPS], ()), t_ns)
    end = t_ns[-1] if stop is None else stop.rest_ns      # a stopped run ends at rest
    in_plan = (joint_stamps >= t_ns[0]) & (joint_stamps <= end)
    js = [pair for pair, inside in zip(joint_msgs, in_plan) if inside]
    q, dq, Q = _joint_samples(path, [m for _, m in js], model)
    before, after = _bounding_samples(path, joint_msgs, joint_stamps, (t_ns[0], end), model)
    dyn = in_window([m for _, m in msgs[topics[DYNAMICS]]], t_ns[0], end)
    values = _dynamics_values(dyn, model)      # ~/dynamics decoded once: q'' and the terms too
    return RecordedRun(
        robot=model.name, model=model, rate_hz=params.rate_hz, plan_t_ns=t_ns, plan_x=x,
        plan_R=R, stamps_ns=joint_stamps[in_plan],
        receive_ns=np.array([log for log, _ in js], dtype=np.int64), q=q, dq=dq, Q=Q,
        ddq=values[:, 2], terms=values[:, 4:], terms_stamps_ns=header_stamps(dyn),
        dynamics=values, namespace=namespace, before=before, after=after,
        skips=stream_skips(msgs.get(DIAGNOSTICS, ()), namespace), run_index=run_index,
        runs_in_file=runs_in_file, stop=stop)


def _stop_of(path, stop_msgs, t_ns):
    """
    Return the `StopRecord` of the stop that cut the plan of stamps t_ns, or None.

    stop_msgs: (log time, std_msgs/String) of the controller's ~/stops in the file; a stop
    whose cut is not a stamp of the plan is an inconsistent file (RunFileError).
    """
    for _, msg in stop_msgs:
        try:
            stop = read_stop(msg.data)
        except ValueError as exc:
            raise RunFileError(f'{path}: a stop record is unreadable: {exc}') from None
        if stop.cut and stop.t_start_ns == int(t_ns[0]):
            if stop.cut_ns not in t_ns:
                raise RunFileError(f'{path}: the stop of the plan with t_start '
                                   f'{stop.t_start_ns} cuts it at {stop.cut_ns}, not a stamp '
                                   'of its plan')
            return stop
    return None


def _bounding_samples(path, joint_msgs, joint_stamps, t_ns, model):
    """
    Return (before, after): the samples just before t_start and just after t_end, or None.

    before: (stamp, receive, q, q') of the last one before t_start (q, q' in the chain's
    order; None if it has other joints or no velocities); after: (stamp, receive) of the first
    one after t_end. joint_msgs: (log time, JointState) of the file, joint_stamps their stamps
    (ns), t_ns the plan's stamps.
    """
    earlier = np.flatnonzero(joint_stamps < t_ns[0])
    later = np.flatnonzero(joint_stamps > t_ns[-1])
    before = after = None
    if len(earlier):
        i = int(earlier[np.argmax(joint_stamps[earlier])])
        try:
            q, dq, _ = _joint_samples(path, [joint_msgs[i][1]], model)
            before = int(joint_stamps[i]), int(joint_msgs[i][0]), q[0], dq[0]
        except (IndexError, ValueError, RunFileError):   # no velocities, other joints
            pass
    if len(later):
        i = int(later[np.argmin(joint_stamps[later])])
        after = int(joint_stamps[i]), int(joint_msgs[i][0])
    return before, after


def _in_effect(messages, log_ns):
    """Return the last of (log time, message) pairs received at or before log_ns (or the first)."""
    before = [m for t, m in messages if t <= log_ns]
    return before[-1] if before else messages[0][1]


def _recorded_model(path, msgs, topics, plan_log_ns):
    """
    Return (ModelParameters, ChainModel) in effect for the plan received at plan_log_ns.

    The parameters and description received last before the plan: the controller republishes
    ~/model_parameters when the payload changes, at the request of the next motion, which may
    come while the run before it is still being recorded (queued motions).
    """
    model_topic = topics[MODEL_PARAMETERS]
    try:
        params = read_model_parameters(_in_effect(msgs[model_topic], plan_log_ns).data)
    except ValueError as exc:
        raise RunFileError(f'{path}: {model_topic}: {exc}') from None
    try:
        model = params.chain(_in_effect(msgs[topics[DESCRIPTION]], plan_log_ns).data)
    except ModelError as exc:
        raise RunFileError(f'{path}: the recorded robot description is invalid: {exc}') from None
    return params, model


def _run_plans(plan_msgs, joint_stamps):
    """
    Return ([(log time ns, nav_msgs/Path)] of the runs, in order; plans over before received).

    A plan received after its last sample without any of its samples in the file (the latched
    plan of a motion over before the recording began) is not a run of it; one delivered late
    whose samples are in is (the recorder's rule, RunSplitter.new_run). plan_msgs: (log_time
    ns, Path); joint_stamps (M,) ns.
    """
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
        plans.append((log_time, plan))
        starts.add(t0)
    return plans, over


def _plan_of_run(path, plan_msgs, joint_stamps, run_index):
    """
    Return (log time ns, nav_msgs/Path, runs in the file) of run run_index of plan_msgs.

    plan_msgs: (log_time ns, Path); the runs as `_run_plans` counts them.
    """
    plans, over = _run_plans(plan_msgs, joint_stamps)
    if not 0 <= run_index < len(plans):
        older = (f' (and {over} received after its end, none of its samples in the file: not '
                 'a run)') if over else ''
        raise RunFileError(f'{path}: run {run_index} requested, the file has {len(plans)} '
                           f'plan(s){older}')
    return plans[run_index] + (len(plans),)


def run_spans(msgs, namespace='/'):
    """
    Return ((t_start, t_end) ns, ...) of the runs of the robot in namespace, as load_run counts.

    msgs: `read_messages` of the file for at least robot_topics(namespace).
    """
    topics = robot_topics(namespace)
    joint_stamps = header_stamps([m for _, m in msgs[topics[JOINT_STATES]]])
    plans, _ = _run_plans(msgs[topics[PLAN]], joint_stamps)
    return tuple((stamp_ns(plan.poses[0].header.stamp), stamp_ns(plan.poses[-1].header.stamp))
                 for _, plan in plans)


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


def _dynamics_values(dyn, model):
    """
    Return (M', 8, n): q, q', q'', Q (points[0]) and the four terms (points[1..4].effort).

    Columns in the chain's joint order (by the messages' joint_names); NaN where a message lacks
    a field.
    """
    out = np.full((len(dyn), len(DYNAMICS_FIELDS), model.n), np.nan)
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
