# The shape of ur_description's config/ur5e/joint_limits.yaml (Universal Robots' ROS 2
# description, an input of its xacro): angles with xacro's YAML tags !degrees / !radians.
joint_limits:
  shoulder_pan_joint:
    # acceleration limits are not publicly available
    has_acceleration_limits: false
    has_effort_limits: true
    has_position_limits: true
    has_velocity_limits: true
    max_effort: 150.0
    max_position: !degrees  360.0
    max_velocity: !degrees  180.0
    min_position: !degrees -360.0
  shoulder_lift_joint:
    has_acceleration_limits: false
    has_effort_limits: true
    has_position_limits: true
    has_velocity_limits: true
    max_effort: 150.0
    max_position: !radians  6.283185307179586
    max_velocity: !degrees  180.0
    min_position: !radians -6.283185307179586
