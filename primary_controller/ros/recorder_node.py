"""
MCAP recorder node `mcap_recorder`: the controller's topics as rosbag2-compatible bags.

Thin ROS layer over `recording` (the rosbag2 layer and the run policy, no rclpy there):
discovers the configured topics, subscribes with QoS matched to the publishers (as rosbag2's
``Rosbag2QoS::adapt_request_to_offers`` in ``rosbag2_storage/src/rosbag2_storage/qos.cpp``),
and hands the serialized CDR bytes unchanged to the bag writer. See docs/recorder.md.

Two threads. The executor (main thread) runs the discovery timer and the parameter services;
the data subscriptions sit in a callback group it never runs (`taken.TakenGroup`). The take thread
wakes every `take_period_s`, takes every queued message of every subscription (raw CDR bytes +
rmw info), merges them by received timestamp and writes them with one writer call per batch; it
alone owns the bag, the run, the pre-roll and the latched copies, and runs the flush bound.

CPU at the controller's 1 kHz stream (2 x 1000 messages/s, scripts/bench_recorder.py, 30 s on
a shared 2-core machine): ~7 % of a core (6.8-7.3 % in 4 runs), 0 lost; the former path (a
subscription callback per message on the executor), alternating with it, took 36-46 %. What
bounds it: Fast DDS's shared-memory receive thread (~3 %, no Python); the take thread (~3 %:
per message ~7 us to take it, 5 of them in rclpy's take_message, ~6 us to write it, ~2.5 us to
close chunks: message index, zstd); the main thread (~0.6 %: idle executor, discovery). An
rclpy wait set instead of the periodic wake-up costs more: alone it woke ~30 000 times a second
here (88 %); with a 5 ms pause after each wake-up it was ~1 point above the periodic one.

Several robots (`namespaces`): a `Lane` per namespace, each with its plan, model-parameters and
stamp topics, its run and (per_run) its own run file, so that two robots' runs overlap freely;
continuous: one session file holds every lane. Without `namespaces`, one lane: the node's own
namespace, as for one robot. See docs/recorder.md, Namespaces and several robots.

Nothing is lost silently: gaps in the publication sequence numbers (every topic), holes in
the stamp grid of /joint_states inside a run, rmw message-lost events and messages not
written at a stop are counted, logged as ERRORs and written into the bag's custom_data; a run
cut short is marked incomplete (a WARN line, custom_data). See docs/recorder.md, Losses.
"""
import os
import re
import signal
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger_level, LoggingSeverity, set_logger_level
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from ..stamps import split_ns
from .messages import message_class
from .parameters import config_defaults, ConfigError, declare, ParamSpec, string_list
from .taken import TakenGroup
from ..recording import rosbag2
from ..recording.runs import (model_rate_hz, plan_period_ns, plan_span, PreRoll, Run,
                              RunSplitter)

NODE_NAME = 'mcap_recorder'
DEFAULTS_FILE = 'recorder.yaml'
SPLITS = ('per_run', 'continuous')
STAMP_TOPIC = 'joint_states'   # its samples are stamped t_start + k / rate (docs/interfaces.md)
DRAIN_TIMEOUT_S = 2.0
DRAIN_SETTLE_S = 0.05   # at a stop, queues still get this long for what DDS received before it
HORIZON_LAG_NS = 2_000_000   # a batch ends this long before its take: later arrivals wait a batch
TAKE_BATCH = 1000   # messages taken from one topic per batch (a backlog takes several)
MODEL_PARAMETERS = 'model_parameters'   # sibling of plan_topic: YAML with rate_hz (latched)
CUSTOM_DATA_PREFIX = 'primary_controller.'   # keys of ours in BagMetadata custom_data
LOSS_LOG_PERIOD_S = 1.0   # at most one ERROR line per second and kind of loss (totals in each)
NAMESPACE = re.compile(r'/|/?[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*/?')

