# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 shell, the only rclpy users besides `review`: the nodes and what they share.

`controller_node` (+ `stream_process`, the stream's own process; `stream_rows` and
`cdr_stream`, the serialized samples; `plan_response`; `stream_watch`; `name_claim`),
`recorder_node`, `plant_node`, `taken` (the take thread they share), `plan_client` (the
plan_trajectory CLI), `parameters` (declaring `control.parameters` specs on a node),
`messages` (types, stamps, `RawTopics`), `node_main` (the shared main). What the nodes decide
lives in `control/`, rclpy-free.
"""
