# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Source stamps of a topic, taken in a process of their own (`python stamp_probe.py TOPIC`).

A test process that also receives a large service response cannot measure a stream's pauses:
its own middleware threads are busy with the response. This probe subscribes to TOPIC
(sensor_msgs/JointState, reliable, depth 100000), prints 'ready' once its stamps span SETTLE_S
(the match is complete and the writer's hold after it, ~330 ms as measured here, is over;
'no stream' and exit 1 if none within READY_TIMEOUT_S) and, on a line on stdin or at end of
file, prints the source stamps (ns) it received as one JSON list.
"""
import json
import os
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

SETTLE_S = 1.0
READY_TIMEOUT_S = 60.0


def main():
    rclpy.init()
    node = rclpy.create_node('stamp_probe')
    stamps = []
    node.create_subscription(
        JointState, sys.argv[1], lambda data, info: stamps.append(info['source_timestamp']),
        QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not stamps or stamps[-1] - stamps[0] < SETTLE_S * 1e9:
        if time.monotonic() > deadline:
            print('no stream', flush=True)
            os._exit(1)
        time.sleep(0.05)
    print('ready', flush=True)
    sys.stdin.readline()
    print(json.dumps(list(stamps)), flush=True)
    os._exit(0)     # at once: a spinning executor thread at interpreter exit aborts the process


if __name__ == '__main__':
    main()
