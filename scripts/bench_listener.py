# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Independent subscriber for the benchmarks: stamps and receive times of a JointState topic.

    python scripts/bench_listener.py --out FILE.npz [--topic /primary_controller/joint_states]
        [--seconds 60]
    chrt -f 60 python scripts/bench_listener.py ...      (as a real-time consumer runs)

Subscribes raw (no deserialisation) and takes every queued message every 5 ms without an
executor (a Python callback per message cannot keep up with a 5 kHz stream on 2 cores); keeps
the header stamp, rmw's receive timestamp (taken by the middleware, not by Python) and the
source timestamp (the writer's clock when it wrote the sample) of every message, and writes
them to FILE.npz when the time is up or on SIGINT. Also in the file: the scheduling the process
ran with (policy and priority, as chrt left it) and, at every 5 ms wake-up, the hypervisor's
steal time of all CPUs (/proc/stat, clock ticks) with the system time it was read at.
"""
import argparse
import os
import signal
import struct
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from bench_proc import steal_ticks  # noqa: E402

POLICIES = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO', os.SCHED_RR: 'SCHED_RR'}


def scheduling():
    """Return the calling process's scheduling, e.g. 'SCHED_FIFO 60' or 'SCHED_OTHER'."""
    policy = os.sched_getscheduler(0)
    name = POLICIES.get(policy, f'policy {policy}')
    priority = os.sched_getparam(0).sched_priority
    return f'{name} {priority}' if priority else name


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', required=True)
    p.add_argument('--topic', default='/primary_controller/joint_states')
    p.add_argument('--seconds', type=float, default=3600.0)
    args = p.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('bench_listener')
    stamps, received, sources = [], [], []
    steal_at, steal = [], []
    unpack = struct.unpack_from
    sub = node.create_subscription(JointState, args.topic, lambda data: None,
                                   QoSProfile(depth=100000,
                                              reliability=ReliabilityPolicy.RELIABLE),
                                   raw=True)
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    deadline = time.monotonic() + args.seconds
    print(f'listening ({scheduling()})', flush=True)
    while not stop and time.monotonic() < deadline:
        time.sleep(0.005)
        steal_at.append(time.time_ns())
        steal.append(steal_ticks())
        while True:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
            if taken is None:
                break
            data, info = taken
            sec, nsec = unpack('<iI', data, 4)
            stamps.append(sec * 1_000_000_000 + nsec)
            received.append(info['received_timestamp'])
            sources.append(info['source_timestamp'])
    np.savez(args.out, stamps=np.array(stamps, dtype=np.int64),
             received=np.array(received, dtype=np.int64),
             sources=np.array(sources, dtype=np.int64),
             steal_at=np.array(steal_at, dtype=np.int64),
             steal_ticks=np.array(steal, dtype=np.int64), scheduling=scheduling())
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
