# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's take thread in-process: backlogs on several topics, batches, the stop drain.

The take thread is held (the core's step blocks on a gate) while bursts queue up on three
topics, with the core's take batch cut to 100 so that a backlog takes many batches; the file must
then hold every message once, in received-time order in the file, each topic in publish order.
The seam: RecorderNode(core_class=...), a `Recorder` whose public step() waits at the gate.
"""
import threading
import time

import rclpy
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from primary_controller.recording.recorder import DRAIN_TIMEOUT_S, Recorder
from primary_controller.ros import recorder_node

TOPICS = ['/take_test/a', '/take_test/b', '/take_test/c']
ROUNDS = 800   # a burst: topic i gets i + 1 messages a round (800, 1600, 2400; TAKE_BATCH 100)


class Gate:
    """Blocks the take thread in its next step until opened; skip: that step takes nothing."""

    def __init__(self, skip=False):
        self.skip = skip
        self.opened = threading.Event()
        self.reached = threading.Event()


class GatedRecorder(Recorder):
    """The core with batches of 100 messages a topic; a step waits at its gate, if given."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, take_batch=100, **kwargs)
        self.gate = None
        self.written = 0      # messages handed to write() (by the take thread or the drain)

    def write(self, batch):
        """Write a batch; count its messages."""
        super().write(batch)
        self.written += len(batch)

    def step(self):
        """Wait at the gate once (nothing is taken meanwhile), then take a batch unless skip."""
        gate, self.gate = self.gate, None
        if gate is not None:
            gate.reached.set()
            gate.opened.wait(30.0)
            if gate.skip:
                return False
        return super().step()


class InProcessRecorder:
    """A RecorderNode with its executor (discovery) on a thread, publishers of TOPICS."""

    def __init__(self, context, output_dir):
        self.output_dir = output_dir
        self.pub_node = rclpy.create_node('take_test_pub', context=context)
        qos = QoSProfile(depth=len(TOPICS) * ROUNDS, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = [self.pub_node.create_publisher(String, t, qos) for t in TOPICS]
        overrides = [Parameter('output_dir', value=str(output_dir)),
                     Parameter('split', value='continuous'),
                     Parameter('topics', value=['/take_test/*']),
                     Parameter('discovery_period_s', value=0.05)]
        self.node = recorder_node.RecorderNode(GatedRecorder, context=context,
                                               parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self._spin, daemon=True)
        self.spinner.start()
        deadline = time.monotonic() + 10.0
        while not self._subscribed():
            assert time.monotonic() < deadline, 'recorder did not subscribe'
            time.sleep(0.02)
        time.sleep(0.3)   # the recorder's side of the matching settles

    def _subscribed(self):
        return (all(p.get_subscription_count() > 0 for p in self.pubs)
                and len(self.node.core.topics) == len(TOPICS))

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:   # the executor is shut down
            pass

    def publish_burst(self, burst=0):
        """
        Publish burst number `burst`: ROUNDS rounds of i + 1 messages on topic i; wait for acks.

        Uneven, so that topics reach TAKE_BATCH at different times: a batch must end where the
        first topic did, or later batches would hold earlier messages of that topic.
        """
        for k in range(burst * ROUNDS, (burst + 1) * ROUNDS):
            for i, (topic, pub) in enumerate(zip(TOPICS, self.pubs)):
                for j in range(i + 1):
                    pub.publish(String(data=f'{topic} {k * (i + 1) + j}'))
        for pub in self.pubs:
            assert pub.wait_for_all_acked(Duration(seconds=10.0))

    def stop(self):
        """Stop as main() does: drain, then finish the file; return the bag's .mcap path."""
        self.executor.shutdown(timeout_sec=2.0)
        self.spinner.join(2.0)
        self.node.drain()
        self.node.shutdown()
        assert self.node.core.failure is None
        self.node.destroy_node()
        self.pub_node.destroy_node()
        (path,) = self.output_dir.glob('*/*.mcap')
        return path


def messages_in_file_order(path):
    """Return [(topic, log_time, sequence, text)] in the order of the records in the file."""
    channels, out = {}, []
    with open(path, 'rb') as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                text = deserialize_message(record.data, String).data
                out.append((channels[record.channel_id], record.log_time, record.sequence, text))
    return out


def wait_written(rec, count, timeout=20.0):
    """Wait until the core wrote count messages."""
    deadline = time.monotonic() + timeout
    while rec.node.core.written < count:
        assert time.monotonic() < deadline, f'{rec.node.core.written} of {count} written'
        time.sleep(0.01)


def check_complete_and_ordered(path, bursts):
    """Every message of `bursts` bursts once; file order = received order; topics in order."""
    messages = messages_in_file_order(path)
    log_times = [m[1] for m in messages]
    assert log_times == sorted(log_times)      # written in received-time order
    for i, topic in enumerate(TOPICS):
        count = ROUNDS * (i + 1) * bursts
        mine = [m for m in messages if m[0] == topic]
        assert [m[3] for m in mine] == [f'{topic} {n}' for n in range(count)]
        assert [m[2] for m in mine] == list(range(1, count + 1))


def test_backlogs_on_several_topics_are_written_whole_and_in_received_order(context, tmp_path):
    rec = InProcessRecorder(context, tmp_path)
    try:
        rec.node.core.gate = gate = Gate()     # held in its next step; then it takes
        assert gate.reached.wait(5.0)
        rec.publish_burst()           # 800 + 1600 + 2400 queued: 8 to 24 batches of 100
        gate.opened.set()
        burst = ROUNDS * sum(range(1, len(TOPICS) + 1))
        wait_written(rec, burst)      # worked off by the take thread
        rec.publish_burst(1)          # and a second backlog while it runs
        wait_written(rec, 2 * burst)
    finally:
        path = rec.stop()
    check_complete_and_ordered(path, bursts=2)


def test_a_stop_drains_a_backlog_received_before_it(context, tmp_path):
    rec = InProcessRecorder(context, tmp_path)
    try:
        rec.node.core.gate = gate = Gate(skip=True)   # nothing taken before the stop
        assert gate.reached.wait(5.0)
        rec.publish_burst()
        opener = threading.Timer(0.2, gate.opened.set)   # once the stop was requested
        opener.start()
        stop_requested = time.monotonic()
    finally:
        path = rec.stop()
    assert time.monotonic() - stop_requested < DRAIN_TIMEOUT_S + 1.0
    check_complete_and_ordered(path, bursts=1)


def test_the_executor_does_not_spin_on_queued_data(context, tmp_path):
    """
    Data waiting for the take thread does not wake the executor (it spun at 97 % of a core).

    With the take thread held and messages queued, the executor filters its entities once per
    wake-up (discovery timer, 20 Hz here): a few hundred can_execute calls in 0.5 s. When the
    data group let the message-lost events be waited on, rmw_fastrtps reported them ready while
    data was queued and the executor looped: tens of thousands.
    """
    rec = InProcessRecorder(context, tmp_path)
    try:
        rec.node.core.gate = gate = Gate(skip=True)   # held: nothing is taken
        assert gate.reached.wait(5.0)
        rec.publish_burst()
        calls = []
        group = rec.node.taken_group
        can_execute = group.can_execute
        group.can_execute = lambda entity: calls.append(entity) or can_execute(entity)
        time.sleep(0.5)
        group.can_execute = can_execute
        gate.opened.set()
    finally:
        rec.stop()
    assert len(calls) < 1000, f'{len(calls)} can_execute calls in 0.5 s: the executor spins'
