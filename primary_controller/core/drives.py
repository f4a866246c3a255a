# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The drive of each joint over a duty cycle: joint-side samples at the motor, against its ratings.

A drive is a gear of ratio N (motor turns per joint turn; rad/m for a prismatic joint) and
efficiency eta (0 < eta <= 1) behind a motor of rotor inertia J (kg m^2, motor side; reflected
to the joint it is N^2 J). Per joint, from the samples of a cycle (times t (M,) s, joint
velocity q' and acceleration q'' (M,), joint torque Q (M,) of eq. (7)):

    w     = N q'                                  motor speed, rad/s
    Q_L   = Q - I_m q''                           the load: Q less the rotor inertia I_m that
                                                  the model already carries (motor_inertias)
    tau   = Q_L / (N eta) + N J q''   if Q_L q' >= 0  (the motor drives the load; at rest too:
                                                       it holds the load through the gear)
    tau   = Q_L eta / N   + N J q''   if Q_L q' <  0  (the load drives the motor back)

so the gear's losses are paid by the motor when it drives and by the load when it is driven,
and the rotor's own torque N J q'' (on the motor side of the gear) is counted once: taken out
of Q where the model holds it, then added with the drive's J. Over the cycle: RMS and peak
|tau| and |w|, peak |tau w|, each against its rating (rated torque: RMS; peak torque: peak;
max speed: peak |w|; the torque-speed curve: every point), margins as 1 - value / rating.
The envelope is the same in the four quadrants (|w|, |tau|). Pure numpy, no ROS.
"""
from dataclasses import dataclass

import numpy as np

from .sizing import time_rms

AT_REST = 1e-9      # |q'| at most this (rad/s, m/s) is at rest: the stream holds exactly 0


@dataclass(frozen=True)
class Drive:
    """One joint's gear and motor (motor side: N m, rad/s, kg m^2); see the module docstring."""

    gear_ratio: float
    efficiency: float
    rated_torque: float
    peak_torque: float
    max_speed: float
    rotor_inertia: float = 0.0      # J, kg m^2 (motor side)
    torque_speed: tuple = ()        # ((w, tau), ...) the motor's envelope, w increasing


@dataclass(frozen=True)
class OperatingPoint:
    """A sample of the cycle at the motor: time s, speed rad/s, torque N m, power W."""

    t: float
    speed: float
    torque: float
    power: float


@dataclass(frozen=True)
class JointDuty:
    """A joint's motor over the cycle: the figures, margins and worst points."""

    rms_torque: float
    peak_torque: float
    peak_speed: float
    rms_speed: float
    peak_power: float
    margins: dict           # {rating: 1 - value / rating}, rated/peak torque, speed, curve
    worst: dict             # {what: OperatingPoint}: peak torque, speed, power, envelope
    exceeded: tuple         # the ratings exceeded, as text ('RMS torque 2.1 > rated 2 N m')


def motor_speed(dq, gear_ratio):
    """Return the motor speed w = N q' (M,) rad/s of joint velocities q' (M,)."""
    return gear_ratio * np.asarray(dq, dtype=float)


def load_torque(Q, ddq, motor_inertia):
    """Return Q_L = Q - I_m q'' (M,): Q (M,) less the rotor inertia I_m (kg m^2) it carries."""
    return np.asarray(Q, dtype=float) - motor_inertia * np.asarray(ddq, dtype=float)


def driving(Q_load, dq):
    """Return (M,) bool: the motor drives the load (Q_L q' >= 0, at rest included)."""
    return np.asarray(Q_load) * np.asarray(dq) >= 0.0


def gear_torque(Q_load, dq, gear_ratio, efficiency):
    """Return the load at the motor (M,) N m: Q_L / (N eta) driving, Q_L eta / N driven back."""
    Q_load = np.asarray(Q_load, dtype=float)
    return np.where(driving(Q_load, dq), Q_load / (gear_ratio * efficiency),
                    Q_load * efficiency / gear_ratio)


def rotor_torque(ddq, gear_ratio, rotor_inertia):
    """Return the rotor's own torque N J q'' (M,) N m of joint accelerations q'' (M,)."""
    return gear_ratio * rotor_inertia * np.asarray(ddq, dtype=float)


def motor_torque(Q, dq, ddq, drive, motor_inertia=0.0):
    """Return tau (M,) N m of a joint's Q, q', q'' (M,): the module docstring's formula."""
    Q_load = load_torque(Q, ddq, motor_inertia)
    return (gear_torque(Q_load, dq, drive.gear_ratio, drive.efficiency)
            + rotor_torque(ddq, drive.gear_ratio, drive.rotor_inertia))


