# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's decisions without rclpy: between the ROS shell (`ros/`) and `core/`+`recording/`.

The stream's scheduler (`stream`), its link to the stream process (`stream_link`), its health
(`stream_health`) and its middleware kept on loopback (`loopback`); the nodes' configuration
(`parameters`, `controller_config`, `recorder_config`, `plant_config` with the plant's restart
rule, `robot_description`) and their documentation written from the specs (`parameter_docs`,
`make docs`); a plan request parsed (`plan_request`), the measured state (`measured_state`), the
run-time parameters (`run_time_parameters`) and the `<ros2_control>` block of a URDF
(`ros2_control_block`). Everything here runs without ROS: the nodes in `ros/` translate messages
and parameters to and from it.
"""
