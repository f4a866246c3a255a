# Parameters of the primary_controller node for the paper's 2-DOF arm (Badoiu, fig. 2).
# This file is the node's default when no --params-file is given; every key is declared, with
# its description and range, in primary_controller/control/controller_config.py (PARAMETERS), one to one.
/**/primary_controller:
  ros__parameters:
    # URDF text of the robot; when non-empty it wins over robot_description_file. (read-only)
    robot_description: ''
    # Path of a URDF file, or package://PKG/PATH (in PKG's share directory); '' means the
    # installed share/primary_controller/config/paper_2dof.urdf. (read-only)
    robot_description_file: ''
    # Arguments NAME:=VALUE of a .xacro robot_description_file, as on the xacro command line,
    # e.g. ['arm_id:=fr3', 'hand:=true']; [] for none. (read-only)
    xacro_arguments: []
    # A YAML file (path or package://PKG/PATH) shaped like MoveIt's config/joint_limits.yaml
    # (joint_limits: NAME: has_position_limits, min_position, max_position, has_velocity_limits,
    # max_velocity, has_effort_limits, max_effort) whose limits override the URDF's without
    # editing it; joint_limits.NAME.KEY parameters override the file; '' for none. (read-only)
    joint_limits_file: ''
    # Joints off the base_link -> tip_link chain that move with it (gripper fingers, a hand
    # beyond tip_link, a branch on a chain link) are locked and their links folded into the
    # chain link they hang from. Their positions (rad or m), read-only, as a map:
    #   locked_joint_positions:
    #     panda_finger_joint1: 0.02
    # Default: 0, or the nearest limit when 0 is outside the joint's limits; mimic joints follow
    # their leader (multiplier * leader + offset). The paper's arm has none.
    # First and last link of the serial chain in the URDF. (read-only)
    base_link: base_link
    tip_link: payload
    # Rotor inertia of each joint's motor, kg m^2, one per moving joint (eq. (20), (22): motor i
    # adds I_mi to A_ii); write zeros for none. Paper: I_m1 = 1.8e-2, I_m2 = 4.7605e-2.
    # (read-only)
    motor_inertias: [1.8e-2, 4.7605e-2]
    # Gravity in the base frame, m/s^2, 3 values. [] = not given: [0, 0, 0] for the built-in
    # paper arm (it moves in the horizontal plane: G = 0), standard gravity [0, 0, -9.81] along
    # -z of the base frame for any other robot description; the start-up log says which.
    gravity: []
    # A chain on which no moving link carries mass is refused (its torques would be the motor
    # inertias' I_m q'' alone: a description without <inertial>); true accepts it, for a study
    # of the motor inertias alone. (read-only)
    allow_massless_chain: false
    # Rate of the joint_states / dynamics stream and of the planned samples, Hz. (read-only)
    rate_hz: 1000.0
    # Configuration at start-up and after ~/reset, rad or m; [0, pi/2] puts O_s at (0.5, 0.3) m.
    initial_positions: [0.0, 1.5707963267948966]
    # Largest distance between a request's start and the current end-effector position, m
    # (and rad for the orientation of chains with 6+ joints).
    start_tolerance: 0.001
    # Longest accepted trajectory, s.
    max_duration: 600.0
    # Largest memory one request may need, MB. It is estimated from the request's samples
    # (duration x rate_hz) and the joints before anything is computed (about 2 kB per sample
    # for 2 joints, 4 kB for 7, responses included: a 600 s plan of the paper arm at 1 kHz is
    # ~1.3 GB); a larger request is rejected with the estimate.
    max_plan_memory_mb: 2048.0
    # Smallest singular value of the task Jacobian allowed along a path (m/rad).
    singularity_threshold: 0.001
    # The stream tick thread waits until this long before each deadline, then spins (us): a
    # wake-up from a timer comes 50-200 us late on a busy machine, the spin takes that out, for
    # up to this share of one core (200 us = 20 % at 1 kHz). At most a quarter of the period is
    # spun; 0 = wait only. (read-only)
    spin_margin_us: 200.0
    # The stream process (node <this node's name>_stream) asks for real-time scheduling of its
    # tick thread as ros2_control's controller_manager does: SCHED_FIFO at this priority, 1-99
    # (0 = normal scheduling). When the OS refuses, one warning says what to configure and the
    # stream runs on normal scheduling. (read-only)
    realtime_priority: 50
    # Lock the stream process memory in RAM (mlockall) when realtime_priority > 0. (read-only)
    lock_memory: true
    # CPUs the stream tick thread may run on, e.g. [1]; [] = any. (read-only)
    cpu_affinity: []
    # ros2_control outputs, both off by default.
    # Each tick's efforts Q as std_msgs/Float64MultiArray on this topic, in command_joints order,
    # published by the stream with the other stream topics on the same tick: point it at the
    # ~/commands topic of an effort_controllers/JointGroupEffortController, e.g.
    # /effort_controller/commands; '' = off. (read-only)
    effort_command_topic: ''
    # Joint order of effort_command_topic (chain joint names, as the JointGroupEffortController's
    # joints parameter lists them); [] = the chain's joints in order. (read-only)
    command_joints: []
    # Each accepted plan once as trajectory_msgs/JointTrajectory (header.stamp = t_start, points
    # with time_from_start, positions, velocities, accelerations and effort = Q), as
    # joint_trajectory_controller takes it on ~/joint_trajectory, e.g.
    # /joint_trajectory_controller/joint_trajectory; '' = off. (read-only)
    joint_trajectory_topic: ''
    # The point fields joint_trajectory_topic carries, of positions, velocities, accelerations
    # and effort (= Q). joint_trajectory_controller refuses a trajectory with effort unless its
    # command_interfaces include effort (then, effort alone: Q is added to its PID output as
    # feedforward; position and effort: Q is passed to the effort interface). (read-only)
    joint_trajectory_fields: [positions, velocities, accelerations]
    # joint_trajectory_topic carries every this-many-th planned sample and the last. (read-only)
    joint_trajectory_stride: 1
    # The last message on effort_command_topic when the stream ends (the node stops, or dies
    # and the stream process notices): hold = the holding torque G(q) of the last published
    # sample (mid-motion too), zero, nan (for hardware that treats NaN as "no command") or
    # none. A SIGKILL of the stream process sends nothing: the hardware's own command timeout
    # must act then (README, Feeding ros2_control). (read-only)
    effort_stop_command: hold
    # The robot's measured state, a sensor_msgs/JointState (joint_state_broadcaster's
    # /joint_states in a ros2_control bring-up; joints matched by name, others ignored): each
    # plan starts from it, and is refused when the stream holds a state farther from it than
    # start_tolerance (tip, m; joints, rad or m); ~/reset then holds the measured state.
    # '' = off: plans start from what the stream holds. (read-only)
    measured_joint_states_topic: ''
    # A measured state older than this refuses the plan, s.
    measured_state_max_age_s: 0.5
    # Accepted motions not finished, the running one included, at most: a plan_trajectory
    # whose start stamp is at or after the end of the last accepted motion, starting at its
    # goal, is queued and runs back to back. (read-only)
    max_queued_motions: 16
    # A payload: a rigid body held by tip_link, added to its inertial; 0 kg = the URDF as is.
    # Set with ros2 param set; it takes effect at the next request (plan, check or reset) and
    # is recorded in ~/model_parameters.
    payload:
      # kg
      mass: 0.0
      # its centre of mass in tip_link's frame, m
      center_of_mass: [0.0, 0.0, 0.0]
      # [ixx, iyy, izz, ixy, ixz, iyz] about its centre of mass, tip_link's axes, kg m^2
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Latest accepted scheduled start (a non-zero start stamp), s after the request.
    max_start_delay: 60.0
    # Earliest start of a "start now" request after its plan is computed, s: time to publish
    # the plan (~/planned_path) and answer the caller before the first sample.
    start_delay: 0.1
    # The watchdog: no tick of the stream for longer than this (s) is a stall: an ERROR status
    # 'primary_controller: stream' on /diagnostics at once, plans refused while it lasts, a WARN
    # with the stall count and the longest stall when ticks come back.
    stream_stall_s: 0.05
    # After a stall, a sample whose deadline passed more than this many periods ago is
    # skipped, not published late (no burst of stale torques): the stream goes on with the
    # sample due now, on the same grid; the skip is reported on /diagnostics and the run
    # recorded meanwhile is incomplete. 100 = 0.1 s at 1 kHz. (read-only)
    max_late_periods: 100
