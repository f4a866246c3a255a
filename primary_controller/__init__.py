"""primary_controller: primary-controller torques of serial robot arms (Badoiu's method).

Math modules (numpy only): kinematics, model, urdf_model, dynamics, trajectory,
inverse_geometry, planner, paper_2dof. ROS shells: controller_node, plan_client, recorder_node.
"""
