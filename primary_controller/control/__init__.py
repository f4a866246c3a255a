"""
The controller's decisions without rclpy: between the ROS shell (`ros/`) and `core/`+`recording/`.

The stream's scheduler (`stream`), its link to the stream process (`stream_link`) and its
health (`stream_health`); the nodes' configuration (`parameters`, `controller_config`,
`recorder_config`, `robot_description`); a plan request parsed (`plan_request`), the measured
state (`measured_state`) and the run-time parameters (`run_time_parameters`). Everything here
runs without ROS: the nodes in `ros/` translate messages and parameters to and from it.
"""
