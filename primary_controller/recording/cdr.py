# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Reading serialized CDR bytes only as far as needed: a header stamp, a plan's span, a String.

No rclpy: the recorder and the plant read these from the raw bytes they take (the header stamp
of a sample; the start, end and size of a `nav_msgs/Path` plan without decoding its poses: a
600 s plan at 1 kHz holds 600 001 of them; the stamp of a plan's first pose; the text of a
std_msgs/String). Alignment is relative to the payload after the 4-byte encapsulation header.
"""
import struct
from dataclasses import dataclass

import numpy as np
from ..stamps import join_ns, NS_PER_S


def header_stamp_ns(data):
    """
    Return header.stamp (ns) of serialized bytes that start with a std_msgs/Header, or None.

    None when the bytes are not CDR.
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from('<iI' if data[1] else '>iI', data, 4)
    return join_ns(sec, nanosec)


@dataclass(frozen=True)
class PlanSpan:
    """A plan message's header stamp (t_start, ns), last pose stamp (t_end), frame and size."""

    t_start: int
    t_end: int
    frame_id: str
    poses: int
    step_ns: int = 0    # stamp of the second pose - stamp of the first (0: fewer than 2)

    @property
    def key(self):
        """Return what makes two plan messages the same plan (a latched copy is not a new run)."""
        return (self.t_start, self.t_end, self.frame_id, self.poses)


class _Cdr:
    """
    A little reader of CDR bytes (a memoryview: nothing is copied).

    Alignment is relative to the payload after the 4-byte encapsulation header.
    """

    def __init__(self, data):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise ValueError('not CDR')
        self.data = memoryview(data).cast('B') if not isinstance(data, bytes) else data
        self.endian = '<' if data[1] else '>'

    @staticmethod
    def align(offset, size):
        return 4 + (offset - 4 + size - 1) // size * size

    def uint32(self, offset):
        if offset + 4 > len(self.data):
            raise ValueError('truncated')
        return struct.unpack_from(self.endian + 'I', self.data, offset)[0]

    def stamp(self, offset):
        offset = self.align(offset, 4)
        if offset + 8 > len(self.data):
            raise ValueError('truncated stamp')
        sec, nanosec = struct.unpack_from(self.endian + 'iI', self.data, offset)
        if nanosec >= NS_PER_S:
            raise ValueError(f'nanosec {nanosec} >= 1e9')
        return join_ns(sec, nanosec), offset + 8

    def string(self, offset):
        offset = self.align(offset, 4)
        length = self.uint32(offset)
        end = offset + 4 + length
        if length == 0 or end > len(self.data):
            raise ValueError('bad string')
        return bytes(self.data[offset + 4:end - 1]).decode('utf-8', 'replace'), end

    def pose_stamped(self, offset):
        """Return (stamp ns, offset after) of a geometry_msgs/PoseStamped at offset."""
        stamp, offset = self.stamp(offset)
        _, offset = self.string(offset)
        offset = self.align(offset, 8) + _POSE_BYTES
        if offset > len(self.data):
            raise ValueError('truncated pose')
        return stamp, offset


_POSE_BYTES = 7 * 8   # geometry_msgs/Pose: position x y z, orientation x y z w (float64)


def _uniform_stride(cdr, first, stride, count):
    """
    Return True if the count PoseStamped from offset first on all take stride bytes.

    Vectorized over the frame-id lengths (one strided numpy view: ~1 ms for 600 000 poses).
    Each of these poses starts 8-byte aligned (the previous one ends with a float64), so a pose
    is 8 (stamp) + 4 (length) + L (frame id) bytes, padded to 8, + 56: equal sizes mean
    equal strides, and pose i starts at first + i * stride.
    """
    if stride % 8 or first + count * stride > len(cdr.data):
        return False
    lengths = np.ndarray((count,), dtype=cdr.endian + 'u4', buffer=cdr.data,
                         offset=first + 8, strides=(stride,))
    sizes = (12 + lengths.astype(np.int64) + 7) // 8 * 8 + _POSE_BYTES
    return bool(np.all(sizes == stride)) and bool(np.all(lengths > 0))


