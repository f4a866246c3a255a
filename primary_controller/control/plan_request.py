# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
`nav_msgs/srv/GetPlan` to a line request and back: what ~/plan_trajectory reads and answers.

The request's poses give the line (metres in the base frame), their stamps the start time and
the duration, their orientations the pose task of 6+ joint chains (the response, a
`nav_msgs/Path`: `ros.plan_response`). Every rejection is a `PlanRejected` with its reason
(the README's contract).
"""
import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import PlanRejected
from ..core.trajectory import quaternion_matrix
from ..stamps import format_ns, NS_PER_S, stamp_ns


@dataclass(frozen=True)
class LineRequest:
    """
    A parsed request.

    Start and goal (3,) m, duration s, start time (ns, 0 = now) and the orientations (quaternions x
    y z w, None for "the current one" / "the start's").
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    start_ns: int
    start_quat: tuple
    goal_quat: tuple


def _quaternion(q):
    return None if (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0) else (q.x, q.y, q.z, q.w)


MAX_ECHO = 80   # characters of user text quoted back in a reason


def numbers_text(values):
    """Return values as '(a, b, ...)' with 6 significant digits (q, gravity in a log line)."""
    return '(' + ', '.join(f'{float(v):.6g}' for v in values) + ')'


def clip(text, limit=MAX_ECHO):
    """Return repr(text), cut to about limit characters (a reason never echoes a megabyte)."""
    if len(text) <= limit:
        return repr(text)
    return f'{text[:limit]!r}... ({len(text)} characters)'


def parse_request(request, base_link, now_ns, max_start_delay_s):
    """Return the `LineRequest` of a GetPlan request, or raise PlanRejected (frame, stamps)."""
    for which, pose in (('start', request.start), ('goal', request.goal)):
        frame = pose.header.frame_id
        if frame not in ('', base_link):
            raise PlanRejected(f'wrong frame: {which}.header.frame_id is {clip(frame)}; '
                               f'use {base_link!r} (or empty)')
        if pose.header.stamp.nanosec >= NS_PER_S:
            raise PlanRejected(f'{which}.header.stamp.nanosec = {pose.header.stamp.nanosec}: '
                               'must be < 1000000000')
    start_ns = stamp_ns(request.start.header.stamp)
    goal_ns = stamp_ns(request.goal.header.stamp)
    duration = (goal_ns - start_ns) * 1e-9
    if start_ns != 0 and start_ns <= now_ns:
        raise PlanRejected(f'start in the past: start.header.stamp = {format_ns(start_ns)} s '
                           f'is {(now_ns - start_ns) / 1e9:.6g} s before now '
                           f'({format_ns(now_ns)} s, ROS time)')
    if start_ns != 0 and start_ns - now_ns > max_start_delay_s * 1e9:
        raise PlanRejected(f'start too far ahead: start.header.stamp = {format_ns(start_ns)} '
                           f's is {(start_ns - now_ns) / 1e9:.6g} s from now, more than '
                           f'max_start_delay {max_start_delay_s:g} s')
    if not duration > 0.0:
        raise PlanRejected(f'duration must be > 0 s: goal.header.stamp - start.header.stamp '
                           f'= {duration:.9g} s')
    p0, p1 = request.start.pose.position, request.goal.pose.position
    return LineRequest(np.array([p0.x, p0.y, p0.z]), np.array([p1.x, p1.y, p1.z]), duration,
                       start_ns, _quaternion(request.start.pose.orientation),
                       _quaternion(request.goal.pose.orientation))


def rotation_of(quat):
    """Return the rotation matrix (3, 3) of a quaternion (x, y, z, w), or reject it."""
    norm = math.sqrt(sum(v * v for v in quat))
    if not norm > 0.0 or not math.isfinite(norm):
        raise PlanRejected(f'orientation quaternion ({", ".join(map(str, quat))}) is not a '
                           'rotation')
    return quaternion_matrix(list(quat))[0]


def orientations(line, R_now):
    """
    Return (R_start, R_goal) of a pose task.

    An all-zero quaternion means the current orientation (start) and the start's (goal).
    """
    R0 = R_now if line.start_quat is None else rotation_of(line.start_quat)
    R1 = R0 if line.goal_quat is None else rotation_of(line.goal_quat)
    return R0, R1
