# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
`~/stops`: what a ~/stop (or an exit mid-motion) did to the motions, so a recording knows it.

The controller publishes one std_msgs/String per stop (reliable, transient local, depth
`STOPS_DEPTH`), YAML of one mapping: t_start_ns (the cut motion's first stamp, ns; null when
idle), cut_ns (the stamp of the cut sample, on that motion's grid: the stop's first sample, the
cut sample's own state), rest_ns (the stop's last sample, at rest), duration (s, the stop's
actual length: `core.stopping.stop_plan`, shortened within the position limits), stop_time
(s, asked), rate_hz, q_cut, dq_cut, ddq_cut (the state at the cut: eq. (S1)-(S2) start from
it), q_rest, and withdrawn (the t_start_ns of the queued motions it withdrew). Floats are
written as repr (YAML reads them back bit for bit). Written here (`stop_yaml`) and read here
(`read_stop`) by the recorder (a stopped run ends at rest_ns) and compare_run (the stop
segment recomputed from the cut state). No rclpy.
"""
import math
from dataclasses import dataclass

import yaml

from .cdr import string_message_text
from .model_parameters import numbers, yaml_mapping

STOPS_DEPTH = 10      # the publisher's history: a late reader gets the last stops


@dataclass(frozen=True)
class StopRecord:
    """One stop (see the module docstring); ns stamps, s, rad (m), rad/s, rad/s^2; (n,)."""

    t_start_ns: int           # the cut motion's t_start; None: idle (only withdrawn)
    cut_ns: int               # None when idle
    rest_ns: int              # None when idle
    duration: float           # s (0 when idle)
    stop_time: float          # s, asked
    rate_hz: float
    q_cut: tuple = ()
    dq_cut: tuple = ()
    ddq_cut: tuple = ()
    q_rest: tuple = ()
    withdrawn: tuple = ()     # t_start_ns of the withdrawn queued motions

    @property
    def cut(self):
        """Return True if the stop cut a running motion (else it only withdrew queued ones)."""
        return self.t_start_ns is not None


def stop_yaml(record):
    """Return the YAML text of ~/stops for a `StopRecord`."""
    def floats(values):
        return [float(v) for v in values]
    mapping = {
        't_start_ns': record.t_start_ns, 'cut_ns': record.cut_ns, 'rest_ns': record.rest_ns,
        'duration': float(record.duration), 'stop_time': float(record.stop_time),
        'rate_hz': float(record.rate_hz), 'q_cut': floats(record.q_cut),
        'dq_cut': floats(record.dq_cut), 'ddq_cut': floats(record.ddq_cut),
        'q_rest': floats(record.q_rest), 'withdrawn': [int(t) for t in record.withdrawn]}
    return yaml.safe_dump(mapping, sort_keys=False)


def _stamp(mapping, key, idle):
    value = mapping.get(key)
    if value is None and idle:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f'{key}={value!r}: expected a stamp in ns')
    return value


def _number(mapping, key):
    value = mapping.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise ValueError(f'{key}={value!r}: expected a number')
    return float(value)


def read_stop(text):
    """Return the `StopRecord` of the YAML text, or raise ValueError saying what is wrong."""
    mapping = yaml_mapping(text)
    idle = mapping.get('t_start_ns') is None
    stamps = [_stamp(mapping, key, idle) for key in ('t_start_ns', 'cut_ns', 'rest_ns')]
    if not idle and not stamps[0] <= stamps[1] <= stamps[2]:
        raise ValueError(f't_start_ns, cut_ns, rest_ns = {stamps}: expected them in order')
    q = numbers(mapping, 'q_cut', [])
    vectors = [q] + [numbers(mapping, key, [], len(q)) for key in ('dq_cut', 'ddq_cut', 'q_rest')]
    withdrawn = mapping.get('withdrawn') or []
    if not isinstance(withdrawn, list) or not all(
            isinstance(t, int) and not isinstance(t, bool) for t in withdrawn):
        raise ValueError(f'withdrawn={withdrawn!r}: expected a list of stamps in ns')
    rate = _number(mapping, 'rate_hz')
    if not rate > 0:
        raise ValueError(f'rate_hz={rate!r}: expected a rate in Hz')
    return StopRecord(*stamps, _number(mapping, 'duration'), _number(mapping, 'stop_time'),
                      rate, *vectors, tuple(withdrawn))


def stop_message(data):
    """Return the `StopRecord` of a serialized ~/stops message (std_msgs/String), or None."""
    text = string_message_text(data)
    if text is None:
        return None
    try:
        return read_stop(text)
    except ValueError:
        return None
