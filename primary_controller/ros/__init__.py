"""
The ROS 2 shell, the only rclpy users besides `review`: the nodes and what they share.

`controller_node` (+ `controller_config`, `plan_request`, `stream`, `stream_link`,
`stream_process`, `stream_rows`, `stream_health`, `name_claim`, `cdr_stream`),
`recorder_node` (+ `recorder_config`), `plant_node`, `taken` (the take thread they share),
`plan_client` (the plan_trajectory CLI), `parameters` (one ParamSpec style for every node),
`robot_description` (URDF files, package://, xacro), `messages` (types, stamps,
`RawTopics`), `node_main` (the shared main).
"""
