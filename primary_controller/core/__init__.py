# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The paper's method, numpy only: one function per equation, a frozen model, pure functions.

`model` (ChainModel), `urdf` (URDF -> ChainModel, with `urdf_reader`, `urdf_limits`,
`urdf_reduction` and `inertial`), `kinematics` eq. (1)-(6), `dynamics` eq. (7)-(13),
`trajectory` eq. (14)-(15), `paper_2dof` eq. (20)-(24), `inverse_geometry`, `joint_motion`
(q', q'' and the minimum-norm path), `joint_limits`, `planner` (a whole checked plan),
`errors`. `fast/` holds the compiled kernels the planner runs (speed only, tested against these
modules). No ROS import anywhere here.
"""