# Every parameter of the node, in one place; config/recorder.yaml holds the defaults, one to one.
PARAMETERS = (
    ParamSpec('output_dir',
              'directory that receives one rosbag2 bag directory per file; created if missing'),
    ParamSpec('topics',
              'topics to record; relative names resolve against the node namespace (against '
              'each of namespaces when given); * matches within one name level, ** across '
              'levels'),
    ParamSpec('namespaces',
              'the robots to record, by namespace (relative ones resolve against the node '
              'namespace); [] = the node namespace. Relative topics, plan_topic and the stamp '
              'topic resolve in each; per_run: runs and files per namespace, in output_dir/NS',
              dynamic_typing=True),
    ParamSpec('split',
              'per_run: one bag per accepted trajectory (plan_topic message) from acceptance '
              'to t_end + run_tail_s; continuous: one bag for the whole session',
              choices=SPLITS),
    ParamSpec('compression', 'MCAP chunk compression', choices=rosbag2.COMPRESSIONS),
    ParamSpec('chunk_size', 'bytes of uncompressed data after which a chunk is closed',
              low=1024, high=1 << 30),
    ParamSpec('max_unflushed_s',
              'bound on the age of data not yet on disk: the open chunk is written, flushed '
              'and fsynced before its oldest message gets older than this (s)',
              low=0.01, high=60.0),
    ParamSpec('run_tail_s', 'per_run: seconds recorded after the last planned sample (t_end)',
              low=0.0, high=60.0),
    ParamSpec('pre_roll_s',
              'per_run: messages received up to this long before the plan message (before '
              't_start if the plan came later) are written into its run (samples that '
              'overtook the plan message); 0 disables (s)',
              low=0.0, high=10.0),
    ParamSpec('late_plan_s',
              'messages are kept this long while no run is open, so that a plan message '
              'delivered after its samples (a reliable message repeated after a lost packet: '
              'Fast DDS repeats at its heartbeat, 3 s) still gets its whole run; a plan that '
              'arrives after its end and starts before the oldest message kept (a latched plan '
              'of an earlier motion) starts none; 0: no late plan starts one (s)',
              low=0.0, high=60.0),
    ParamSpec('plan_topic',
              'nav_msgs/Path topic whose new messages start a run (header.stamp = t_start, '
              'last pose stamp = t_end); its sibling model_parameters (YAML, rate_hz) gives '
              'the period of the samples checked for losses; relative: one per namespace'),
    ParamSpec('queue_depth',
              'subscription history depth (messages); at 1 kHz, 10000 is 10 s of slack',
              low=1, high=1000000),
    ParamSpec('discovery_period_s',
              'period of the topic discovery for patterns and not yet published topics (s)',
              low=0.01, high=10.0),
    ParamSpec('take_period_s',
              'period of the take thread: it wakes, takes every queued message of every topic '
              'and writes them as one batch in received order (s)',
              low=0.001, high=0.1),
)


class OutputError(Exception):
    """The output directory or a bag file cannot be written."""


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


def default_parameters():
    """Return the default parameter values: the ros__parameters of config/recorder.yaml."""
    return config_defaults(DEFAULTS_FILE, NODE_NAME)


def declare_parameters(node):
    """Declare every parameter of PARAMETERS on the node; return the validated RecorderConfig."""
    values = declare(node, PARAMETERS, default_parameters())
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


def bag_name(prefix, stamp_ns):
    """Bag name from a UTC time, e.g. run_20261214T010203_123456789 (sorts by time)."""
    seconds, nanos = split_ns(int(stamp_ns))
    text = datetime.fromtimestamp(seconds, tz=timezone.utc).strftime('%Y%m%dT%H%M%S')
    return f'{prefix}_{text}_{nanos:09d}'


def offered_profiles(infos):
    """rosbag2 version-9 QoS dicts of the publishers' offered QoS profiles."""
    profiles = []
    for info in infos:
        qos = info.qos_profile
        profiles.append(rosbag2.qos_profile(
            int(qos.history), qos.depth, int(qos.reliability), int(qos.durability),
            qos.deadline.nanoseconds, qos.lifespan.nanoseconds, int(qos.liveliness),
            qos.liveliness_lease_duration.nanoseconds, qos.avoid_ros_namespace_conventions))
    return profiles


def request_qos(infos, depth):
    """Subscription QoS compatible with every publisher: reliable / transient local if all are."""
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


@dataclass(eq=False)
class Lane:
    """
    One robot (namespace): its plan, model-parameters and stamp topics and the run followed.

    per_run: also its own run file and pre-roll (files per namespace); continuous: the session
    file holds every lane's topics. With `namespaces` unset there is one lane, the node's own
    namespace, and label is '' (the log lines as before); else label is 'NS: '.
    """

    namespace: str
    plan_topic: str
    rate_topic: str
    stamp_topic: str
    patterns: list            # its relative `topics` entries, resolved in the namespace
    out_dir: Path             # where its per_run files go
    label: str
    splitter: RunSplitter
    pre_roll: PreRoll         # (log_time, (state, log, publish, data)) while no run is open
    #                           (continuous: the stamp topic's only, to count a late run's)
    run: Run = None
    span: object = None       # the PlanSpan of the open run
    run_lost: int = 0         # samples of the open run found missing so far (holes)
    rate_hz: float = None     # rate_hz of the latest model parameters
    file: object = None       # per_run: the open run file (_File)


@dataclass(eq=False)
class TopicState:
    """A recorded topic: type, offered QoS, subscription, roles and latched message."""

    name: str
    type_name: str
    profiles: list
    type_hash: str
    transient_local: bool
    subscription: object = None
    plan: Lane = None         # the lane whose plan topic it is: its new messages start runs
    rate: Lane = None         # ... model parameters topic: rate_hz, the samples' period
    stamped: Lane = None      # ... stamp topic: its header stamps tell when a run may close
    lanes: tuple = ()         # per_run: the lanes whose run files hold it
    latest: tuple = None      # (data, log_time, publish_time) of a latched topic
    # Losses (take thread; rmw_lost from the message-lost events it polls):
    last_seq: int = None      # publication sequence number of the last message taken
    publishers: int = 0       # matched publishers when the last batch was taken
    lost: int = 0             # messages never taken: gaps in the publication sequence numbers
    rmw_lost: int = 0         # messages rmw reported lost (message-lost events)

    def __post_init__(self):
        # More than a write per message:
        self.special = self.transient_local or self.plan is not None or self.rate is not None


