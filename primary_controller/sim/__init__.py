# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The plant: the mechanism simulated by MuJoCo from the controller's URDF (no rclpy).

`plant.build_plant` compiles the model, `simulate.simulate` drives it with a torque stream,
`plant.tip_pose` is its forward kinematics. See docs/sim.md.
"""
