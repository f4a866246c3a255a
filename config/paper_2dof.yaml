# Parameters of the primary_controller node for the paper's 2-DOF arm (Badoiu, fig. 2).
# This file is the node's default when no --params-file is given; every key is a ParamSpec of
# primary_controller/control/controller_config.py (PARAMETERS), one to one. The comments are
# written from those specs by `make docs`: edit the specs, not the comments.
/**/primary_controller:
  ros__parameters:
    # URDF text of the robot; when non-empty it wins over robot_description_file. Read-only.
    robot_description: ''
    # Path of a URDF file, or package://PKG/PATH (in PKG's share directory); a .xacro file is
    # expanded by xacro; '' = the installed share/primary_controller/config/paper_2dof.urdf.
    # Read-only.
    robot_description_file: ''
    # Arguments NAME:=VALUE of a .xacro robot_description_file, as on the xacro command line, e.g.
    # ['arm_id:=fr3', 'hand:=true']; [] for none. Read-only.
    xacro_arguments: []
    # A YAML file (path or package://PKG/PATH) shaped like MoveIt's config/joint_limits.yaml
    # (joint_limits: NAME: has_position_limits, min_position, max_position, has_velocity_limits,
    # max_velocity, has_effort_limits, max_effort) whose limits override the URDF's without editing
    # it; joint_limits.NAME.KEY parameters override the file; '' = none. Read-only.
    joint_limits_file: ''
    # First link of the serial chain in the URDF. Read-only.
    base_link: base_link
    # Last link of the serial chain in the URDF: the end effector whose motion a request gives.
    # Read-only.
    tip_link: payload
    # Rotor inertia of each joint's motor, kg m^2, one per moving joint (eq. (20), (22): motor i
    # adds I_mi to A_ii); zeros or [] for none. Read-only.
    # The paper: I_m1 = 1.8e-2, I_m2 = 4.7605e-2.
    motor_inertias: [0.018, 0.047605]
    # Gravity in the base frame, m/s^2, 3 values; [] = not given: [0, 0, 0] for the built-in paper
    # arm (it moves in the horizontal plane: G = 0), standard gravity [0, 0, -9.81] along -z of the
    # base frame for any other robot description; the start-up log says which. Read-only.
    gravity: []
    # Accept a chain on which no moving link carries mass (its torques would be the motor inertias'
    # I_m q'' alone: a description without <inertial>), for a study of the motor inertias alone;
    # false: such a description is refused, naming the file. Read-only.
    allow_massless_chain: false
    # Rate of the joint_states / dynamics stream and of the planned samples, Hz. In [1, 10000];
    # read-only.
    rate_hz: 1000.0
    # Configuration at start-up and after ~/reset, rad or m, one per joint, within the joint
    # limits. Read-only.
    # The paper: [0, pi/2] puts O_s at (0.5, 0.3) m.
    initial_positions: [0.0, 1.5707963267948966]
    # Largest distance of a request's start from where the stream holds the arm: the tip, m, and
    # for chains with 6+ joints its orientation, rad; with measured_joint_states_topic also the
    # largest distance between the measured state and the state the stream holds (the tip, m; each
    # joint, rad or m). In [1e-9, 1]; settable at run time (ros2 param set).
    start_tolerance: 0.001
    # Largest memory one request may need, MB, estimated from its samples (duration x rate_hz) and
    # the joints before anything is computed (about 2 kB per sample for 2 joints, 4 kB for 7,
    # responses included: a 600 s plan of the paper arm at 1 kHz is ~1.3 GB); a larger request is
    # rejected with the estimate. In [1, 1000000]; settable at run time (ros2 param set).
    max_plan_memory_mb: 2048.0
    # Longest accepted trajectory, s. In [0.001, 86400]; settable at run time (ros2 param set).
    max_duration: 600.0
    # Smallest singular value of the task Jacobian allowed along a path (m/rad). In [0, 1];
    # settable at run time (ros2 param set).
    singularity_threshold: 0.001
    # The stream tick thread waits until this long before each deadline, then spins (us): a wake-up
    # from a timer comes 50-200 us late on a busy machine, the spin takes that out, for up to this
    # share of one core (200 us = 20 % at 1 kHz). At most a quarter of the period is spun; 0 = wait
    # only. In [0, 1000]; read-only.
    spin_margin_us: 200.0
    # SCHED_FIFO priority of the stream process's tick thread (node <this node's name>_stream),
    # 1-99, as ros2_control's controller_manager asks for its thread_priority; 0 = normal
    # scheduling. When the OS refuses, one warning says what to configure and the stream runs on
    # normal scheduling. In [0, 99]; read-only.
    realtime_priority: 50
    # Lock the stream process memory in RAM (mlockall) when realtime_priority > 0. Read-only.
    lock_memory: true
    # CPUs the stream tick thread may run on, e.g. [1]; [] = any. Read-only.
    cpu_affinity: []
    # Each tick's efforts Q as std_msgs/Float64MultiArray on this topic, in command_joints order,
    # published by the stream process with the other stream topics on the same tick: point it at
    # the ~/commands topic of an effort_controllers/JointGroupEffortController (ros2_control), e.g.
    # /effort_controller/commands; '' = off. Read-only.
    effort_command_topic: ''
    # Joint order of effort_command_topic (chain joint names, as the JointGroupEffortController's
    # joints parameter lists them); [] = the chain's joints in order. Read-only.
    command_joints: []
    # Each accepted plan once as trajectory_msgs/JointTrajectory on this topic (header.stamp =
    # t_start; points with time_from_start and the fields joint_trajectory_fields lists), as
    # joint_trajectory_controller takes it on ~/joint_trajectory, e.g.
    # /joint_trajectory_controller/joint_trajectory; '' = off. Read-only.
    joint_trajectory_topic: ''
    # The point fields joint_trajectory_topic carries, of positions (required), velocities,
    # accelerations and effort (= Q, not in the default). joint_trajectory_controller refuses a
    # trajectory with effort unless its command_interfaces include effort (then, effort alone: Q is
    # added to its PID output as feedforward; position and effort: Q is passed to the effort
    # interface). Read-only.
    joint_trajectory_fields: [positions, velocities, accelerations]
    # joint_trajectory_topic carries every this-many-th planned sample and the last. In [1,
    # 1000000]; read-only.
    joint_trajectory_stride: 1
    # The last message on effort_command_topic when the stream ends (the node stops, or dies and
    # the stream process notices): hold = the holding torque G(q) of the last published sample
    # (mid-motion too), zero, nan (for hardware that treats NaN as "no command") or none. A SIGKILL
    # of the stream process sends nothing: the hardware's own command timeout must act then
    # (README, Feeding ros2_control). Read-only.
    effort_stop_command: hold
    # The robot's measured state, a sensor_msgs/JointState (joint_state_broadcaster's /joint_states
    # in a ros2_control bring-up; joints matched by name, others ignored): each plan starts from
    # it, and is refused when the stream holds a state farther from it than start_tolerance;
    # ~/reset then holds the measured state. '' = off: plans start from what the stream holds.
    # Read-only.
    measured_joint_states_topic: ''
    # A measured state older than this refuses the plan, s. In [0.001, 3600]; settable at run time
    # (ros2 param set).
    measured_state_max_age_s: 0.5
    # The clock offset allowed between a measured state's header.stamp and this clock, s: a state
    # stamped further ahead, or older by its stamp than measured_state_max_age_s plus this, refuses
    # the plan (so does stamp 0). In [0, 60]; settable at run time (ros2 param set).
    measured_stamp_tolerance_s: 0.1
    # Configure and activate at start (a managed node: ros2 lifecycle set NODE configure, then
    # activate, when false). Activation with measured_joint_states_topic holds the first fresh
    # measured state; autostart keeps looking for one. Read-only.
    autostart: true
    # With measured_joint_states_topic, how long an activate waits for a fresh measured state
    # before it is refused with the reason, s. In [0, 600]; read-only.
    measured_state_wait_s: 5.0
    # How long ~/stop takes to bring a running motion to rest, s: from the state of the first
    # sample not out when the stop takes effect, a deceleration whose velocity is a cubic (q, its
    # velocity and acceleration continuous), torques from the same model, shortened when it would
    # leave the position limits; then the hold of the rest state. Refused (at configure at
    # initial_positions, at a set at the held state) when a stop from the velocity limits in that
    # time would exceed an effort limit, naming the shortest that works. In [0.001, 60]; settable
    # at run time (ros2 param set).
    stop_time: 0.5
    # The most a commanded torque may change, N m/s (N/s for a prismatic joint), one per joint in
    # command_joints order (the chain order when command_joints is empty); [] = no bound. Every
    # plan is checked over its samples and at its seam (from the torque held before it: a payload
    # change since shows there) and refused naming the joint, the time and the rate; a ~/reset that
    # would step the held torque beyond it is refused; a stop over it is said in its answer.
    # Read-only.
    max_effort_rate: []
    # The idle effort command (while no motion runs): hold = G(q) of the held q; measured_gravity =
    # G(q) of the newest measured state (gravity compensation of the arm as it is; needs
    # measured_joint_states_topic and effort_command_topic), falling back to the hold while none
    # arrived within measured_state_max_age_s (WARN, /diagnostics); ~/joint_states and ~/dynamics
    # keep the hold. Read-only.
    idle_effort: hold
    # Accepted motions not finished, the running one included, at most: a plan_trajectory whose
    # start stamp is at or after the end of the last accepted motion, starting at its goal, is
    # queued and runs back to back; one more is refused naming the bound. In [1, 1000]; read-only.
    max_queued_motions: 16
    payload:
      # A payload: a rigid body held by tip_link, added to its inertial, kg; 0 = the URDF as is.
      # Set with ros2 param set, it takes effect at the next request (plan, check or reset) and is
      # recorded in ~/model_parameters. In [0, 1000000]; settable at run time (ros2 param set).
      mass: 0.0
      # The payload's centre of mass in tip_link's frame, m (3 values). Settable at run time (ros2
      # param set).
      center_of_mass: [0.0, 0.0, 0.0]
      # The payload's inertia [ixx, iyy, izz, ixy, ixz, iyz] about its centre of mass in tip_link's
      # axes, kg m^2: positive semi-definite and within the triangle inequality; zeros when
      # payload.mass is 0. Settable at run time (ros2 param set).
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Latest accepted scheduled start (a non-zero start stamp), s after the request: a later one is
    # rejected. In [0, 86400]; settable at run time (ros2 param set).
    max_start_delay: 60.0
    # Earliest start of a "start now" request after its plan is computed, s: time to publish the
    # plan (~/planned_path) and answer the caller before the first sample. In [0, 10]; settable at
    # run time (ros2 param set).
    start_delay: 0.1
    # How long a starting controller looks in the ROS graph for a node of its own name (on another
    # machine; one on this host is refused at once by a lock file), s, before its stream starts; 0
    # = one look (a node not discovered by then is not seen). In [0, 60]; read-only.
    name_check_wait_s: 1.0
    # The watchdog: no tick of the stream for longer than this (s) is a stall: an ERROR status
    # '<this node's name>: stream' on /diagnostics at once, plans refused while it lasts, a WARN
    # with the stall count and the longest stall when ticks come back; takes effect at once. In
    # [0.001, 60]; settable at run time (ros2 param set).
    stream_stall_s: 0.05
    # After a stall, a sample whose deadline passed more than this many periods ago is skipped, not
    # published late (no burst of stale torques): the stream goes on with the sample due now, on
    # the same grid; the skip is reported on /diagnostics and the run recorded meanwhile is
    # incomplete. 100 = 0.1 s at 1 kHz. In [1, 1000000]; read-only.
    max_late_periods: 100
    # locked_joint_positions.NAME, not set in this file. Position (rad or m) at which a joint off
    # the chain is locked; default 0, or the nearest limit when 0 is outside its limits; mimic
    # joints follow their leader. Given as a map under locked_joint_positions: in a params file, or
    # as -p locked_joint_positions.NAME:=VALUE; read-only. E.g.:
    #   locked_joint_positions:
    #     panda_finger_joint1: 0.02
    # joint_limits.NAME.KEY, not set in this file. joint_limits.NAME.KEY (KEY as in
    # joint_limits.yaml: has_position_limits, min_position, max_position, has_velocity_limits,
    # max_velocity, has_effort_limits, max_effort) overrides the URDF limit and joint_limits_file.
    # Given as a map under joint_limits: in a params file, or as -p joint_limits.NAME.KEY:=VALUE;
    # read-only. E.g.:
    #   joint_limits:
    #     panda_joint1:
    #       max_velocity: 2.0
