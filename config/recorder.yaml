# Parameters of the MCAP recorder (executable recorder_node, node mcap_recorder).
# One key per parameter declared in primary_controller/control/recorder_config.py (PARAMETERS); all
# are read-only: set them here or with --ros-args -p NAME:=VALUE at start-up. See docs/recorder.md.
/**/mcap_recorder:
  ros__parameters:
    # Directory receiving one rosbag2 bag directory (NAME/NAME_0.mcap + metadata.yaml) per
    # file; created if missing. Relative paths are relative to the working directory.
    output_dir: out/recordings
    # Topics to record. Relative names resolve against the recorder's namespace (root:
    # joint_states -> /joint_states; in /left: /left/joint_states), or against each entry of
    # namespaces; absolute ones are shared by all robots. * matches within one name level, **
    # across levels. Topics are discovered periodically and subscribed to when a publisher
    # appears. primary_controller/*: the controller's topics (its joint_states with the
    # torques, robot_description, planned_path, dynamics, model_parameters); joint_states and
    # robot_description: a bring-up's own (joint_state_broadcaster's measured state), when one
    # runs; plant/*: the MuJoCo plant's outputs (plant_node), when one runs.
    topics:
      - primary_controller/*
      - joint_states
      - robot_description
      - plant/*
      - /diagnostics
    # Robots to record into one recorder, by namespace (e.g. [/left, /right]; relative ones
    # resolve against the recorder's namespace, / is the root): relative topics, plan_topic and
    # joint_states resolve in each. per_run: each robot's runs go into files of its own, under
    # output_dir/NAMESPACE (the root's in output_dir); continuous: one bag holds them all.
    # [] = the recorder's own namespace only (one robot, files in output_dir).
    namespaces: []
    # per_run: one bag per accepted trajectory, from the reception of a new plan_topic message
    # to its last pose stamp (t_end) + run_tail_s; continuous: one bag for the whole session.
    split: per_run
    # Chunk compression: zstd, lz4 or none.
    compression: zstd
    # Bytes of uncompressed data after which a chunk is closed (1024 .. 2^30; 786432 as rosbag2).
    chunk_size: 786432
    # Bound on the age of data not yet on disk (s, 0.01 .. 60): the open chunk is written,
    # flushed and fsynced before its oldest message gets older than this. A SIGKILL or a power
    # loss loses at most this much.
    max_unflushed_s: 0.5
    # per_run: seconds recorded after t_end before the bag is closed (0 .. 60).
    run_tail_s: 0.5
    # per_run: messages received up to this long before the plan message (before t_start if the
    # plan came later) are written into its run (s, 0 .. 10; 0 disables).
    pre_roll_s: 0.5
    # Messages are kept this long while no run is open (s, 0 .. 60), so that a plan message
    # delivered after its samples still gets its whole run, with a WARN: a reliable message
    # lost on the way is repeated at the writer's heartbeat (Fast DDS: 3 s). A plan that
    # arrives after its end and starts before the oldest message kept (the latched plan of a
    # motion over before the recorder started) starts no run. 0: no late plan starts one.
    late_plan_s: 10.0
    # nav_msgs/Path topic whose new messages start a run (header.stamp = t_start, last pose
    # stamp = t_end); a plan whose t_end is already past starts one only as late_plan_s says.
    # Its sibling model_parameters (latched YAML, rate_hz) gives the period of the samples
    # that are checked for losses and completeness (written into each bag's custom_data), and
    # its sibling joint_states (/primary_controller/joint_states) the samples checked.
    # Relative: resolved in each namespace (root: /primary_controller/planned_path).
    plan_topic: primary_controller/planned_path
    # Subscription history depth in messages (1 .. 1000000); 10000 = 10 s at 1 kHz.
    queue_depth: 10000
    # Period of the topic discovery (s, 0.01 .. 10).
    discovery_period_s: 0.2
    # Period of the take thread (s, 0.001 .. 0.1): it wakes, takes every queued message of
    # every topic and writes them as one batch in received order. Longer: fewer wake-ups, more
    # messages per batch; capped at max_unflushed_s / 5 (at least 5 ms) for the flush bound.
    take_period_s: 0.01
