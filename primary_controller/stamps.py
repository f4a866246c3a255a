# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
ROS time stamps as integer nanoseconds: the one conversion to and from (sec, nanosec).

builtin_interfaces/Time is (int32 sec, uint32 nanosec); the package keeps times as integer
nanoseconds (no float, no rounding) and converts here only. No rclpy and no numpy: every layer
may use it, and `split_ns` / `join_ns` work on Python ints and on numpy integer arrays alike.
"""
NS_PER_S = 1_000_000_000


def split_ns(ns):
    """Return (sec, nanosec) of ns nanoseconds; an int, or an integer array (two arrays)."""
    return divmod(ns, NS_PER_S)


def join_ns(sec, nanosec):
    """Return the nanoseconds of (sec, nanosec); ints, or integer arrays of the same shape."""
    return sec * NS_PER_S + nanosec


def format_ns(ns):
    """Return ns as 'seconds.nanoseconds' (e.g. '12.000000345') without rounding."""
    sec, nanosec = split_ns(int(ns))
    return f'{sec}.{nanosec:09d}'


def stamp_ns(stamp):
    """Return the nanoseconds of a builtin_interfaces/Time (or Duration): its sec and nanosec."""
    return join_ns(int(stamp.sec), int(stamp.nanosec))
