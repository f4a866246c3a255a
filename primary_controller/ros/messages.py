"""Message classes by type name; builtin_interfaces/Time <-> integer nanoseconds (`stamps`)."""
import importlib
import threading

from builtin_interfaces.msg import Time

from ..recording.rosbag2 import split_type_name
from ..stamps import join_ns, split_ns


def message_class(type_name):
    """Return the Python class of a ROS message type name such as sensor_msgs/msg/JointState."""
    package, namespace, name = split_type_name(type_name)
    return getattr(importlib.import_module(f'{package}.{namespace}'), name)


def stamp_ns(stamp):
    """Return the nanoseconds of a builtin_interfaces/Time (or Duration)."""
    return join_ns(int(stamp.sec), int(stamp.nanosec))


def time_msg(ns):
    """Return the builtin_interfaces/Time of ns nanoseconds."""
    sec, nanosec = split_ns(int(ns))
    return Time(sec=sec, nanosec=nanosec)


class RawTopics:
    """
    Raw subscriptions of a node, their serialized messages kept per key, decoded on demand.

    topics: (key, message class, topic name) each, subscribed with qos and raw=True, so that the
    executor only appends bytes; `messages` and `last` deserialize when asked.
    """

    def __init__(self, node, topics, qos):
        self.lock = threading.Lock()
        self.classes = {key: cls for key, cls, _ in topics}
        self.raw = {key: [] for key, _, _ in topics}
        for key, cls, name in topics:
            node.create_subscription(cls, name, self._keeper(self.raw[key]), qos, raw=True)

    def _keeper(self, kept):
        def keep(raw):
            with self.lock:
                kept.append(raw)
        return keep

    def count(self, key):
        """Return how many messages of key were received."""
        with self.lock:
            return len(self.raw[key])

    def messages(self, key):
        """Return every message of key received so far, decoded."""
        from rclpy.serialization import deserialize_message
        with self.lock:
            raw = list(self.raw[key])
        return [deserialize_message(r, self.classes[key]) for r in raw]

    def last(self, key):
        """Return the last message of key, decoded (None before the first)."""
        from rclpy.serialization import deserialize_message
        with self.lock:
            raw = self.raw[key][-1:]
        return deserialize_message(raw[0], self.classes[key]) if raw else None
