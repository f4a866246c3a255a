# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The answer of ~/plan_trajectory and ~/check_trajectory: the plan as a `nav_msgs/Path`."""
import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from ..core.errors import stop_if
from ..stamps import split_ns
from .messages import time_msg


class PathResponse:
    """
    The plan as a nav_msgs/Path, its PoseStamped objects reused from one response to the next.

    rclpy serializes a response when it is sent, and the plan services share one mutually
    exclusive callback group: 3x cheaper than building new ones.
    """

    MAX_CACHED = 20_000   # poses kept for the next response (~20 MB); longer plans build theirs

    def __init__(self, frame_id):
        self.frame_id = frame_id
        self._poses = []

    def message(self, x, quat, stamps, cancelled=None):
        """
        Return the Path of positions x (N, 3), quaternions (N, 4) x y z w, stamps (N,) ns.

        cancelled() -> True stops it (`errors.Interrupted`): 600 001 poses take ~10 s here.
        """
        poses = self._poses if len(stamps) <= self.MAX_CACHED else []
        while len(poses) < len(stamps):
            if len(poses) % 10_000 == 0:
                stop_if(cancelled)
            pose = PoseStamped()
            pose.header.frame_id = self.frame_id
            poses.append(pose)
        msg = Path()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = time_msg(int(stamps[0]))
        sec, nanosec = split_ns(np.asarray(stamps))
        rows = zip(poses, sec.tolist(), nanosec.tolist(),
                   np.concatenate([x, quat], axis=1).tolist())
        for k, (pose, s, ns, (px, py, pz, ox, oy, oz, ow)) in enumerate(rows):
            if k % 10_000 == 0:
                stop_if(cancelled)
            stamp = pose.header.stamp
            stamp.sec, stamp.nanosec = s, ns
            position, orientation = pose.pose.position, pose.pose.orientation
            position.x, position.y, position.z = px, py, pz
            orientation.x, orientation.y, orientation.z, orientation.w = ox, oy, oz, ow
        msg.poses = poses[:len(stamps)]
        return msg
