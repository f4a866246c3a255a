# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's parameters and what they make: the options of the core, the lanes (robots).

One `ParamSpec` per parameter (control/parameters.py), defaults in config/recorder.yaml (a test
holds the two one to one); topic and namespace names are resolved here against the node's
namespace (relative names in each of `namespaces`). Every bad value is one line naming the
parameter and the value (`ConfigError`); an unusable output directory is an `OutputError`.
"""
import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..recording import rosbag2
from ..recording.lanes import LaneSpec, prepare_output_dir, RecordingOptions
from .parameters import config_defaults, ConfigError, ParamSpec, string_list

NODE_NAME = 'mcap_recorder'
DEFAULTS_FILE = 'recorder.yaml'
SPLITS = ('per_run', 'continuous')
STAMP_TOPIC = 'joint_states'   # plan_topic's sibling: stamped t_start + k / rate (interfaces.md)
MODEL_PARAMETERS = 'model_parameters'   # sibling of plan_topic: YAML with rate_hz (latched)
STOPS = 'stops'     # sibling of plan_topic: the controller's ~/stops (recording.stops)
NAMESPACE = re.compile(r'/|/?[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*/?')

# Every parameter of the node, in one place; config/recorder.yaml holds the defaults, one to one.
PARAMETERS = (
    ParamSpec('output_dir',
              'directory receiving one rosbag2 bag directory (NAME/NAME_0.mcap + metadata.yaml) '
              'per file; created if missing. Relative paths are relative to the working '
              'directory'),
    ParamSpec('topics',
              "topics to record. Relative names resolve against the recorder's namespace (root: "
              'joint_states -> /joint_states; in /left: /left/joint_states), or against each '
              'entry of namespaces; absolute ones are shared by all robots. * matches within '
              'one name level, ** across levels. Topics are discovered periodically and '
              'subscribed to when a publisher appears', array='string'),
    ParamSpec('namespaces',
              'robots to record into one recorder, by namespace (e.g. [/left, /right]; relative '
              "ones resolve against the recorder's namespace, / is the root): relative topics, "
              "plan_topic and joint_states resolve in each. per_run: each robot's runs go into "
              "files of its own, under output_dir/NAMESPACE (the root's in output_dir); "
              "continuous: one bag holds them all. [] = the recorder's own namespace only (one "
              'robot, files in output_dir)',
              array='string'),
    ParamSpec('split',
              'per_run: one bag per accepted trajectory, from the reception of a new plan_topic '
              'message to its last pose stamp (t_end) + run_tail_s; continuous: one bag for the '
              'whole session',
              choices=SPLITS),
    ParamSpec('compression',
              'MCAP chunk compression', choices=rosbag2.COMPRESSIONS),
    ParamSpec('chunk_size',
              'bytes of uncompressed data after which a chunk is closed (786432 as rosbag2)',
              low=1024, high=1 << 30),
    ParamSpec('max_unflushed_s',
              'bound on the age of data not yet on disk (s): the open chunk is written, flushed '
              'and fsynced before its oldest message gets older than this. A SIGKILL or a power '
              'loss loses at most this much',
              low=0.01, high=60.0),
    ParamSpec('run_tail_s',
              'per_run: seconds recorded after the last planned sample (t_end) before the bag '
              'is closed',
              low=0.0, high=60.0),
    ParamSpec('pre_roll_s',
              'per_run: messages received up to this long before the plan message (before '
              't_start if the plan came later) are written into its run (samples that overtook '
              "the plan message); a queued motion's run: up to this long before its t_start; 0 "
              'disables (s)',
              low=0.0, high=10.0),
    ParamSpec('late_plan_s',
              'messages are kept this long while no run is open (s), so that a plan message '
              'delivered after its samples still gets its whole run, with a WARN: a reliable '
              "message lost on the way is repeated at the writer's heartbeat (Fast DDS: 3 s). A "
              'plan that arrives after its end and starts before the oldest message kept (the '
              'latched plan of a motion over before the recorder started) starts no run. 0: no '
              'late plan starts one',
              low=0.0, high=60.0),
    ParamSpec('plan_topic',
              'nav_msgs/Path topic whose new messages start a run (header.stamp = t_start, last '
              'pose stamp = t_end); a plan whose t_end is already past starts one only as '
              'late_plan_s says. Its sibling model_parameters (latched YAML, rate_hz) gives the '
              'period of the samples that are checked for losses and completeness (written into '
              "each bag's custom_data), its sibling joint_states the samples checked, and its "
              "sibling stops (the controller's ~/stops) ends the run a stop cut at its rest. "
              'Relative: resolved in each namespace (root: /primary_controller/planned_path)'),
    ParamSpec('queue_depth',
              'subscription history depth (messages); at 1 kHz, 10000 is 10 s of slack',
              low=1, high=1000000),
    ParamSpec('discovery_period_s',
              'period of the topic discovery for patterns and not yet published topics (s)',
              low=0.01, high=10.0),
    ParamSpec('take_period_s',
              'period of the take thread (s): it wakes, takes every queued message of every '
              'topic and writes them as one batch in received order. Longer: fewer wake-ups, '
              'more messages per batch; the period used is at most max_unflushed_s / 5 (that '
              'bound taken within [5 ms, 50 ms]), for the flush bound',
              low=0.001, high=0.1),
)


@dataclass
class RecorderConfig:
    """Validated parameter values."""

    output_dir: Path
    topics: list
    namespaces: list
    split: str
    compression: str
    chunk_size: int
    max_unflushed_s: float
    run_tail_s: float
    pre_roll_s: float
    late_plan_s: float
    plan_topic: str
    queue_depth: int
    discovery_period_s: float
    take_period_s: float

    def recording_options(self):
        """Return the `RecordingOptions` of the core (`recording.recorder.Recorder`)."""
        return RecordingOptions(self.output_dir, self.split == 'per_run', self.compression,
                                self.chunk_size, self.max_unflushed_s, self.run_tail_s,
                                self.pre_roll_s, self.late_plan_s, self.queue_depth,
                                bool(self.namespaces))


def default_parameters():
    """Return the default parameter values: the ros__parameters of config/recorder.yaml."""
    return config_defaults(DEFAULTS_FILE, NODE_NAME)


def recorder_config(values):
    """Return the validated RecorderConfig of the declared values {name: value}: ConfigError."""
    values = dict(values)
    if not values['topics'] or not all(values['topics']):
        raise ConfigError(f'parameter topics={values["topics"] or []!r}: expected a non-empty '
                          'list of topic names or patterns')
    if not values['output_dir']:
        raise ConfigError("parameter output_dir='': expected a directory path")
    values['output_dir'] = Path(os.path.expanduser(values['output_dir']))
    values['namespaces'] = string_list('namespaces', values['namespaces'])
    for entry in values['namespaces']:
        if not NAMESPACE.fullmatch(entry):
            raise ConfigError(f'parameter namespaces={values["namespaces"]!r}: {entry!r} is '
                              'not a namespace (e.g. /left, left or / for the root)')
    return RecorderConfig(**values)


def resolve_namespace(entry, namespace):
    """Absolute namespace of an entry of `namespaces`: relative ones are in `namespace`."""
    if entry.startswith('/'):
        return '/' + entry.strip('/')
    return namespace.rstrip('/') + '/' + entry.strip('/')


def resolve_name(name, namespace, node_fqn):
    """Absolute topic name (or pattern) of a possibly relative or ~ name."""
    if name.startswith('/'):
        return name
    if name.startswith('~'):
        rest = name[1:].lstrip('/')
        return node_fqn + ('/' + rest if rest else '')
    return namespace.rstrip('/') + '/' + name


def topic_pattern(pattern):
    """Compiled regex of a topic pattern: * within one name level, ** across levels."""
    parts, i = [], 0
    while i < len(pattern):
        if pattern.startswith('**', i):
            parts.append('.*')
            i += 2
        elif pattern[i] == '*':
            parts.append('[^/]*')
            i += 1
        else:
            parts.append(re.escape(pattern[i]))
            i += 1
    return re.compile(''.join(parts) + r'\Z')


def lane_specs(config, namespace, node_fqn):
    """
    Return (shared patterns, a `LaneSpec` per robot): the namespaces given, else the node's.

    Absolute and ~ entries of `topics` are shared (every lane's run files hold them), relative
    ones are resolved in each namespace; so are plan_topic and the stamp topic. per_run with
    namespaces: each robot's files go into output_dir/NS (created here; `OutputError`). Raises
    ConfigError for a namespace given twice or a plan topic that several would share.
    """
    shared = [t for t in config.topics if t.startswith(('/', '~'))]
    relative = [t for t in config.topics if not t.startswith(('/', '~'))]
    shared_patterns = [topic_pattern(resolve_name(t, namespace, node_fqn)) for t in shared]
    namespaces = [resolve_namespace(entry, namespace) for entry in config.namespaces]
    namespaces = namespaces or [namespace]
    if len(set(namespaces)) < len(namespaces):
        raise ConfigError(f'parameter namespaces={config.namespaces!r}: resolves to '
                          f'{namespaces}: a namespace twice')
    specs = []
    for each in namespaces:
        plan_topic = resolve_name(config.plan_topic, each, node_fqn)
        out_dir = config.output_dir
        if config.namespaces and config.split == 'per_run' and each != '/':
            out_dir = out_dir / each.strip('/')
            prepare_output_dir(out_dir)
        specs.append(LaneSpec(
            each, plan_topic, plan_topic.rpartition('/')[0] + '/' + MODEL_PARAMETERS,
            plan_topic.rpartition('/')[0] + '/' + STAMP_TOPIC,
            tuple(topic_pattern(resolve_name(t, each, node_fqn)) for t in relative), out_dir,
            plan_topic.rpartition('/')[0] + '/' + STOPS))
    plans = [spec.plan_topic for spec in specs]
    if len(set(plans)) < len(plans):
        raise ConfigError(f'parameter plan_topic={config.plan_topic!r}: the same topic '
                          f'{plans[0]} for namespaces {", ".join(namespaces)}: give a '
                          'relative name (one plan topic per namespace)')
    return shared_patterns, specs
