# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
rosbag2 bags with MCAP storage, without rclpy: the format, the recorder's core, recovery.

`writer` (mcap.writer.Writer with a bound on unflushed data), `rosbag2` (schemas, QoS, BagMetadata,
the bag directory), `recorder` (the recorder's core: what reaches the disk) and `recorder_runs`
(its runs), with `lanes` (options, lanes, topics, bag names), `losses` and `runs` (when runs start
and end), `run_checks` (holes skipped after a stall or lost, position jumps; compare_run's too),
`cdr` (stamps, plan spans, strings and JointState q, q' read from CDR bytes), `model_parameters`,
`recover`.
"""
