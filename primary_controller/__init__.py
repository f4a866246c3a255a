# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
primary_controller: primary-controller torques of serial robot arms (Badoiu's method).

The folders are the layers: `core` (the paper, numpy only; `core/fast` its compiled kernels),
`ros` (the nodes), `recording` (rosbag2 bags, no rclpy), `review` (offline comparison, demo).
"""
