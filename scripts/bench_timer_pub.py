# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The rival of the stream benchmark: a plain rclpy create_timer publisher of the same message.

    python scripts/bench_timer_pub.py [--rate 1000]

Publishes a 2-joint sensor_msgs/JointState (name, position, velocity, effort; stamped with
the node clock) from a 1/rate create_timer on a SingleThreadedExecutor, as a thin ROS node would.
"""
import argparse
import os
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy  # noqa: E402
from rclpy.executors import ExternalShutdownException  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rate', type=float, default=1000.0)
    args = p.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('bench_timer_pub')
    pub = node.create_publisher(JointState, '/primary_controller/joint_states',
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    msg = JointState(name=['joint1', 'joint2'], position=[0.0, 1.5707963267948966],
                     velocity=[0.0, 0.0], effort=[0.0, 0.0])
    clock = node.get_clock()

    def tick():
        msg.header.stamp = clock.now().to_msg()
        pub.publish(msg)

    node.create_timer(1.0 / args.rate, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
