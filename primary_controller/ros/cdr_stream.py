# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Pre-serialized fixed-rate messages: a whole plan's CDR bytes built at once with numpy.

A message type with fixed-length arrays (JointState, JointTrajectory of one shape) serializes to
the same byte layout for every sample: only the stamp and the float64 values change. The layout
is learnt once by serializing a template with sentinel values through rclpy (so it is exactly what
rclpy would send), then a plan's N messages are written as one (N, L) uint8 array, and the
per-tick path only publishes a row (`Publisher.publish` accepts serialized bytes).

rclpy's `serialize_message` is not quite the wire format: rmw_fastrtps sizes its buffer by an
estimate (64 bytes too many for a 2-joint JointTrajectory, not zeroed) and leaves alignment
padding unwritten, while a publisher sends the exact length with zeroed padding. `canonical`
turns the former into the latter (shortest prefix that deserializes to the message, padding
bytes found by flipping each byte), so every row is byte for byte what an rclpy publisher sends
for the same message (test_cdr_stream holds them to each other over DDS).
"""
import os
import sys

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from ..stamps import join_ns, split_ns

_SEC = 0x5A5B5C00
_NSEC = 0x1A2B3C00


class FixedLayout:
    """Byte layout of a message whose float64 fields and time stamps change per sample."""

    def __init__(self, make_message, n_values, n_times=1):
        """make_message(values, times) -> msg: values n_values floats, times [(sec, nanosec)]."""
        sentinels = [1.0e300 * (1.0 + (k + 1) * 2.0 ** -20) for k in range(n_values)]
        marks = [(_SEC + k, _NSEC + k) for k in range(n_times)]
        message = make_message(sentinels, marks)
        blob = serialize_message(message)
        self.value_offsets = np.array([blob.index(np.float64(s).tobytes()) for s in sentinels])
        self.time_offsets = []
        for sec, nsec in marks:
            so = _all_offsets(blob, np.uint32(sec).tobytes())
            no = _all_offsets(blob, np.uint32(nsec).tobytes())
            if len(so) != len(no) or not so:
                raise RuntimeError('time stamp not found in the serialized template')
            self.time_offsets.append((so, no))
        # The message ends with one of these fields (an array of values or a time).
        end = max([int(o) + 8 for o in self.value_offsets]
                  + [o + 4 for _, no in self.time_offsets for o in no])
        self.template = np.frombuffer(canonical(blob, message, end), dtype=np.uint8).copy()
        # Check the layout: what encode() writes must deserialize to the intended message.
        probe = [float(k) + 0.25 for k in range(n_values)]
        times = [(12 + k, 34 + k) for k in range(n_times)]
        expected = make_message(probe, times)
        got = self.encode(np.array([probe]),
                          np.array([[join_ns(s, ns) for s, ns in times]]))[0].tobytes()
        if deserialize_message(got, type(expected)) != expected:
            raise RuntimeError('fixed CDR layout check failed')

    def encode(self, values, times_ns, out=None):
        """
        Return (N, L) uint8 serialized messages; values (N, n_values), times_ns (N, n_times).

        out: an (N, L) uint8 array to write them into (e.g. shared memory), else a new one.
        """
        values = np.ascontiguousarray(values, dtype='<f8')
        N = len(values)
        buf = np.empty((N, len(self.template)), dtype=np.uint8) if out is None else out
        buf[:] = self.template
        vb = values.view(np.uint8).reshape(N, -1, 8)
        for i, off in enumerate(self.value_offsets):
            buf[:, off:off + 8] = vb[:, i]
        if self.time_offsets:   # (a Float64MultiArray has none)
            times_ns = np.asarray(times_ns, dtype=np.int64).reshape(N, -1)
            for k in range(len(self.time_offsets)):
                self.set_times(buf, times_ns[:, k], k)
        return buf

    def set_times(self, buf, times_ns, group=0):
        """Write times_ns (N,) ns into time group `group` of the serialized rows buf (N, L)."""
        so, no = self.time_offsets[group]
        sec, nsec = stamp_bytes(times_ns)
        for off in so:
            buf[:, off:off + 4] = sec
        for off in no:
            buf[:, off:off + 4] = nsec


def stamp_bytes(times_ns):
    """Return the CDR bytes (N, 4) of the sec (int32) and nanosec (uint32) of times_ns (N,) ns."""
    sec, nanosec = split_ns(np.asarray(times_ns, dtype=np.int64).reshape(-1))
    return (sec.astype('<i4').view(np.uint8).reshape(-1, 4),
            nanosec.astype('<u4').view(np.uint8).reshape(-1, 4))


def canonical(blob, message, length):
    """
    Return the wire bytes of a serialized message: length bytes, alignment padding zeroed.

    blob: rclpy's serialize_message(message) (may be longer, padding unwritten); length: the end
    of the message's last field. A padding byte is one whose value does not change what the
    bytes deserialize to; the probes that fail (a flipped length field) make rmw print to
    stderr, which is silenced meanwhile.
    """
    kind = type(message)
    out = bytearray(blob[:length])
    if deserialize_message(bytes(out), kind) != message:
        raise RuntimeError(f'{kind.__name__}: the serialized template does not round-trip')
    with _quiet_stderr():
        for i in range(4, len(out)):
            if out[i]:
                out[i] ^= 0xFF
                try:
                    padding = deserialize_message(bytes(out), kind) == message
                except Exception:   # a length or count: not padding
                    padding = False
                out[i] ^= 0xFF
                if padding:
                    out[i] = 0
    return bytes(out)


class _quiet_stderr:
    """Send file descriptor 2 to /dev/null for a while (rmw's C code prints there)."""

    def __enter__(self):
        sys.stderr.flush()
        self.saved = os.dup(2)
        with open(os.devnull, 'wb') as null:
            os.dup2(null.fileno(), 2)

    def __exit__(self, *exc):
        os.dup2(self.saved, 2)
        os.close(self.saved)


def _all_offsets(blob, needle):
    out, start = [], 0
    while True:
        i = blob.find(needle, start)
        if i < 0:
            return out
        out.append(i)
        start = i + 1


class SequenceLayout:
    """
    A message whose only variable part is a sequence of fixed-layout elements, with numpy.

    make(n, values, times) builds the message with n elements from values (per element
    `width` float64) and times ((sec, nanosec) pairs: [0] the header's, [1 + k] element k's).
    From element 1 on, every element starts 8-byte aligned and has the same stride; element 0
    may differ in padding. Both layouts are learnt from rclpy's serialization of 0-3 element
    templates with sentinel values, and checked by deserializing an encoded 5-element message.
    """

    def __init__(self, make, width, kind):
        self._make = make
        count = 3
        sentinels = np.array([1.0e300 * (1.0 + (k + 1) * 2.0 ** -20)
                              for k in range(width * count)])
        marks = [(_SEC + k, _NSEC + k) for k in range(count + 1)]
        messages = [make(n, sentinels, marks) for n in range(4)]
        blobs = [serialize_message(m) for m in messages]
        # An element ends with its last value or its time, whichever comes last.
        ends = [len(blobs[0])]
        for n in range(1, 4):
            last_value = blobs[n].index(np.float64(sentinels[width * n - 1]).tobytes()) + 8
            last_time = _all_offsets(blobs[n], np.uint32(marks[n][1]).tobytes())[-1] + 4
            ends.append(max(last_value, last_time))
        blobs = [canonical(b, m, e) for b, m, e in zip(blobs, messages, ends)]
        if not (len(blobs[2]) - len(blobs[1]) == len(blobs[3]) - len(blobs[2])):
            raise RuntimeError(f'{kind.__name__} layout is not periodic')
        t3 = blobs[3]
        self.width = width
        self.count_offset = len(blobs[0]) - 4
        self.e1 = len(blobs[1])
        self.stride = len(t3) - len(blobs[2])
        self.template = np.frombuffer(t3, dtype=np.uint8).copy()
        self.values = [[t3.index(np.float64(sentinels[width * k + i]).tobytes())
                        for i in range(width)] for k in range(2)]
        self.times = [(_all_offsets(t3, np.uint32(sec).tobytes()),
                       _all_offsets(t3, np.uint32(nanosec).tobytes()))
                      for sec, nanosec in marks[:3]]
        probe = np.arange(5 * width, dtype=float).reshape(5, width) * 0.5 + 0.125
        times = np.array([join_ns(7, 11 * k) for k in range(5)], dtype=np.int64)
        got = self.encode_elements(probe, times, join_ns(5, 3))
        marks = [(5, 3)] + [split_ns(int(t)) for t in times]
        if deserialize_message(got, kind) != make(5, probe.ravel(), marks):
            raise RuntimeError(f'{kind.__name__} layout check failed')

    def encode_elements(self, values, times_ns, header_ns):
        """Return the serialized message of N elements: values (N, width), times (N,) ns."""
        N = len(values)
        values = np.ascontiguousarray(values, dtype='<f8')
        buf = np.empty(self.e1 + (N - 1) * self.stride, dtype=np.uint8)
        buf[:self.e1] = self.template[:self.e1]
        rest = buf[self.e1:].reshape(N - 1, self.stride)
        rest[:] = self.template[self.e1:self.e1 + self.stride]
        buf[self.count_offset:self.count_offset + 4] = np.frombuffer(
            np.uint32(N).tobytes(), np.uint8)
        vb = values.view(np.uint8).reshape(N, self.width, 8)
        for i, off in enumerate(self.values[0]):
            buf[off:off + 8] = vb[0, i]
        for i, off in enumerate(self.values[1]):
            rest[:, off - self.e1:off - self.e1 + 8] = vb[1:, i]
        times_ns = np.asarray(times_ns, dtype=np.int64)
        sec, nsec = stamp_bytes(times_ns)
        hs, hn = split_ns(int(header_ns))
        for off in self.times[0][0]:
            buf[off:off + 4] = np.frombuffer(np.int32(hs).tobytes(), np.uint8)
        for off in self.times[0][1]:
            buf[off:off + 4] = np.frombuffer(np.uint32(hn).tobytes(), np.uint8)
        for off in self.times[1][0]:
            buf[off:off + 4] = sec[0]
        for off in self.times[1][1]:
            buf[off:off + 4] = nsec[0]
        for off in self.times[2][0]:
            rest[:, off - self.e1:off - self.e1 + 4] = sec[1:]
        for off in self.times[2][1]:
            rest[:, off - self.e1:off - self.e1 + 4] = nsec[1:]
        return buf.tobytes()


class PathLayout(SequenceLayout):
    """Serialized nav_msgs/Path of N stamped poses in one frame (`SequenceLayout`)."""

    def __init__(self, frame_id):
        from nav_msgs.msg import Path
        super().__init__(lambda n, vals, times: _path_message(Path, frame_id, n, vals, times),
                         7, Path)

    def encode(self, x, quat, stamps_ns, header_ns):
        """Return the serialized Path: positions x (N, 3), quaternions (N, 4) x y z w, stamps."""
        return self.encode_elements(np.concatenate([x, quat], axis=1), stamps_ns, header_ns)


TRAJECTORY_FIELDS = ('positions', 'velocities', 'accelerations', 'effort')


class TrajectoryLayout(SequenceLayout):
    """
    Serialized trajectory_msgs/JointTrajectory of N points (`SequenceLayout`).

    Each point has the chosen fields (of positions, velocities, accelerations and effort; the
    others empty) for the n joints and its time_from_start; header.stamp is the start.
    """

    def __init__(self, joint_names, frame_id, fields=TRAJECTORY_FIELDS):
        from trajectory_msgs.msg import JointTrajectory
        names = list(joint_names)
        self.fields = tuple(f for f in TRAJECTORY_FIELDS if f in fields)
        super().__init__(lambda k, vals, times: _trajectory_message(
            JointTrajectory, names, frame_id, self.fields, k, vals, times),
            len(self.fields) * len(names), JointTrajectory)

    def encode(self, q, dq, ddq, effort, from_start_ns, start_ns):
        """Return the serialized trajectory of (N, n) q, q', q'', effort (the chosen fields)."""
        given = dict(zip(TRAJECTORY_FIELDS, (q, dq, ddq, effort)))
        return self.encode_elements(np.concatenate([given[f] for f in self.fields], axis=1),
                                    from_start_ns, start_ns)


def _trajectory_message(JointTrajectory, names, frame_id, fields, k, vals, times):
    from builtin_interfaces.msg import Duration, Time
    from trajectory_msgs.msg import JointTrajectoryPoint
    n, width = len(names), len(fields) * len(names)
    msg = JointTrajectory(joint_names=names)
    msg.header.frame_id = frame_id
    msg.header.stamp = Time(sec=int(times[0][0]), nanosec=int(times[0][1]))
    points = []
    for j in range(k):
        v = [float(c) for c in vals[width * j:width * (j + 1)]]
        point = JointTrajectoryPoint(time_from_start=Duration(sec=int(times[j + 1][0]),
                                                              nanosec=int(times[j + 1][1])))
        for i, field in enumerate(fields):
            setattr(point, field, v[i * n:(i + 1) * n])
        points.append(point)
    msg.points = points
    return msg


def _path_message(Path, frame_id, n, vals, times):
    from geometry_msgs.msg import PoseStamped
    from builtin_interfaces.msg import Time
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = Time(sec=int(times[0][0]), nanosec=int(times[0][1]))
    poses = []
    for k in range(n):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.header.stamp = Time(sec=int(times[k + 1][0]), nanosec=int(times[k + 1][1]))
        v = [float(c) for c in vals[7 * k:7 * k + 7]]
        p, o = ps.pose.position, ps.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = v
        poses.append(ps)
    msg.poses = poses
    return msg
