# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What a motion asks of each joint's motor: peak and RMS torque, peak speed and power, energy.

From the planned (or recorded) samples of a motion: times t (N,) s, joint velocities q' (N, n)
and the generalized forces Q (N, n) of eq. (7). Per joint: peak |Q|, RMS Q over the motion
(sqrt of the time average of Q^2), peak |q'|, peak |Q q'| (mechanical power), and the energy the
motor delivers (the integral of the positive part of Q q') and the energy it takes back
(regenerated: the integral of the negative part), both by the trapezoid rule on the samples.
Units: N m or N, rad/s or m/s, W, J.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotorSizing:
    """Per-joint figures of one motion, each (n,)."""

    peak_torque: np.ndarray         # max |Q|, N m (N)
    rms_torque: np.ndarray          # sqrt(1/T int Q^2 dt), N m (N)
    peak_speed: np.ndarray          # max |q'|, rad/s (m/s)
    peak_power: np.ndarray          # max |Q q'|, W
    positive_energy: np.ndarray     # int max(Q q', 0) dt, J
    regenerated_energy: np.ndarray  # int min(Q q', 0) dt, J (<= 0)

    def rows(self, joint_names):
        """Return one dict per joint (name and the six figures), for tables, JSON and logs."""
        return [{'joint': name, 'peak_torque': float(self.peak_torque[j]),
                 'rms_torque': float(self.rms_torque[j]),
                 'peak_speed': float(self.peak_speed[j]),
                 'peak_power': float(self.peak_power[j]),
                 'positive_energy': float(self.positive_energy[j]),
                 'regenerated_energy': float(self.regenerated_energy[j])}
                for j, name in enumerate(joint_names)]


def _trapezoid(t, values):
    """Return the trapezoid-rule integral over t (N,) of values (N,) or (N, n): () or (n,)."""
    if len(t) < 2:
        return np.zeros(values.shape[1:])
    dt = np.diff(t).reshape((-1,) + (1,) * (values.ndim - 1))
    return np.sum(0.5 * (values[1:] + values[:-1]) * dt, axis=0)


def time_rms(t, values):
    """
    Return sqrt(1/T int values^2 dt) over t (N,) s by the trapezoid rule: () or (n,).

    values (N,) or (N, n); |values[0]| when the samples span no time (T = t[-1] - t[0] = 0).
    """
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    duration = t[-1] - t[0]
    return np.sqrt(_trapezoid(t, values ** 2) / duration if duration > 0 else values[0] ** 2)


def motor_sizing(t, dq, Q):
    """Return the `MotorSizing` of samples t (N,) s, q' (N, n), Q (N, n)."""
    t = np.asarray(t, dtype=float)
    dq = np.atleast_2d(np.asarray(dq, dtype=float))
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    power = Q * dq
    return MotorSizing(np.max(np.abs(Q), axis=0), time_rms(t, Q),
                       np.max(np.abs(dq), axis=0), np.max(np.abs(power), axis=0),
                       _trapezoid(t, np.maximum(power, 0.0)),
                       _trapezoid(t, np.minimum(power, 0.0)))
