# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
MCAP recorder node `mcap_recorder`: the controller's topics as rosbag2-compatible bags.

Thin ROS layer over `recording.recorder.Recorder` (the core: lanes, runs, pre-roll, files,
losses; no rclpy there): discovers the configured topics, subscribes with QoS matched to the
publishers (as rosbag2's ``Rosbag2QoS::adapt_request_to_offers`` in
``rosbag2_storage/src/rosbag2_storage/qos.cpp``), takes the serialized CDR bytes and hands them
unchanged to the core. Parameters: `recorder_config`. See docs/recorder.md.

Two threads. The executor (main thread) runs the discovery timer and the parameter services;
the data subscriptions sit in a callback group it never runs (`taken.TakenGroup`). The take
thread (`taken.TakeLoop`) wakes every `take_period_s` and runs a step of the core: take every
queued message of every subscription (raw CDR bytes + rmw info), merge them by received
timestamp, write them with one writer call per batch, end runs, run the flush bound; it polls
the message-lost events once a second (and the core when a file opens or closes). The core
alone touches the bags, the runs, the pre-roll and the latched copies. Under an rmw that gives
no reception times (rmw_cyclonedds_cpp: the take time, no sequence numbers) the receive times
are estimated from the send times (`TopicTake`).

CPU at the controller's 1 kHz stream (2 x 1000 messages/s, scripts/bench_recorder.py, 30 s on
a shared 2-core machine): ~7 % of a core, 0 lost; the former path (a subscription callback per
message on the executor) took 36-46 %. What bounds it: Fast DDS's shared-memory receive thread
(~3 %, no Python); the take thread (~3 %: per message ~7 us to take it, 5 of them in rclpy's
take_message, ~6 us to write it, ~2.5 us to close chunks: message index, zstd); the main thread
(~0.6 %: idle executor, discovery). An rclpy wait set instead of the periodic wake-up costs
more: alone it woke ~30 000 times a second here (88 %); with a 5 ms pause after each wake-up it
was ~1 point above the periodic one.
"""
import signal
import sys
import threading
import time
import traceback

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_rmw_implementation_identifier
from std_msgs.msg import String

from ..control.parameters import ConfigError
from ..control.recorder_config import (default_parameters, lane_specs, NODE_NAME, PARAMETERS,
                                       recorder_config)
from ..recording import rosbag2
from ..recording.lanes import flush_tick_s, OutputError, prepare_output_dir
from ..recording.recorder import DRAIN_TIMEOUT_S, Failure, Recorder
from .messages import message_class
from .node_main import init_ros, try_shutdown, unknown_arguments, warn_unmatched_params_files
from .parameters import declare, unknown_parameters
from .taken import poll_events, take_queued, TakeLoop, TakenGroup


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


def _ignore(*_):
    pass


# rmws whose message info carries no reception time and no publication sequence numbers:
# rmw_cyclonedds_cpp (jazzy, rmw_node.cpp message_info_from_sample_info) gives the time of the
# take as received_timestamp and RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED.
TAKE_TIME_RMWS = ('rmw_cyclonedds_cpp',)
SEQUENCE_UNSUPPORTED = 2 ** 64 - 1   # RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED


class TopicTake:
    """
    The core's take (see `Recorder`): raw messages of a recorded topic and their receive times.

    take_time_stamps: the rmw stamps a message with the time it is taken, not received
    (`TAKE_TIME_RMWS`). Then every queued message would be "received" at its take, after the
    batch's limit: the take would end after one message a topic (the recorder fell behind the
    1 kHz stream under Cyclone DDS, 100 messages/s, and closed the run with none of its
    samples). The receive time is then estimated as the send time (source_timestamp, this
    machine's system clock, the receive time's clock), not before the subscription was created
    (a latched message sent before) and not after the take.
    """

    def __init__(self, take_time_stamps):
        self.take_time_stamps = take_time_stamps
        self._since = {}     # topic name -> system clock ns when its subscription was created

    def subscribed(self, topic, wall_ns):
        """Note when topic's subscription was created (system clock, ns)."""
        self._since[topic.name] = wall_ns

    def received(self, topic, info):
        """Return a message's receive time (ns) from its rmw message info."""
        if not self.take_time_stamps:
            return info['received_timestamp']
        since = self._since.get(topic.name, 0)
        return min(info['received_timestamp'], max(info['source_timestamp'], since))

    def __call__(self, topic, limit, max_count):
        """
        Take up to max_count raw messages of a recorded topic.

        The take ends after the first message received after limit (ns). Return (items,
        publishers): items (received ns, topic, data, source ns, publication sequence number
        or None); None once the subscription is being destroyed.
        """
        taken = take_queued(topic.source, max_count, raw=True,
                            last=lambda info: self.received(topic, info) > limit)
        if taken is None:
            return None
        items = [(self.received(topic, info), topic, data, info['source_timestamp'],
                  _sequence(info['publication_sequence_number'])) for data, info in taken]
        try:
            return items, topic.source.get_publisher_count() if items else 0
        except InvalidHandle:
            return None