@dataclass(eq=False)
class _File:
    """An open bag (take thread): its channels and the losses counted when it opened."""

    bag: object                 # rosbag2.Ros2BagWriter
    lane: Lane = None           # per_run: the lane whose run it holds; None: the session file
    channels: dict = field(default_factory=dict)       # TopicState -> channel id
    lost_at_open: dict = field(default_factory=dict)   # TopicState -> (lost, rmw_lost)


@dataclass
class _Failure:
    path: str
    reason: str


def _received(item):
    return item[0]


def _ignore(*_):
    pass


class RecorderNode(Node):
    """Records the configured topics into rosbag2-compatible MCAP bags."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.config = declare_parameters(self)
        self._prepare_output_dir()
        self._per_run = self.config.split == 'per_run'
        self._multi = bool(self.config.namespaces)   # several robots (or one named)
        self._lanes = self._make_lanes()
        self._single = len(self._lanes) == 1
        self._run_topics = {t for lane in self._lanes
                            for t in (lane.plan_topic, lane.rate_topic)}
        self._patterns = self._shared_patterns + [p for lane in self._lanes
                                                  for p in lane.patterns]
        self._topics = {}        # name -> TopicState (discovery, main thread)
        self._skipped = set()
        self._data_group = TakenGroup()
        self._lock = threading.Lock()
        self._new_topics = []    # subscribed, not yet taken from (under _lock)
        self._wake = threading.Event()
        self._stop_wall_ns = None    # set at a stop request: later messages are not written
        self._abort = False
        self._give_up = False        # a second signal: the stop drain ends at once
        self.drain_cut_short = None  # None, or the messages received before the stop not written
        self.failure = None
        self.closed_files = []
        self._loss_log = {}      # kind -> monotonic time of its last ERROR line (under _lock)
        # Owned by the take thread from its start on:
        self._taken = []         # TopicStates taken from
        self._carry = []         # taken items (received, state, data, info) for the next batch
        self._session_file = None    # continuous: the one _File (per_run: each lane's file)
        self._session = {'runs': 0, 'runs_incomplete': 0, 'samples_lost': 0}   # continuous
        closed_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._closed_pub = self.create_publisher(
            String, '~/closed_files', closed_qos,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        # The flush check leads the bound by a tick; a batch is taken at least once a tick.
        self._tick_s = max(0.005, min(0.05, self.config.max_unflushed_s / 5.0))
        self._take_period_s = min(self.config.take_period_s, self._tick_s)
        self._flush_lead_s = self._tick_s + HORIZON_LAG_NS / 1e9
        self.create_timer(self.config.discovery_period_s, self._discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        if not self._per_run:
            self._open_file(None, bag_name('session', self._now()))
        self._discover()
        self._thread = threading.Thread(target=self._take_loop, name='mcap_recorder_take',
                                        daemon=True)
        self._thread.start()
        robots = (f' for namespaces {", ".join(lane.namespace for lane in self._lanes)}'
                  if self._multi else '')
        self.get_logger().info(
            f'recording {", ".join(self.config.topics)}{robots} into {self.config.output_dir} '
            f'({self.config.split}, {self.config.compression}, '
            f'max_unflushed_s={self.config.max_unflushed_s})')

    # -- set-up --------------------------------------------------------------------------------
    def _prepare_output_dir(self, path=None):
        path = self.config.output_dir if path is None else path
        if path.exists() and not path.is_dir():
            raise OutputError(f'cannot use output_dir {str(path)!r}: not a directory')
        try:
            path.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix='.probe-', dir=path)
            os.close(fd)
            os.unlink(probe)
        except OSError as err:
            raise OutputError(f'cannot use output_dir {str(path)!r}: '
                              f'{err.strerror or err}') from None

    def _make_lanes(self):
        """
        Return a Lane per robot: the namespaces given, else the node's own namespace.

        Absolute and ~ entries of `topics` are shared (every lane's run files hold them), relative
        ones are resolved in each namespace; so are plan_topic and the stamp topic. Raises
        ConfigError for a namespace given twice or a plan topic that several would share.
        """
        ns, fqn, config = self.get_namespace(), self.get_fully_qualified_name(), self.config
        shared = [t for t in config.topics if t.startswith(('/', '~'))]
        relative = [t for t in config.topics if not t.startswith(('/', '~'))]
        self._shared_patterns = [topic_pattern(resolve_name(t, ns, fqn)) for t in shared]
        namespaces = [resolve_namespace(entry, ns) for entry in config.namespaces] or [ns]
        if len(set(namespaces)) < len(namespaces):
            raise ConfigError(f'parameter namespaces={config.namespaces!r}: resolves to '
                              f'{namespaces}: a namespace twice')
        lanes = []
        for namespace in namespaces:
            plan_topic = resolve_name(config.plan_topic, namespace, fqn)
            out_dir = config.output_dir
            if self._multi and self._per_run and namespace != '/':
                out_dir = out_dir / namespace.strip('/')
                self._prepare_output_dir(out_dir)
            lanes.append(Lane(
                namespace, plan_topic,
                plan_topic.rpartition('/')[0] + '/' + MODEL_PARAMETERS,
                resolve_name(STAMP_TOPIC, namespace, fqn),
                [topic_pattern(resolve_name(t, namespace, fqn)) for t in relative], out_dir,
                f'{namespace}: ' if self._multi else '', RunSplitter(config.run_tail_s),
                PreRoll(config.pre_roll_s, config.late_plan_s)))
        plans = [lane.plan_topic for lane in lanes]
        if len(set(plans)) < len(plans):
            raise ConfigError(f'parameter plan_topic={config.plan_topic!r}: the same topic '
                              f'{plans[0]} for namespaces {", ".join(namespaces)}: give a '
                              'relative name (one plan topic per namespace)')
        return lanes

    def _now(self):
        return self.get_clock().now().nanoseconds

    # -- discovery (executor, main thread) -----------------------------------------------------
    def _wanted(self, name):
        return (self._per_run and name in self._run_topics
                or any(p.match(name) for p in self._patterns))

    def _discover(self):
        if self.failure:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or name in self._skipped or not self._wanted(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue   # nothing offered yet: QoS unknown; look again next period
            self._subscribe(name, types, infos)

    def _roles(self, name):
        """Return (plan lane, rate lane, stamp lane, lanes whose run files hold the topic)."""
        def lane_of(attr):
            return next((lane for lane in self._lanes if getattr(lane, attr) == name), None)
        owners = tuple(lane for lane in self._lanes
                       if name in (lane.plan_topic, lane.rate_topic)
                       or any(p.match(name) for p in lane.patterns))
        return (lane_of('plan_topic'), lane_of('rate_topic'), lane_of('stamp_topic'),
                owners or tuple(self._lanes))

    def _subscribe(self, name, types, infos):
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{name} has several types {types}; recording {type_name}')
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'not recording {name}: type {type_name} not available')
            self._skipped.add(name)
            return
        type_hash = str(infos[0].topic_type_hash or '')
        if not type_hash.startswith('RIHS01_'):
            type_hash = ''
        qos = request_qos(infos, self.config.queue_depth)
        plan, rate, stamped, lanes = self._roles(name)
        state = TopicState(name, type_name, offered_profiles(infos), type_hash,
                           qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                           plan=plan, rate=rate, stamped=stamped, lanes=lanes)
        self._topics[name] = state
        # Raw (serialized bytes), in a group no executor runs: the take thread takes them and
        # polls their message-lost events (rmw).
        state.subscription = self.create_subscription(
            cls, name, _ignore, qos, raw=True, callback_group=self._data_group,
            event_callbacks=SubscriptionEventCallbacks(
                message_lost=lambda info, state=state: self._on_message_lost(state, info),
                use_default_callbacks=False))
        with self._lock:
            self._new_topics.append(state)
        self.get_logger().info(
            f'subscribed to {name} [{type_name}] ({qos.reliability.name.lower()}, '
            f'{qos.durability.name.lower()}, depth {qos.depth})')

    def _poll_message_lost(self):
        """Take the message-lost status of every subscription (take thread; taken.TakenGroup)."""
        for state in self._taken:
            for handler in state.subscription.event_handlers:
                # rclpy's EventHandler takes only after a wait set said it is ready: say so.
                handler._ready_to_take_data = True
                info = handler.take_data()
                if info is not None and info.total_count_change:
                    self._on_message_lost(state, info)

    def _on_message_lost(self, state, info):
        state.rmw_lost += info.total_count_change
        self._log_loss(('rmw', state.name),
                       f'rmw reports {info.total_count_change} messages of {state.name} lost '
                       f'({state.rmw_lost} so far)')

    def _log_loss(self, kind, text):
        """Log a loss as an ERROR, at most once per LOSS_LOG_PERIOD_S and kind (totals in it)."""
        now = time.monotonic()
        with self._lock:
            if now - self._loss_log.get(kind, -LOSS_LOG_PERIOD_S) < LOSS_LOG_PERIOD_S:
                return
            self._loss_log[kind] = now
        self.get_logger().error(text)

    # -- take thread ---------------------------------------------------------------------------
    def _take_loop(self):
        """Every take period: take what is queued, write it as one batch; the flush bound."""
        try:
            while not self._abort and self.failure is None:
                if self._stop_wall_ns is not None:
                    self._drain()
                    return
                self._adopt_new_topics()
                batch, more = self._take(time.time_ns() - HORIZON_LAG_NS)
                self._write_batch(batch)
                self._housekeeping()
                if not more:   # a topic still has a backlog beyond TAKE_BATCH: go on at once
                    self._wake.wait(self._take_period_s)
                    self._wake.clear()
        except Exception as err:  # noqa: B902 -- logged, then the node stops with exit code 1
            self.get_logger().error(f'take thread: {err!r}\n{traceback.format_exc()}')
            self.failure = _Failure('', repr(err))

    def _adopt_new_topics(self):
        with self._lock:
            states, self._new_topics = self._new_topics, []
        for state in states:
            self._taken.append(state)
            for file in self._files_of(state):
                self._add_channel(file, state)

    def _take(self, limit):
        """
        Take queued messages received up to limit (ns); return (batch, more).

        batch: items (received, state, data, info) sorted by received time. A topic stops at its
        first later message (kept for the next batch) or after TAKE_BATCH messages; then the
        batch ends at that topic's last received time and more is True.
        """
        items, later = [], []
        now = time.time_ns()
        for item in self._carry:   # received in the future: the system clock stepped back
            (items if item[0] <= limit or item[0] > now else later).append(item)
        held = {item[1] for item in later}   # these topics' next messages are later still
        end = limit
        for state in self._taken:
            if state in held:
                continue
            sub = state.subscription
            handle, cls = sub.handle, sub.msg_type
            take = handle.take_message
            count, received, sequence = 0, end, []
            try:
                with handle:   # as rclpy's executor takes messages
                    while True:
                        if count == TAKE_BATCH:   # more may be queued: the batch ends here
                            end = min(end, received)
                            break
                        taken = take(cls, True)
                        if taken is None:
                            break
                        info = taken[1]
                        sequence.append(info['publication_sequence_number'])
                        received = info['received_timestamp']
                        if received > limit:
                            later.append((received, state, taken[0], info))
                            break
                        items.append((received, state, taken[0], info))
                        count += 1
                    if sequence:
                        self._check_sequence(state, sequence, handle.get_publisher_count())
            except InvalidHandle:   # the subscription is being destroyed
                continue
        if end < limit:
            later += [item for item in items if item[0] > end]
            items = [item for item in items if item[0] <= end]
        items.sort(key=_received)
        self._carry = later
        return items, end < limit

    def _check_sequence(self, state, sequence, publishers):
        """
        Count the messages a topic lost before they were taken: publication sequence gaps.

        sequence: the publication sequence numbers taken, in take order; publishers: matched
        publishers after the take (so every publisher of a message taken is counted). Checked
        only while the topic has one publisher (sequence numbers are per publisher); a number
        not above the last one is a new publisher (restart): a fresh start.
        """
        single = publishers == 1 and state.publishers == 1
        state.publishers = publishers
        last, gaps, first_gap = state.last_seq, 0, None
        for seq in sequence:
            if seq is None or seq <= 0:   # the rmw gives no sequence numbers
                state.last_seq = None
                return
            if single and last is not None and seq > last + 1:
                gaps += seq - last - 1
                first_gap = first_gap or (last + 1, seq - 1)
            last = seq
        state.last_seq = last
        if gaps:
            state.lost += gaps
            self._log_loss(('sequence', state.name),
                           f'lost {gaps} messages of {state.name} before they were taken '
                           f'(publication sequence numbers {first_gap[0]}-{first_gap[1]}...; '
                           f'{state.lost} so far; queue_depth {self.config.queue_depth})')

    def _drain(self):
        """
        Write what DDS received up to the stop request; return once every topic is caught up.

        Caught up: a message received after the stop came in, or its queue held nothing from
        before the stop DRAIN_SETTLE_S after the request; at most DRAIN_TIMEOUT_S, or until a
        second signal (give_up). Then messages received before the stop and not written are
        counted (drain_cut_short).
        """
        stop_ns = self._stop_wall_ns
        start = time.monotonic()
        self._adopt_new_topics()
        caught_up = False
        while not self._abort and not self._give_up and self.failure is None:
            batch, more = self._take(stop_ns)
            self._write_batch(batch)
            done = {item[1] for item in self._carry if item[0] > stop_ns}
            elapsed = time.monotonic() - start
            if len(done) == len(self._taken) or (
                    not batch and not more and elapsed >= DRAIN_SETTLE_S):
                caught_up = True
                break
            if elapsed >= DRAIN_TIMEOUT_S:
                break
            if not batch:
                time.sleep(0.005)
        if not caught_up and self.failure is None:
            self.drain_cut_short = self._count_unwritten(stop_ns)
            if not self._give_up and self.drain_cut_short:
                self.get_logger().error(
                    f'{self.drain_cut_short} messages received before the stop were not '
                    f'written: the queues were not worked off within {DRAIN_TIMEOUT_S:g} s')
        self._carry = []

    def _count_unwritten(self, stop_ns):
        """Take (without writing) what is queued from before stop_ns; return it and the carry."""
        count = sum(1 for item in self._carry if item[0] <= stop_ns)
        for state in self._taken:
            handle, cls = state.subscription.handle, state.subscription.msg_type
            try:
                with handle:
                    for _ in range(self.config.queue_depth + 1):
                        taken = handle.take_message(cls, True)
                        if taken is None or taken[1]['received_timestamp'] > stop_ns:
                            break
                        count += 1
            except InvalidHandle:
                continue
        return count

    def _write_batch(self, batch):
        """Write a batch sorted by received time: one writer call per run of plain messages."""
        if not batch or self.failure:
            return
        sim_time = self.get_clock().ros_time_is_active
        plain = []   # (state, log_time, publish_time, data)
        for received, state, data, info in batch:
            log_time = received
            if sim_time or not log_time:
                log_time = self._now()
            publish_time = info['source_timestamp'] or log_time
            if state.special:
                self._write_plain(plain)
                plain = []
                self._record_special(state, data, log_time, publish_time)
                if self.failure:
                    return
            else:
                plain.append((state, log_time, publish_time, data))
        self._write_plain(plain)

    def _write_plain(self, items):
        """Write items (state, log_time, publish_time, data) into the files that hold them."""
        if not items:
            return
        if not self._per_run:
            self._write_file(self._session_file, items)
        elif self._single:
            self._write_lane(self._lanes[0], items)
        else:
            for lane in self._lanes:
                mine = [item for item in items if lane in item[0].lanes]
                if mine and not self.failure:
                    self._write_lane(lane, mine)

    def _write_lane(self, lane, items):
        """per_run: into the lane's run file, or its pre-roll while no run is open."""
        if lane.file is None:
            lane.pre_roll.add_many([(item[1], item) for item in items])
        else:
            self._write_file(lane.file, items)

    def _write_file(self, file, items):
        """Write items into one file; the runs it holds note their samples (holes)."""
        if file is None:
            return
        channels = file.channels
        self._guard(file, file.bag.write_batch, [(channels[s], t, p, d) for s, t, p, d in items])
        for lane in (self._lanes if file.lane is None else (file.lane,)):
            if lane.run is not None:
                holes = lane.run.note_samples([d for s, _, _, d in items if s.stamped is lane])
                if holes:
                    self._note_holes(lane, file, holes)
            elif file.lane is None:   # continuous: kept for a plan that may arrive late
                lane.pre_roll.add_many([(item[1], item) for item in items
                                        if item[0].stamped is lane])

    def _note_holes(self, lane, file, holes):
        run = lane.run
        lane.run_lost += sum(n for _, n in holes)
        k, n = holes[0]
        t = k * run.period_ns / 1e9
        self._log_loss(('samples', lane.namespace),
                       f'lost {n} samples of {lane.stamp_topic} in the run of {file.bag.path} '
                       f'(samples {k}-{k + n - 1} from t = {t:.3f} s; {lane.run_lost} lost in '
                       'the run so far)')

    def _record_special(self, state, data, log_time, publish_time):
        if state.transient_local:
            state.latest = (data, log_time, publish_time)
        lane = state.rate
        if lane is not None:
            lane.rate_hz = model_rate_hz(data) or lane.rate_hz
            if lane.run is not None:   # a run opened before them: a grid if none yet
                lane.run.set_period(plan_period_ns(lane.span, lane.rate_hz))
        written = None   # the new run file already holds this message (with the latched ones)
        if state.plan is not None and self._on_plan(state.plan, data, log_time):
            written = state.plan.file
        if self.failure:
            return
        if not self._per_run:
            file = self._session_file
            if file is not None:
                self._guard(file, file.bag.write_batch,
                            [(file.channels[state], log_time, publish_time, data)])
            return
        for lane in state.lanes:
            file = lane.file
            if file is not None and file is not written and not self.failure:
                self._guard(file, file.bag.write_batch,
                            [(file.channels[state], log_time, publish_time, data)])
            elif file is None and not state.transient_local:
                lane.pre_roll.add_many([(log_time, (state, log_time, publish_time, data))])

    def _on_plan(self, lane, data, log_time):
        """
        Start a run of the lane at a plan message if it is a new one still ahead.

        Or one delivered late whose samples were kept meanwhile (late_plan_s).

        per_run: the lane's open file closes and a new one opens (True: this message is in it);
        continuous: the run is followed in the session file.
        """
        try:
            span = plan_span(data)
        except (ValueError, IndexError, UnicodeDecodeError) as err:
            # A plan topic of another type: keep recording, no runs.
            self.get_logger().warning(f'cannot read {lane.plan_topic} as nav_msgs/Path: {err}',
                                      once=True)
            return False
        run, note = lane.splitter.new_run(span, self._now(), plan_period_ns(span, lane.rate_hz),
                                          lane.pre_roll.kept_from())
        if run is None:
            if note:
                self.get_logger().info(lane.label + note)
            return False
        if note:
            self.get_logger().warning(lane.label + note)
        if not self._per_run:
            self._end_run(lane, 'a new plan arrived')
            lane.run, lane.span, lane.run_lost = run, span, 0
            # The session file holds them already: the run counts the samples kept meanwhile.
            kept = lane.pre_roll.take(log_time, span.t_start)
            holes = run.note_samples([item[3] for item in kept])
            if holes:
                self._note_holes(lane, self._session_file, holes)
            return False
        if lane.file is not None:
            self._close_file(lane.file, 'a new plan arrived')
        file = self._open_file(lane, bag_name('run', span.t_start))
        if file is None:
            return False
        lane.run, lane.span, lane.run_lost = run, span, 0
        for state in self._taken:
            if state.transient_local and state.latest is not None and state in file.channels:
                cached, _, publish_time = state.latest
                self._guard(file, file.bag.write_batch,
                            [(file.channels[state], log_time, publish_time, cached)])
                if self.failure:
                    return True
        # Samples that arrived before the plan message (the stream may start first).
        self._write_lane(lane, lane.pre_roll.take(log_time, span.t_start))
        return True

    # -- runs (take thread) --------------------------------------------------------------------
    def _log_report(self, report, where):
        """INFO if the run is complete, else WARN (counts, where it stopped); ERROR for holes."""
        if report.complete:
            self.get_logger().info(f'{where} {report.describe()}')
        else:
            self.get_logger().warning(f'{where} {report.describe()}')
        if report.lost:
            self.get_logger().error(f'{where}: {report.describe_lost()}')

    def _end_run(self, lane, why):
        """continuous: the lane's open run ended; log its report and add it to the session's."""
        report = None if lane.run is None else lane.run.report(why)
        lane.run = None
        if report is None:
            return
        self._session['runs'] += 1
        self._session['runs_incomplete'] += not report.complete
        self._session['samples_lost'] += report.lost
        file = self._session_file
        self._log_report(report, f'{lane.label}run of t_start {report.t_start} in {file.bag.path}'
                         if file is not None else f'{lane.label}run of t_start {report.t_start}')

    def _loss_data(self, file):
        """custom_data entries of the messages lost since the file was opened."""
        p = CUSTOM_DATA_PREFIX
        lost, rmw = {}, {}
        for state in file.channels:
            lost_at_open, rmw_at_open = file.lost_at_open[state]
            lost[state.name] = state.lost - lost_at_open
            rmw[state.name] = state.rmw_lost - rmw_at_open
        data = {
            p + 'messages_lost': str(sum(lost.values())),
            p + 'messages_lost_by_topic': ', '.join(f'{t}: {n}' for t, n in lost.items() if n),
            p + 'rmw_messages_lost': str(sum(rmw.values())),
        }
        if self.drain_cut_short:
            data[p + 'messages_not_written_at_stop'] = str(self.drain_cut_short)
        return data

    # -- files (take thread; main thread once it ended) ----------------------------------------
    def _open_files(self):
        """Return the open files: the session file, or the lanes' run files."""
        if not self._per_run:
            return [self._session_file] if self._session_file is not None else []
        return [lane.file for lane in self._lanes if lane.file is not None]

    def _files_of(self, state):
        """Return the open files that hold the topic."""
        if not self._per_run:
            return [self._session_file] if self._session_file is not None else []
        return [lane.file for lane in state.lanes if lane.file is not None]

    def _add_channel(self, file, state):
        file.lost_at_open[state] = (state.lost, state.rmw_lost)
        file.channels[state] = self._guard(file, file.bag.add_topic, state.name,
                                           state.type_name, state.profiles, state.type_hash)

    def _open_file(self, lane, name):
        """Open a bag: the lane's run file (per_run) or the session file (lane None)."""
        out_dir = self.config.output_dir if lane is None else lane.out_dir
        try:
            bag = rosbag2.Ros2BagWriter(out_dir, name, self.config.compression,
                                        self.config.chunk_size, self.config.max_unflushed_s)
        except OSError as err:
            self._fail(str(out_dir / name), err)
            return None
        file = _File(bag, lane)
        if lane is None:
            self._session_file = file
        else:
            lane.file = file
        for state in self._taken:
            if lane is None or lane in state.lanes:
                self._add_channel(file, state)
                if self.failure:
                    return None
        self.get_logger().info(f'opened run file {bag.path}')
        return file

    def _detach(self, file):
        """Forget a file that is no longer open: no lane writes into it, its run is over."""
        if file.lane is None:
            if self._session_file is file:
                self._session_file = None
        elif file.lane.file is file:
            file.lane.file, file.lane.run = None, None

    def _close_file(self, file, why):
        """Finish a file; why: how its run ended if before t_end (see RunReport)."""
        p = CUSTOM_DATA_PREFIX
        lane = file.lane
        if lane is not None:
            report = None if lane.run is None else lane.run.report(why)
            custom = report.custom_data(p) if report is not None else {}
            if self._multi:
                custom[p + 'namespace'] = lane.namespace
        else:
            for each in self._lanes:
                self._end_run(each, why)
            report, custom = None, {p + k: str(v) for k, v in self._session.items()}
            if self._multi:
                custom[p + 'namespaces'] = ', '.join(each.namespace for each in self._lanes)
        custom.update(self._loss_data(file))
        self._detach(file)
        bag = file.bag
        try:
            path, count = bag.close(custom)
        except OSError as err:
            bag.abort()
            self._fail(str(bag.path), err)
            return
        self.closed_files.append(str(path))
        self.get_logger().info(f'closed run file {path} ({count} messages)')
        if report is not None:
            self._log_report(report, f'{lane.label}run file {path}')
        if custom[p + 'messages_lost'] != '0' or custom[p + 'rmw_messages_lost'] != '0':
            self.get_logger().error(
                f'{path}: {custom[p + "messages_lost"]} messages lost before they were taken '
                f'({custom[p + "messages_lost_by_topic"] or "-"}); rmw reported '
                f'{custom[p + "rmw_messages_lost"]} lost')
        if rclpy.ok(context=self.context):
            self._closed_pub.publish(String(data=str(path)))

    def _housekeeping(self):
        self._poll_message_lost()
        now = None
        for lane in self._lanes:
            run = lane.run
            if run is None:
                continue
            now = self._now() if now is None else now
            stamped = any(state.stamped is lane for state in self._taken)
            if not run.over(now, stamped):
                continue
            why = 'samples lost or the stream stopped' if lane.run_lost else 'the stream stopped'
            if self._per_run:
                if lane.file is not None:
                    self._close_file(lane.file, why)
            else:
                self._end_run(lane, why)
            if self.failure:
                return
        for file in self._open_files():
            self._guard(file, file.bag.mcap.flush_if_due, self._flush_lead_s)

    def _guard(self, file, func, *args):
        """Run an operation on a file; on an OSError stop recording with an error naming it."""
        try:
            return func(*args)
        except OSError as err:
            self._detach(file)
            file.bag.abort()
            self._fail(str(file.bag.path), err)
            return None

    def _fail(self, path, err):
        reason = err.strerror or str(err)
        self.failure = _Failure(path, reason)
        self.get_logger().error(f'cannot write {path}: {reason}; recording stopped '
                                '(earlier files are complete)')

    # -- stop (main thread) --------------------------------------------------------------------
    def drain(self):
        """Write what DDS received before now (the stop request); the take thread then ends."""
        self._stop_wall_ns = time.time_ns()
        self._wake.set()
        self._thread.join(DRAIN_TIMEOUT_S + 2.0)

    def give_up(self):
        """Do not wait for the queues at a stop (a second signal): the drain ends at once."""
        self._give_up = True
        self._wake.set()

    def shutdown(self):
        """Stop the take thread, then finish the open files (summary, footer, metadata.yaml)."""
        self._abort = True
        self._wake.set()
        self._thread.join(5.0)
        if self._thread.is_alive():   # cannot happen short of a hung disk: leave the file
            self.get_logger().error('take thread did not stop; the open file is left for recover')
            return
        for file in self._open_files():
            self._close_file(file, 'the recorder was stopped')


def _clean_rcl_error(text):
    """Return rcl's error text without its source locations and empty parts."""
    text = re.sub(r',? at \S+\.(?:c|cpp):\d+', '', str(text))
    text = text.replace('. Error: error not set', '').replace('failed to initialize rcl: ', '')
    return text.strip()


def command_line_problem(args, error):
    """
    Return one line naming what is wrong with the command line rclpy.init refused.

    args: the arguments given (sys.argv by default); error: the RCLError.
    """
    args = list(sys.argv if args is None else args)
    for flag, value in zip(args, args[1:] + ['']):
        if flag == '--params-file' and value and not os.path.isfile(value):
            return f'bad command line: --params-file {value}: no such file'
        if flag in ('-p', '--param') and value.endswith(':=') and ':=' not in value[:-2]:
            return f'bad command line: {flag} {value} gives parameter {value[:-2]} no value'
    return f'bad command line: {_clean_rcl_error(error)}'


def init_ros(args):
    """rclpy.init without our signal handlers; return None, or the line saying why it failed."""
    # rcl logs its own "Failed to parse global arguments" line before raising: silence it.
    level = get_logger_level('rcl')
    set_logger_level('rcl', LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as err:
        return command_line_problem(args, err)
    finally:
        if get_logger_level('rcl') == LoggingSeverity.FATAL:
            set_logger_level('rcl', level)
    return None


def main(args=None):
    """
    Run the recorder until SIGINT/SIGTERM; return the exit code (see docs/recorder.md).

    0: stopped cleanly; 1: a file could not be written; 2: bad parameters or command line;
    128 + signal number: a second signal cut the stop drain short (the file is complete, the
    messages not written are counted in its metadata).
    """
    # Our own SIGINT/SIGTERM handlers only set a flag: the spin loop then ends between two
    # callbacks, the take thread drains, so no file is left half-written and the closed_files
    # message still goes out. A second signal ends the drain at once.
    signals, nodes = [], []

    def on_signal(signum, frame):
        signals.append(signum)
        if len(signals) == 2 and nodes:
            nodes[0].give_up()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    problem = init_ros(args)
    if problem:
        print(f'[ERROR] [{NODE_NAME}]: {problem}', file=sys.stderr, flush=True)
        return 2
    try:
        node = RecorderNode()
    except (ConfigError, OutputError) as err:
        print(f'[ERROR] [{NODE_NAME}]: {err}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2 if isinstance(err, ConfigError) else 1
    nodes.append(node)
    if len(signals) > 1:
        node.give_up()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not signals and node.failure is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        if signals and rclpy.ok():
            node.get_logger().info(f'{signal.Signals(signals[0]).name}: stopping, writing '
                                   'what was received before it; another signal: at once')
            node.drain()
    except ExternalShutdownException:
        pass
    finally:
        node.shutdown()
        executor.remove_node(node)
        failed = node.failure is not None
        if len(signals) > 1 and not failed:
            lost = node.drain_cut_short or 0
            log = node.get_logger().error if lost else node.get_logger().warning
            log(f'second signal ({signal.Signals(signals[1]).name}): stopped without waiting '
                f'for the queues; {lost} messages received before the first signal were not '
                'written')
        node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        return 1
    return 128 + signals[1] if len(signals) > 1 else 0


if __name__ == '__main__':
    sys.exit(main())
