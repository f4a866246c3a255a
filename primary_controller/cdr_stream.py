"""Pre-serialized fixed-rate messages: a whole plan's CDR bytes built at once with numpy.

A message type with fixed-length arrays (JointState, JointTrajectory of one shape) serializes to
the same byte layout for every sample: only the stamp and the float64 values change. The layout
is learnt once by serializing a template with sentinel values through rclpy (so it is exactly what
rclpy would send), then a plan's N messages are written as one (N, L) uint8 array, and the
per-tick path only publishes a row (`Publisher.publish` accepts serialized bytes).
"""
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

_SEC = 0x5A5B5C00
_NSEC = 0x1A2B3C00


class FixedLayout:
    """Byte layout of a message whose float64 fields and time stamps change per sample."""

    def __init__(self, make_message, n_values, n_times=1):
        """make_message(values, times) -> msg: values n_values floats, times [(sec, nanosec)]."""
        sentinels = [1.0e300 * (1.0 + (k + 1) * 2.0 ** -20) for k in range(n_values)]
        marks = [(_SEC + k, _NSEC + k) for k in range(n_times)]
        blob = serialize_message(make_message(sentinels, marks))
        self.template = np.frombuffer(blob, dtype=np.uint8).copy()
        self.value_offsets = np.array([blob.index(np.float64(s).tobytes()) for s in sentinels])
        self.time_offsets = []
        for sec, nsec in marks:
            so = _all_offsets(blob, np.uint32(sec).tobytes())
            no = _all_offsets(blob, np.uint32(nsec).tobytes())
            if len(so) != len(no) or not so:
                raise RuntimeError('time stamp not found in the serialized template')
            self.time_offsets.append((so, no))
        # Padding bytes are not zeroed by the serializer: zero them in the template.
        self.template = _zero_padding(self.template, blob, make_message, sentinels, marks)
        # Check the layout: what encode() writes must deserialize to the intended message.
        probe = [float(k) + 0.25 for k in range(n_values)]
        times = [(12 + k, 34 + k) for k in range(n_times)]
        expected = make_message(probe, times)
        got = self.encode(np.array([probe]),
                          np.array([[s * 10 ** 9 + ns for s, ns in times]]))[0].tobytes()
        if deserialize_message(got, type(expected)) != expected:
            raise RuntimeError('fixed CDR layout check failed')

    def encode(self, values, times_ns):
        """Return (N, L) uint8 serialized messages; values (N, n_values), times_ns (N, n_times)."""
        values = np.ascontiguousarray(values, dtype='<f8')
        N = len(values)
        buf = np.tile(self.template, (N, 1))
        vb = values.view(np.uint8).reshape(N, -1, 8)
        for i, off in enumerate(self.value_offsets):
            buf[:, off:off + 8] = vb[:, i]
        times_ns = np.asarray(times_ns, dtype=np.int64).reshape(N, -1)
        for k in range(len(self.time_offsets)):
            self.set_times(buf, times_ns[:, k], k)
        return buf

    def set_times(self, buf, times_ns, group=0):
        """Write times_ns (N,) ns into time group `group` of the serialized rows buf (N, L)."""
        times_ns = np.asarray(times_ns, dtype=np.int64).reshape(-1)
        N = len(times_ns)
        so, no = self.time_offsets[group]
        sec = (times_ns // 10 ** 9).astype('<i4').view(np.uint8).reshape(N, 4)
        nsec = (times_ns % 10 ** 9).astype('<u4').view(np.uint8).reshape(N, 4)
        for off in so:
            buf[:, off:off + 4] = sec
        for off in no:
            buf[:, off:off + 4] = nsec


def _zero_padding(template, blob, make_message, sentinels, marks):
    """Return the template with the bytes that differ between two serializations zeroed."""
    again = np.frombuffer(serialize_message(make_message(sentinels, marks)), dtype=np.uint8)
    out = template.copy()
    if len(again) == len(out):
        out[again != out] = 0
    return out


def _all_offsets(blob, needle):
    out, start = [], 0
    while True:
        i = blob.find(needle, start)
        if i < 0:
            return out
        out.append(i)
        start = i + 1
