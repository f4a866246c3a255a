# The shape of a MoveIt 2 config's joint_limits.yaml loaded as node parameters (as ICube's
# KUKA configurations ship it): /**: ros__parameters: robot_description_planning: joint_limits.
/**:
  ros__parameters:
    robot_description_planning:
      default_velocity_scaling_factor: 0.1
      default_acceleration_scaling_factor: 0.1
      joint_limits:
        shoulder_pan_joint:
          has_velocity_limits: true
          max_velocity: 1.0
          has_acceleration_limits: false
          max_acceleration: 0.0
