"""
rosbag2 bags with MCAP storage, without rclpy: the format, the recorder's core, recovery.

`writer` (mcap.writer.Writer with a bound on unflushed data), `rosbag2` (schemas, QoS,
BagMetadata, the bag directory), `recorder` (the recorder's core: what reaches the disk), with
`lanes` (options, lanes, topics, bag names), `losses` and `runs` (when runs start and end),
`cdr` (stamps, plan spans and strings read from CDR bytes), `model_parameters`, `recover`.
"""