def curve_torque(speed, curve):
    """
    Return the torque (M,) N m the torque-speed curve allows at |speed| (M,) rad/s.

    curve: ((w, tau), ...) with w increasing; below its first speed its first torque, between
    points linear, beyond its last speed none (0).
    """
    w = np.abs(np.asarray(speed, dtype=float))
    points = np.asarray(curve, dtype=float).reshape(-1, 2)
    allowed = np.interp(w, points[:, 0], points[:, 1])
    return np.where(w > points[-1, 0], 0.0, allowed)


def margin(value, rating):
    """Return the margin 1 - value / rating (negative: the rating is exceeded)."""
    return 1.0 - float(value) / float(rating)


def curve_margin(speed, tau, curve):
    """
    Return (k, margin): the sample k (of w, tau (M,)) nearest the curve, and its margin.

    margin = 1 - |tau| / the curve's torque at |w| (-inf where the curve allows none and tau is
    not 0).
    """
    allowed, load = curve_torque(speed, curve), np.abs(np.asarray(tau, dtype=float))
    with np.errstate(divide='ignore', invalid='ignore'):
        margins = np.where(allowed > 0.0, 1.0 - load / allowed,
                           np.where(load > 0.0, -np.inf, 1.0))
    k = int(np.argmin(margins))
    return k, float(margins[k])


def hold_gaps(t, rows, max_step, period):
    """
    Return (t', rows', held, gaps): the samples with each gap held at the sample before it.

    t (M,) s, rows (M, k) the values of each sample; a gap is a step longer than max_step s.
    One copy of the sample before a gap is put one period before the sample after it, so that
    the trapezoid rule holds that sample's values over the gap. held (M',) bool: the copies;
    gaps: [(i, t_i, t_i+1)] of the sample i before each gap (in t).
    """
    t, rows = np.asarray(t, dtype=float), np.asarray(rows, dtype=float)
    steps = np.diff(t)
    starts = np.flatnonzero(steps > max_step)
    gaps = [(int(i), float(t[i]), float(t[i + 1])) for i in starts]
    held = np.array([i for i in starts if t[i + 1] - period > t[i]], dtype=int)
    t_out = np.insert(t, held + 1, t[held + 1] - period)
    rows_out = np.insert(rows, held + 1, rows[held], axis=0)
    return t_out, rows_out, np.insert(np.zeros(len(t), dtype=bool), held + 1, True), gaps


def _point(t, speed, tau, k):
    """Return the `OperatingPoint` of sample k of t, w, tau (M,)."""
    return OperatingPoint(float(t[k]), float(speed[k]), float(tau[k]),
                          float(speed[k] * tau[k]))


def joint_duty(t, speed, tau, drive):
    """Return the `JointDuty` of a joint's motor speed w and torque tau (M,) at t (M,) s."""
    t, speed, tau = (np.asarray(v, dtype=float) for v in (t, speed, tau))
    power = speed * tau
    figures = dict(rms_torque=float(time_rms(t, tau)), peak_torque=float(np.max(np.abs(tau))),
                   peak_speed=float(np.max(np.abs(speed))), rms_speed=float(time_rms(t, speed)),
                   peak_power=float(np.max(np.abs(power))))
    worst = {'peak torque': _point(t, speed, tau, int(np.argmax(np.abs(tau)))),
             'peak speed': _point(t, speed, tau, int(np.argmax(np.abs(speed)))),
             'peak power': _point(t, speed, tau, int(np.argmax(np.abs(power))))}
    margins = {'rated_torque': margin(figures['rms_torque'], drive.rated_torque),
               'peak_torque': margin(figures['peak_torque'], drive.peak_torque),
               'max_speed': margin(figures['peak_speed'], drive.max_speed)}
    exceeded = [text for text, over in (
        (f'RMS torque {figures["rms_torque"]:.6g} > rated_torque {drive.rated_torque:g} N m',
         figures['rms_torque'] > drive.rated_torque),
        (f'peak torque {figures["peak_torque"]:.6g} > peak_torque {drive.peak_torque:g} N m',
         figures['peak_torque'] > drive.peak_torque),
        (f'peak speed {figures["peak_speed"]:.6g} > max_speed {drive.max_speed:g} rad/s',
         figures['peak_speed'] > drive.max_speed)) if over]
    if len(drive.torque_speed):
        k, margins['torque_speed'] = curve_margin(speed, tau, drive.torque_speed)
        worst['torque_speed'] = _point(t, speed, tau, k)
        if margins['torque_speed'] < 0.0:
            allowed = float(curve_torque(speed[k], drive.torque_speed))
            exceeded.append(f'torque {abs(tau[k]):.6g} N m at {abs(speed[k]):.6g} rad/s '
                            f'(t = {t[k]:.4f} s) > torque_speed {allowed:.6g} N m')
    return JointDuty(margins=margins, worst=worst, exceeded=tuple(exceeded), **figures)
