# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The robot's measured state: the JointState a bring-up publishes (joint_state_broadcaster).

With `measured_joint_states_topic` set, each plan starts from the measured positions of the
chain's joints (matched by name: the message may list them in any order, with other joints),
and `~/reset` re-syncs the stream's hold to them. A plan is refused, with the distance, when
what the stream holds (the start of the next sample it would publish) is farther from the
measured state than `start_tolerance`: the first planned sample would jump there. A state is
used when it arrived at most `measured_state_max_age_s` ago and its header.stamp agrees with the
controller's clock within that age and `measured_stamp_tolerance_s` (the clock offset allowed);
a message whose names and positions do not pair up, or that lacks a chain joint, is dropped and
the refusal says why. No rclpy here but the message fields: the node subscribes and hands each
message to `MeasuredState.take`. While the controller is active its watchdog asks `StaleWatch`
whether the measured state went stale (none arrived for measured_state_max_age_s: the
controller_manager or the broadcaster stopped, say): one WARN and a /diagnostics status when
it does, one INFO when states come again.
"""
import threading
import time

import numpy as np

from ..core.errors import PlanRejected
from ..stamps import format_ns
from .plan_request import numbers_text


class MeasuredState:
    """The last measured positions of the chain's joints, their stamp, age, and the checks."""

    def __init__(self, topic, joint_names, monotonic=time.monotonic):
        self.topic = topic
        self.joint_names = tuple(joint_names)
        self.monotonic = monotonic
        self.lock = threading.Lock()
        self.q = None              # (n,) rad or m, in the chain's order
        self.received = None       # monotonic time of the message, s
        self.stamp_ns = None       # its header.stamp, ns (ROS time)
        self.dropped = ''          # why the last message was not taken ('' when it was)

    def take(self, names, positions, stamp_ns):
        """Keep a message's positions of the chain's joints (JointState name, position, stamp)."""
        index = {name: i for i, name in enumerate(names)}
        missing = tuple(name for name in self.joint_names if name not in index)
        if len(names) != len(positions):
            dropped = (f'{len(names)} names and {len(positions)} positions (each name needs '
                       'its position)')
        elif missing:
            dropped = f'it lacks the chain joints {", ".join(missing)} (matched by name)'
        else:
            dropped = ''
        with self.lock:
            self.dropped = dropped
            if not dropped:
                self.q = np.array([positions[index[name]] for name in self.joint_names],
                                  dtype=float)
                self.received = self.monotonic()
                self.stamp_ns = int(stamp_ns)

    def positions(self, max_age_s, now_ns, stamp_tolerance_s):
        """
        Return the measured q (n,), at most max_age_s s old, or raise PlanRejected.

        Old by arrival or by header.stamp against now_ns (ROS time): the stamp may differ from
        this clock by stamp_tolerance_s (measured_stamp_tolerance_s: the clock offset of the
        publisher's host), so one stamped more than that ahead, or more than max_age_s plus
        that ago, is refused, and an unset stamp (0) too.
        """
        with self.lock:
            q, received, stamp, dropped = self.q, self.received, self.stamp_ns, self.dropped
        because = f'; its last message was dropped: {dropped}' if dropped else ''
        if q is None and dropped:
            raise PlanRejected(f'no usable measured state on {self.topic}: its last message was '
                               f'dropped: {dropped}')
        if q is None:
            raise PlanRejected(f'no measured state on {self.topic} yet '
                               '(measured_joint_states_topic)')
        age = self.monotonic() - received
        if age > max_age_s:
            raise PlanRejected(f'the measured state on {self.topic} is {age:.3g} s old '
                               f'(measured_state_max_age_s {max_age_s:g} s){because}')
        _check_stamp(self.topic, stamp, now_ns, max_age_s, stamp_tolerance_s, age, because)
        if not np.all(np.isfinite(q)):
            raise PlanRejected(f'the measured state on {self.topic} is not finite: '
                               f'{q.tolist()}{because}')
        return q.copy()


def _check_stamp(topic, stamp_ns, now_ns, max_age_s, tolerance_s, arrived_s, because=''):
    """Refuse a measured state's header.stamp (ns): unset, in the future, or too old."""
    if stamp_ns == 0:
        raise PlanRejected(f'the measured state on {topic} has header.stamp 0 (unset): it '
                           'must carry the time it was measured, within '
                           f'measured_stamp_tolerance_s {tolerance_s:g} s of this clock{because}')
    ahead = (stamp_ns - now_ns) * 1e-9
    if ahead > tolerance_s:
        raise PlanRejected(f'the measured state on {topic} is stamped {ahead:.3g} s in the '
                           f'future (header.stamp {format_ns(stamp_ns)} s, now '
                           f'{format_ns(now_ns)} s): more than measured_stamp_tolerance_s '
                           f'{tolerance_s:g} s of clock offset{because}')
    if -ahead > max_age_s + tolerance_s:
        raise PlanRejected(f'the measured state on {topic} is stamped {-ahead:.3g} s ago '
                           f'(header.stamp {format_ns(stamp_ns)} s, arrived {arrived_s:.3g} s '
                           f'ago): older than measured_state_max_age_s {max_age_s:g} s + '
                           f'measured_stamp_tolerance_s {tolerance_s:g} s{because}')


def check_start(measured_q, held_q, measured_x, held_x, tolerance):
    """
    Refuse (PlanRejected) a plan whose first sample would jump: the stream holds held_q.

    Refused when the tip (3,) m or any joint (n,) rad or m is farther than tolerance from the
    measured state: the same tip with another elbow is a jump too.
    """
    distance = float(np.linalg.norm(np.asarray(measured_x) - np.asarray(held_x)))
    joint = float(np.max(np.abs(np.asarray(measured_q) - np.asarray(held_q))))
    if distance > tolerance or joint > tolerance:
        raise PlanRejected(
            f'the robot is not where the stream holds it: tip {distance:.6g} m away, joints up '
            f'to {joint:.6g} rad (m) (measured q {numbers_text(measured_q)}, held '
            f'{numbers_text(held_q)}; start_tolerance {tolerance:g}): call ~/reset to hold the '
            'measured state, then plan')


class StaleWatch:
    """Whether the measured state went stale while active; each change said once."""

    def __init__(self, measured, max_age_s, monotonic=time.monotonic):
        self.measured, self.max_age_s, self.monotonic = measured, max_age_s, monotonic
        self.stale = False

    def change(self, active):
        """Return (level 'warn' or 'info', text) when the state went stale or fresh, or None."""
        if not active:                   # an activation holds a fresh state: fresh from there
            self.stale = False
            return None
        with self.measured.lock:
            received = self.measured.received
        max_age = self.max_age_s()
        age = None if received is None else self.monotonic() - received
        stale = age is None or age > max_age
        if stale == self.stale:
            return None
        self.stale = stale
        topic = self.measured.topic
        if stale:
            since = 'none yet' if age is None else f'none for {age:.3g} s'
            return 'warn', (f'the measured state on {topic} went stale: {since} '
                            f'(measured_state_max_age_s {max_age:g} s; the controller_manager or '
                            'joint_state_broadcaster stopped?): plans are refused until it comes '
                            'again')
        return 'info', f'the measured state on {topic} is fresh again'
