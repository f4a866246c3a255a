# Parameters of the MuJoCo plant (executable plant_node, node plant); see docs/sim.md.
# Every key is a ParamSpec of primary_controller/control/plant_config.py (PARAMETERS), one to one;
# set them here or with --ros-args -p NAME:=VALUE at start-up. The comments are written from those
# specs by `make docs`: edit the specs, not the comments.
/**/plant:
  ros__parameters:
    # URDF text of the plant; when non-empty it wins over robot_description_file and the topic. ''
    # (with robot_description_file '') = the URDF the controller publishes on its
    # ~/robot_description topic (transient local). Give another URDF here to simulate a robot that
    # differs from the controller's model. Read-only.
    robot_description: ''
    # Path of a URDF file, or package://PKG/PATH (a .xacro file is expanded by xacro); '' =
    # robot_description, else the controller's ~/robot_description topic. Read-only.
    robot_description_file: ''
    # Arguments NAME:=VALUE of a .xacro robot_description_file; [] for none. Read-only.
    xacro_arguments: []
    # First link of the chain; '' = the controller's (~/model_parameters base_link). With a URDF
    # parameter and both links given, MuJoCo compiles it at start-up. Read-only.
    base_link: ''
    # Link whose pose is the simulated tip pose; '' = the controller's. Read-only.
    tip_link: ''
    # The controller node, whose ~/model_parameters (transient local: chain, motor inertias ->
    # armature, gravity, rate_hz, locked joints), ~/planned_path and ~/robot_description the plant
    # reads; relative: in the plant's namespace (/left/plant reads /left/primary_controller).
    # Read-only.
    controller: primary_controller
    # The torque stream: a sensor_msgs/JointState whose effort carries Q (the controller's
    # ~/joint_states), or a std_msgs/Float64MultiArray of Q in command_joints order; relative: in
    # the plant's namespace. Read-only.
    effort_topic: primary_controller/joint_states
    # Message type of effort_topic; auto = the type the topic's publishers offer. Float64MultiArray
    # carries no stamp: sample k is at t_0 + k / rate_hz, t_0 the ROS time of the first one. One
    # of: auto, sensor_msgs/msg/JointState, std_msgs/msg/Float64MultiArray; read-only.
    effort_topic_type: auto
    # Joint order of a Float64MultiArray effort stream; [] = the controller's joint names
    # (~/model_parameters joint_names), else the chain's. Read-only.
    command_joints: []
    # Joint PD around the feedforward, one gain per chain joint: Q + kp (q_plan - q) + kd (dq_plan
    # - dq), N m/rad (N/m for prismatic joints), the planned q, dq from the same JointState sample;
    # [] = zeros (the paper's pure primary controller). Read-only.
    kp: []
    # Derivative gains of the joint PD, as kp, N m s/rad (N s/m for prismatic joints); [] = zeros.
    # Read-only.
    kd: []
    # Effort between two samples: linear (interpolated; follows the smooth Q(t) of a plan to
    # O(h^2)) or zero (each sample held until the next, as a DAC). One of: linear, zero; read-only.
    hold: linear
    # Integration steps per sample period at most (step <= 1 / (substeps rate_hz); 10 at 1 kHz: 0.1
    # ms). In [1, 1000]; read-only.
    substeps: 10
    # MuJoCo integrator: RK4 (4th order; no stiff element here: no contact, no limit), implicit,
    # implicitfast or Euler. One of: RK4, implicit, implicitfast, Euler; read-only.
    integrator: RK4
    # State at the first sample, rad or m, one per chain joint; [] = the first JointState's
    # position and velocity (zeros within the limits for a Float64MultiArray stream). Read-only.
    initial_positions: []
    # When a plan starts (its first sample, stamped as the first pose of ~/planned_path), set the
    # plant state to that sample's q, dq, so every motion starts from its planned state even after
    # an idle drift (open loop under gravity is unstable). JointState streams only. Read-only.
    sync_on_plan: true
    # A gap between two samples longer than this (s) restarts the plant at the new sample's state
    # instead of integrating across it. In [0, 86400]; read-only.
    max_gap_s: 1.0
    # History depth of the effort subscription and the outputs (messages; 10000 = 10 s at 1 kHz).
    # In [1, 1000000]; read-only.
    queue_depth: 10000
    # locked_joint_positions.NAME, not set in this file. Position (rad or m) of a joint off the
    # chain; default: the controller's locked_joint_positions (its ~/model_parameters), which these
    # override. Given as a map under locked_joint_positions: in a params file, or as -p
    # locked_joint_positions.NAME:=VALUE; read-only. E.g.:
    #   locked_joint_positions:
    #     panda_finger_joint1: 0.02
