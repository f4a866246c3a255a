# Parameters of the MCAP recorder (executable recorder_node, node mcap_recorder); see
# docs/recorder.md.
# Every key is a ParamSpec of primary_controller/control/recorder_config.py (PARAMETERS), one to
# one; set them here or with --ros-args -p NAME:=VALUE at start-up. The comments are written from
# those specs by `make docs`: edit the specs, not the comments.
/**/mcap_recorder:
  ros__parameters:
    # Directory receiving one rosbag2 bag directory (NAME/NAME_0.mcap + metadata.yaml) per file;
    # created if missing. Relative paths are relative to the working directory. Read-only.
    output_dir: out/recordings
    # Topics to record. Relative names resolve against the recorder's namespace (root: joint_states
    # -> /joint_states; in /left: /left/joint_states), or against each entry of namespaces;
    # absolute ones are shared by all robots. * matches within one name level, ** across levels.
    # Topics are discovered periodically and subscribed to when a publisher appears. Read-only.
    # The defaults: primary_controller/*: the controller's topics (its joint_states with the
    # torques, robot_description, planned_path, dynamics, model_parameters); joint_states and
    # robot_description: a bring-up's own (joint_state_broadcaster's measured state), when one
    # runs; plant/*: the MuJoCo plant's outputs (plant_node), when one runs; /diagnostics: the
    # controller's status and the stream's health.
    topics: [primary_controller/*, joint_states, robot_description, plant/*, /diagnostics]
    # Robots to record into one recorder, by namespace (e.g. [/left, /right]; relative ones resolve
    # against the recorder's namespace, / is the root): relative topics, plan_topic and
    # joint_states resolve in each. per_run: each robot's runs go into files of its own, under
    # output_dir/NAMESPACE (the root's in output_dir); continuous: one bag holds them all. [] = the
    # recorder's own namespace only (one robot, files in output_dir). Read-only.
    namespaces: []
    # per_run: one bag per accepted trajectory, from the reception of a new plan_topic message to
    # its last pose stamp (t_end) + run_tail_s; continuous: one bag for the whole session. One of:
    # per_run, continuous; read-only.
    split: per_run
    # MCAP chunk compression. One of: zstd, lz4, none; read-only.
    compression: zstd
    # Bytes of uncompressed data after which a chunk is closed (786432 as rosbag2). In [1024,
    # 1073741824]; read-only.
    chunk_size: 786432
    # Bound on the age of data not yet on disk (s): the open chunk is written, flushed and fsynced
    # before its oldest message gets older than this. A SIGKILL or a power loss loses at most this
    # much. In [0.01, 60]; read-only.
    max_unflushed_s: 0.5
    # per_run: seconds recorded after the last planned sample (t_end) before the bag is closed. In
    # [0, 60]; read-only.
    run_tail_s: 0.5
    # per_run: messages received up to this long before the plan message (before t_start if the
    # plan came later) are written into its run (samples that overtook the plan message); a queued
    # motion's run: up to this long before its t_start; 0 disables (s). In [0, 10]; read-only.
    pre_roll_s: 0.5
    # Messages are kept this long while no run is open (s), so that a plan message delivered after
    # its samples still gets its whole run, with a WARN: a reliable message lost on the way is
    # repeated at the writer's heartbeat (Fast DDS: 3 s). A plan that arrives after its end and
    # starts before the oldest message kept (the latched plan of a motion over before the recorder
    # started) starts no run. 0: no late plan starts one. In [0, 60]; read-only.
    late_plan_s: 10.0
    # nav_msgs/Path topic whose new messages start a run (header.stamp = t_start, last pose stamp =
    # t_end); a plan whose t_end is already past starts one only as late_plan_s says. Its sibling
    # model_parameters (latched YAML, rate_hz) gives the period of the samples that are checked for
    # losses and completeness (written into each bag's custom_data), its sibling joint_states the
    # samples checked, and its sibling stops (the controller's ~/stops) ends the run a stop cut at
    # its rest. Relative: resolved in each namespace (root: /primary_controller/planned_path).
    # Read-only.
    plan_topic: primary_controller/planned_path
    # Subscription history depth (messages); at 1 kHz, 10000 is 10 s of slack. In [1, 1000000];
    # read-only.
    queue_depth: 10000
    # Period of the topic discovery for patterns and not yet published topics (s). In [0.01, 10];
    # read-only.
    discovery_period_s: 0.2
    # Period of the take thread (s): it wakes, takes every queued message of every topic and writes
    # them as one batch in received order. Longer: fewer wake-ups, more messages per batch; the
    # period used is at most max_unflushed_s / 5 (that bound taken within [5 ms, 50 ms]), for the
    # flush bound. In [0.001, 0.1]; read-only.
    take_period_s: 0.01