def plan_span(data):
    """
    Return the `PlanSpan` of a serialized nav_msgs/Path, or raise ValueError.

    Cheap for any size, without decoding the poses: when the poses from the second on all take
    the same number of bytes (checked over every pose's frame-id length at once, with numpy),
    the last one is read at its offset; otherwise (frame ids of different padded lengths) the
    poses are walked reading only their frame-id lengths (~0.5 us per pose).
    """
    cdr = _Cdr(data)
    t_start, offset = cdr.stamp(4)
    frame_id, offset = cdr.string(offset)
    offset = cdr.align(offset, 4)
    count = cdr.uint32(offset)
    offset += 4
    if count == 0:
        return PlanSpan(t_start, t_start, frame_id, 0)
    t_first, second = cdr.pose_stamped(offset)
    if count == 1:
        return PlanSpan(t_start, t_first, frame_id, 1)
    t_second, third = cdr.pose_stamped(second)
    step = t_second - t_first
    if count == 2:
        return PlanSpan(t_start, t_second, frame_id, 2, step)
    stride = third - second
    if _uniform_stride(cdr, second, stride, count - 1):
        t_end, _ = cdr.pose_stamped(second + (count - 2) * stride)
        return PlanSpan(t_start, t_end, frame_id, count, step)
    data, endian, unpack, end = cdr.data, cdr.endian + 'I', struct.unpack_from, len(cdr.data)
    offset = third
    for _ in range(count - 3):   # to the start of the last pose
        if offset + 12 > end:
            raise ValueError('truncated pose')
        (length,) = unpack(endian, data, offset + 8)   # offset: 8-aligned (see above)
        offset = 4 + (offset + 12 + length - 4 + 7) // 8 * 8 + _POSE_BYTES
    t_end, _ = cdr.pose_stamped(offset)
    return PlanSpan(t_start, t_end, frame_id, count, step)


def plan_first_stamp(data):
    """Return the stamp (ns) of a serialized nav_msgs/Path's first pose, None if it has none."""
    cdr = _Cdr(data)
    _, offset = cdr.stamp(4)
    _, offset = cdr.string(offset)
    offset = cdr.align(offset, 4)
    if cdr.uint32(offset) == 0:
        return None
    return cdr.pose_stamped(offset + 4)[0]


def string_message_text(data):
    """Return the text of a serialized std_msgs/String, or None if the bytes are not one."""
    try:
        cdr = _Cdr(data)
        length = cdr.uint32(4)
        if length == 0 or 8 + length > len(cdr.data):
            return None
        return bytes(cdr.data[8:8 + length - 1]).decode('utf-8')
    except (ValueError, UnicodeDecodeError):
        return None


@dataclass(frozen=True)
class JointStateLayout:
    """
    Where the values of a serialized sensor_msgs/JointState are (offsets in bytes).

    size: bytes of the message; names: its joint names; position, velocity: offsets of the two
    float64 arrays (n values each; velocity None when the message has none); fixed: offsets of
    the bytes that make the layout (encapsulation, frame id, names, counts; not the stamp, not
    padding), ref: their values. Another message of the same size with the same fixed bytes
    has its values at the same offsets.
    """

    size: int
    endian: str
    names: tuple
    position: int
    velocity: int
    fixed: np.ndarray
    ref: np.ndarray

    @property
    def joints(self):
        """Count the joints of a message: its names, one position each."""
        return len(self.names)


def _fixed_string(cdr, offset, fixed):
    """Read a string at offset (aligned); note its length and bytes in fixed; return it, end."""
    offset = cdr.align(offset, 4)
    text, end = cdr.string(offset)
    fixed.append(range(offset, end))
    return text, end