def _sequence(number):
    """Return a publication sequence number, None if the rmw gives none."""
    return None if number == SEQUENCE_UNSUPPORTED else number


def poll_message_lost(topics):
    """Bring the rmw message-lost counts of the topics up to date (their event handlers)."""
    poll_events([topic.source for topic in topics])


class RecorderNode(Node):
    """
    Records the configured topics into rosbag2-compatible MCAP bags.

    core_class: the core to record with (`recording.recorder.Recorder` or a subclass).
    """

    def __init__(self, core_class=Recorder, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.config = config = recorder_config(declare(self, PARAMETERS, default_parameters()))
        unknown = unknown_parameters(self, PARAMETERS)
        if unknown:
            self.get_logger().warning(unknown)
        prepare_output_dir(config.output_dir)
        shared, specs = lane_specs(config, self.get_namespace(),
                                   self.get_fully_qualified_name())
        self._topics = {}        # name -> Topic (discovery, main thread)
        self._skipped = set()
        self.taken_group = TakenGroup()
        self._lock = threading.Lock()
        self._new_topics = []    # subscribed, not yet handed to the core (under _lock)
        self._stop_wall_ns = None    # set at a stop request: later messages are not written
        closed_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._closed_pub = self.create_publisher(
            String, '~/closed_files', closed_qos,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self._take = TopicTake(get_rmw_implementation_identifier() in TAKE_TIME_RMWS)
        # The flush check leads the bound by a tick; a batch is taken at least once a tick.
        take_period_s = min(config.take_period_s, flush_tick_s(config.max_unflushed_s))
        self.create_timer(config.discovery_period_s, self._discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        # From here on the take thread alone uses the core (the main thread once it ended).
        self.core = core_class(
            config.recording_options(), specs, shared, clock_ns=self._now,
            log=self.get_logger(), take=self._take, closed=self._publish_closed,
            refresh_losses=poll_message_lost,
            sim_time=lambda: self.get_clock().ros_time_is_active)
        self._discover()
        self._loop = TakeLoop('mcap_recorder_take', take_period_s, self._step, self._take_failed,
                              lambda: [topic.source for topic in self.core.topics])
        self._loop.start()
        robots = (f' for namespaces {", ".join(spec.namespace for spec in specs)}'
                  if config.namespaces else '')
        self.get_logger().info(
            f'recording {", ".join(config.topics)}{robots} into {config.output_dir} '
            f'({config.split}, {config.compression}, '
            f'max_unflushed_s={config.max_unflushed_s})')

    def _now(self):
        return self.get_clock().now().nanoseconds

    def _publish_closed(self, path):
        if rclpy.ok(context=self.context):
            self._closed_pub.publish(String(data=path))

    # -- discovery (executor, main thread) -----------------------------------------------------
    def _discover(self):
        if self.core.failure:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or name in self._skipped or not self.core.wants(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue   # nothing offered yet: QoS unknown; look again next period
            self._subscribe(name, types, infos)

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
        topic = self.core.topic(name, type_name, offered_profiles(infos), type_hash,
                                qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)
        self._topics[name] = topic
        # Raw (serialized bytes), in a group no executor runs: the take thread takes them and
        # polls their message-lost events (rmw).
        self._take.subscribed(topic, time.time_ns())
        topic.source = self.create_subscription(
            cls, name, _ignore, qos, raw=True, callback_group=self.taken_group,
            event_callbacks=SubscriptionEventCallbacks(
                message_lost=lambda info, topic=topic: self.core.note_rmw_lost(
                    topic, info.total_count_change),
                use_default_callbacks=False))
        with self._lock:
            self._new_topics.append(topic)
        self.get_logger().info(
            f'subscribed to {name} [{type_name}] ({qos.reliability.name.lower()}, '
            f'{qos.durability.name.lower()}, depth {qos.depth})')

    # -- take thread ---------------------------------------------------------------------------
    def _step(self):
        """Hand new topics to the core, then a batch (True: more queued); at a stop, drain."""
        with self._lock:
            topics, self._new_topics = self._new_topics, []
        for topic in topics:
            self.core.adopt(topic)
        if self._stop_wall_ns is not None:
            self.core.drain(self._stop_wall_ns)
            self._loop.finish()
            return False
        more = self.core.step()
        if self.core.failure is not None:
            self._loop.finish()
        return more

    def _take_failed(self, err):
        """Log what the take thread raised; the node then stops with exit code 1."""
        self.get_logger().error(f'take thread: {err!r}\n{traceback.format_exc()}')
        self.core.failure = Failure('', repr(err))

    # -- stop (main thread) --------------------------------------------------------------------
    def drain(self):
        """Write what DDS received before now (the stop request); the take thread then ends."""
        self._stop_wall_ns = time.time_ns()
        self._loop.wake()
        self._loop.join(DRAIN_TIMEOUT_S + 2.0)

    def give_up(self):
        """Do not wait for the queues at a stop (a second signal): the drain ends at once."""
        self.core.give_up()
        self._loop.wake()

    def shutdown(self):
        """Stop the take thread, then finish the open files (summary, footer, metadata.yaml)."""
        self.core.abort()
        if not self._loop.stop(5.0):   # cannot happen short of a hung disk: leave the file
            self.get_logger().error('take thread did not stop; the open file is left for recover')
            return
        self.core.close_all('the recorder was stopped')


def main(args=None, core_class=Recorder):
    """
    Run the recorder until SIGINT/SIGTERM; return the exit code (see docs/recorder.md).

    0: stopped cleanly; 1: a file could not be written; 2: bad parameters or command line;
    128 + signal number: a second signal cut the stop drain short (the file is complete, the
    messages not written are counted in its metadata). core_class: as `RecorderNode`'s.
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
    problem = (init_ros(args, SignalHandlerOptions.NO)
               or unknown_arguments('recorder_node', args))
    if problem:
        print(f'[ERROR] [{NODE_NAME}]: {problem}', file=sys.stderr, flush=True)
        try_shutdown()
        return 2
    try:
        node = RecorderNode(core_class)
    except (ConfigError, OutputError) as err:
        print(f'[ERROR] [{NODE_NAME}]: {err}', file=sys.stderr, flush=True)
        try_shutdown()
        return 2 if isinstance(err, ConfigError) else 1
    nodes.append(node)
    warn_unmatched_params_files(node, args)
    if len(signals) > 1:
        node.give_up()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not signals and node.core.failure is None and rclpy.ok():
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
        failed = node.core.failure is not None
        if len(signals) > 1 and not failed:
            lost = node.core.drain_cut_short or 0
            log = node.get_logger().error if lost else node.get_logger().warning
            log(f'second signal ({signal.Signals(signals[1]).name}): stopped without waiting '
                f'for the queues; {lost} messages received before the first signal were not '
                'written')
        node.destroy_node()
        try_shutdown()
    if failed:
        return 1
    return 128 + signals[1] if len(signals) > 1 else 0


if __name__ == '__main__':
    sys.exit(main())
