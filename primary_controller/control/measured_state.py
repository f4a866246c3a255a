"""
The robot's measured state: the JointState a bring-up publishes (joint_state_broadcaster).

With `measured_joint_states_topic` set, each plan starts from the measured positions of the
chain's joints (matched by name: the message may list them in any order, with other joints),
and `~/reset` re-syncs the stream's hold to them. A plan is refused, with the distance, when
what the stream holds (the start of the next sample it would publish) is farther from the
measured state than `start_tolerance`: the first planned sample would jump there. No rclpy
here but the message fields: the node subscribes and hands each message to `MeasuredState.take`.
"""
import threading
import time

import numpy as np

from ..core.errors import PlanRejected
from .plan_request import numbers_text


class MeasuredState:
    """The last measured positions of the chain's joints, their age, and the checks on them."""

    def __init__(self, topic, joint_names, monotonic=time.monotonic):
        self.topic = topic
        self.joint_names = tuple(joint_names)
        self.monotonic = monotonic
        self.lock = threading.Lock()
        self.q = None              # (n,) rad or m, in the chain's order
        self.received = None       # monotonic time of the message, s
        self.missing = ()          # chain joints the last message did not carry

    def take(self, names, positions):
        """Keep a message's positions of the chain's joints (JointState name, position)."""
        index = {name: i for i, name in enumerate(names)}
        missing = tuple(name for name in self.joint_names
                        if name not in index or index[name] >= len(positions))
        with self.lock:
            self.missing = missing
            if not missing:
                self.q = np.array([positions[index[name]] for name in self.joint_names])
                self.received = self.monotonic()

    def positions(self, max_age_s):
        """Return the measured q (n,), at most max_age_s s old, or raise PlanRejected."""
        with self.lock:
            q, received, missing = self.q, self.received, self.missing
        if missing and q is None:
            raise PlanRejected(f'the measured state on {self.topic} lacks the chain joints '
                               f'{", ".join(missing)} (matched by name)')
        if q is None:
            raise PlanRejected(f'no measured state on {self.topic} yet '
                               '(measured_joint_states_topic)')
        age = self.monotonic() - received
        if age > max_age_s:
            raise PlanRejected(f'the measured state on {self.topic} is {age:.3g} s old '
                               f'(measured_state_max_age_s {max_age_s:g} s)')
        if not np.all(np.isfinite(q)):
            raise PlanRejected(f'the measured state on {self.topic} is not finite: {q.tolist()}')
        return q.copy()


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
