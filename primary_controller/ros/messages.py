# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Message classes by type name; builtin_interfaces/Time <-> integer nanoseconds (`stamps`)."""
import importlib
import threading

from builtin_interfaces.msg import Time

from ..recording.rosbag2 import split_type_name
from ..stamps import split_ns, stamp_ns  # noqa: F401 (stamp_ns: for the nodes)
from .taken import take_queued, TakeLoop, TakenGroup

TAKE_BATCH = 1000   # messages taken per topic and wake-up at most (a backlog takes several)


def message_class(type_name):
    """Return the Python class of a ROS message type name such as sensor_msgs/msg/JointState."""
    package, namespace, name = split_type_name(type_name)
    return getattr(importlib.import_module(f'{package}.{namespace}'), name)


def time_msg(ns):
    """Return the builtin_interfaces/Time of ns nanoseconds."""
    sec, nanosec = split_ns(int(ns))
    return Time(sec=sec, nanosec=nanosec)


class RawTopics:
    """
    Raw subscriptions of a node, their serialized messages kept per key, decoded on demand.

    topics: (key, message class, topic name) each, subscribed with qos and raw=True in a
    `taken.TakenGroup`: a thread of its own (`taken.TakeLoop`, every period_s) takes the bytes in
    batches, so that no executor runs a callback per message (at the 1 kHz stream, rclpy's
    executor fell behind on a loaded machine and the reader's queue overflowed); `messages` and
    `last` deserialize when asked. The thread ends with the node (or stop()).
    """

    def __init__(self, node, topics, qos, period_s=0.005):
        self.lock = threading.Lock()
        self.classes = {key: cls for key, cls, _ in topics}
        self.raw = {key: [] for key, _, _ in topics}
        group = TakenGroup()
        self.subscriptions = {key: node.create_subscription(cls, name, _ignore, qos, raw=True,
                                                            callback_group=group)
                              for key, cls, name in topics}
        self.failure = None
        self.loop = TakeLoop(f'{node.get_name()}_raw', period_s, self._take, self._failed,
                             lambda: tuple(self.subscriptions.values()))
        self.loop.start()

    def _take(self):
        more = False
        for key, subscription in self.subscriptions.items():
            taken = take_queued(subscription, TAKE_BATCH, raw=True)
            if taken is None:        # the node is being destroyed
                self.loop.finish()
                return False
            with self.lock:
                self.raw[key].extend(data for data, _ in taken)
            more |= len(taken) == TAKE_BATCH
        return more

    def _failed(self, exc):
        self.failure = exc

    def stop(self):
        """End the take thread (it ends by itself once the node is destroyed)."""
        self.loop.stop()

    def count(self, key):
        """Return how many messages of key were received."""
        with self.lock:
            return len(self.raw[key])

    def messages(self, key, start=0):
        """Return the messages of key received so far, from number start on, decoded."""
        from rclpy.serialization import deserialize_message
        with self.lock:
            raw = self.raw[key][start:]
        return [deserialize_message(r, self.classes[key]) for r in raw]

    def last(self, key):
        """Return the last message of key, decoded (None before the first)."""
        from rclpy.serialization import deserialize_message
        with self.lock:
            raw = self.raw[key][-1:]
        return deserialize_message(raw[0], self.classes[key]) if raw else None


def _ignore(_):
    pass