def joint_state_layout(data):
    """Return the `JointStateLayout` of a serialized sensor_msgs/JointState; ValueError if none."""
    cdr = _Cdr(data)
    fixed = [range(0, 4)]
    _, offset = cdr.stamp(4)
    _, offset = _fixed_string(cdr, offset, fixed)          # header.frame_id
    count_at = cdr.align(offset, 4)
    fixed.append(range(count_at, count_at + 4))
    names, offset = [], count_at + 4
    for _ in range(cdr.uint32(count_at)):
        name, offset = _fixed_string(cdr, offset, fixed)
        names.append(name)
    starts = []
    for _ in range(3):   # position, velocity, effort: a uint32 count, then float64s (8-aligned)
        offset = cdr.align(offset, 4)
        count = cdr.uint32(offset)
        fixed.append(range(offset, offset + 4))
        start = cdr.align(offset + 4, 8) if count else offset + 4
        offset = start + 8 * count
        if offset > len(cdr.data):
            raise ValueError('truncated JointState')
        starts.append((count, start))
    (n, position), (n_velocity, velocity), _ = starts
    if n != len(names):
        raise ValueError(f'{n} positions for {len(names)} joint names')
    fixed = np.fromiter((i for r in fixed for i in r), dtype=np.intp)
    raw = np.frombuffer(cdr.data, dtype=np.uint8)
    return JointStateLayout(len(cdr.data), cdr.endian, tuple(names), position,
                            velocity if n_velocity == n else None, fixed, raw[fixed].copy())


@dataclass(frozen=True)
class JointMotion:
    """Stamps (m,) int64 ns and q, q' (m, n) of m JointStates; NaN rows: not of the layout."""

    stamps: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    layout: JointStateLayout


def _rows(buf, count, layout, offset, n, dtype):
    """Return the (count, n) values of dtype at offset of each of count rows of layout.size."""
    return np.ndarray((count, n), dtype=layout.endian + dtype, buffer=buf, offset=offset,
                      strides=(layout.size, np.dtype(dtype).itemsize))


def joint_motion(samples, layout=None):
    """
    Return the `JointMotion` of serialized sensor_msgs/JointStates (a list of bytes).

    layout: the `JointStateLayout` the samples are expected in (None: the first one's). Samples
    of the same size and fixed bytes as the layout (the controller's stream: every message but
    its stamp is the same) are read at once, with strided numpy views of the joined bytes (no
    per-message Python); the others one by one: values of another layout or joint names, or
    without velocities, are NaN, and the stamp of bytes that are not CDR is -1.
    """
    if layout is None:
        layout = joint_state_layout(samples[0])
    m, n = len(samples), layout.joints
    buf = b''.join(samples)
    if len(buf) == m * layout.size and layout.velocity is not None:
        fixed = np.ndarray((m, layout.size), dtype=np.uint8, buffer=buf)[:, layout.fixed]
        if np.array_equal(fixed, np.broadcast_to(layout.ref, fixed.shape)):
            sec = _rows(buf, m, layout, 4, 1, 'i4')[:, 0].astype(np.int64)
            stamps = join_ns(sec, _rows(buf, m, layout, 8, 1, 'u4')[:, 0])
            return JointMotion(stamps, _rows(buf, m, layout, layout.position, n, 'f8'),
                               _rows(buf, m, layout, layout.velocity, n, 'f8'), layout)
    stamps = np.array([-1 if s is None else s for s in map(header_stamp_ns, samples)],
                      dtype=np.int64)
    q, dq = np.full((m, n), np.nan), np.full((m, n), np.nan)
    for i, data in enumerate(samples):
        try:
            own = joint_state_layout(data)
        except (ValueError, UnicodeDecodeError):
            continue
        if own.names != layout.names or own.velocity is None:
            continue
        q[i] = np.frombuffer(data, own.endian + 'f8', n, own.position)
        dq[i] = np.frombuffer(data, own.endian + 'f8', n, own.velocity)
    return JointMotion(stamps, q, dq, layout)
