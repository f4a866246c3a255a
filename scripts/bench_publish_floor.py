# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The floor of the stream's per-tick cost: one rclpy publish of a serialized JointState row.

    python scripts/bench_publish_floor.py [--samples 3000] [--readers 1] [--spin-margin-us 200]
        [--listener-out FILE.npz]

A publisher process with the stream process's real-time settings (SCHED_FIFO 50, middleware
threads at 49, memory locked: `realtime.configure_realtime`, normal scheduling if refused)
publishes the 116-byte 2-joint JointState CDR row at absolute deadlines 1 ms apart, as the
stream process does: it sleeps until spin-margin-us before the deadline, spins to it, writes
the deadline into the row's header stamp and publishes. The first of the `--readers`
subscriber processes is the benchmarks' listener (scripts/bench_listener.py, its file at
--listener-out), so that the writer-side lateness of this publisher (rmw's source timestamp
minus the header stamp) is seen as the stream's listener sees the stream's; the others are
plain raw subscribers. Prints one JSON line: the publish call's p50 / p99 / max (us), what
Fast DDS and the machine cost per publish, and this process's own publish lateness (deadline
-> publish returned, as the stream's StreamStatus counts it) and what Linux counted of its
publishing thread meanwhile (preemptions, time waiting for a CPU), and the machine's load
(how busy the CPUs were, and how much of it processes other than these).
"""
import argparse
import json
import mmap
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 90 + 100))

import numpy as np  # noqa: E402

from bench_proc import load_now, load_since, main_thread, since  # noqa: E402

TOPIC = '/bench_floor'
PERIOD_NS = 1_000_000
STAMP = struct.Struct('<iI')     # the header stamp, 4 bytes into the CDR row
READER = """
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('floor_reader')
node.create_subscription(JointState, '/bench_floor', lambda m: None,
                         QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
                         raw=True)
rclpy.spin(node)
"""


def percentiles_us(ns):
    """Return p50 / p99 / max of values in ns, in us."""
    us = np.asarray(ns, dtype=float) * 1e-3
    return {'p50': float(np.percentile(us, 50)), 'p99': float(np.percentile(us, 99)),
            'max': float(us.max())}


def publish_on_deadlines(publish, row, samples, spin_margin_ns):
    """Publish row at `samples` deadlines 1 ms apart; return (call cost, lateness), ns arrays."""
    cost = np.zeros(samples, dtype=np.int64)
    late = np.zeros(samples, dtype=np.int64)
    clock, counter = time.time_ns, time.perf_counter_ns
    anchor = (clock() // PERIOD_NS + 2) * PERIOD_NS
    for k in range(samples):
        deadline = anchor + k * PERIOD_NS
        left = deadline - spin_margin_ns - clock()
        if left > 0:
            time.sleep(left * 1e-9)
        while clock() < deadline:
            pass
        STAMP.pack_into(row, 4, deadline // 1_000_000_000, deadline % 1_000_000_000)
        t0 = counter()
        publish(row[:])
        cost[k] = counter() - t0
        late[k] = clock() - deadline
    return cost, late


def stream_transport():
    """
    Return (the stream process's environment, its socket proof), or exit with the refusal.

    The loopback UDP profile by default (`control.loopback`), checked before any process
    starts; the publisher takes it, the readers keep their own: the floor of the transport the
    stream uses.
    """
    from primary_controller.control.loopback import (checked_stream_environment,
                                                     loopback_refusal, PROVE_VARIABLE)
    env, refusal = checked_stream_environment(dict(os.environ))
    if refusal:
        raise SystemExit(f'bench_publish_floor: {refusal}')
    return env, loopback_refusal if env.get(PROVE_VARIABLE) else (lambda: '')


def parse_args(argv):
    """Return the command line's arguments."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--samples', type=int, default=3000)
    p.add_argument('--readers', type=int, default=1)
    p.add_argument('--spin-margin-us', type=float, default=200.0,
                   help="spin this long before each deadline (the stream's default)")
    p.add_argument('--listener-out', default='',
                   help='where the listener writes its file (default: a temporary file)')
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    env, prove = stream_transport()
    listener_out = args.listener_out or str(Path(tempfile.mkdtemp()) / 'floor.npz')
    listener = subprocess.Popen([sys.executable, str(Path(__file__).with_name(
        'bench_listener.py')), '--out', listener_out, '--topic', TOPIC],
        stdout=subprocess.DEVNULL)
    readers = [subprocess.Popen([sys.executable, '-c', READER])
               for _ in range(args.readers - 1)]
    os.environ.clear()
    os.environ.update(env)
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from primary_controller.ros.realtime import configure_realtime
    rclpy.init()
    try:
        node = rclpy.create_node('floor_publisher')
        pub = node.create_publisher(JointState, TOPIC,
                                    QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        refusal = prove()
        if refusal:
            raise SystemExit(f'bench_publish_floor: {refusal}')
        data = serialize_message(JointState(name=['joint1', 'joint2'], position=[0.0, 1.0],
                                            velocity=[0.0, 0.0], effort=[0.0, 0.0]))
        row = mmap.mmap(-1, len(data))       # as the stream's rows: a slice of it is bytes
        row[:] = data
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < args.readers and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)     # past Fast DDS's hold of a writer after a reader matched
        scheduling, _ = configure_realtime(50)
        ours = [os.getpid(), listener.pid] + [r.pid for r in readers]
        counts, load = main_thread(os.getpid()), load_now(ours)
        cost, late = publish_on_deadlines(pub.publish, row, args.samples,
                                          int(args.spin_margin_us * 1e3))
        counts, load = since(counts, main_thread(os.getpid())), load_since(load, ours)
        time.sleep(0.1)     # the last samples reach the listener
        out = {'readers': args.readers, 'samples': args.samples, 'bytes': len(data),
               'scheduling': scheduling} | percentiles_us(cost)
        out['publish_lateness_us'] = percentiles_us(late)
        out['spin_margin_us'] = args.spin_margin_us
        out['tick_thread'] = counts
        out['load'] = load
        out['listener_npz'] = listener_out
    finally:
        for r in readers:
            r.kill()
            r.wait()
        listener.send_signal(signal.SIGINT)
        listener.wait(timeout=30)
        rclpy.try_shutdown()
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
