"""
Freezes of the stream process in a motion: how often a row long due is still published after one.

    python scripts/bench_freeze.py --freezes 100 [--freeze-at 0.3] [--freeze-for 0.6]
        [--duration 1.2]

Starts a `controller_node` (the paper arm, effort_command_topic set, in namespace /bench_freeze
of the ROS_DOMAIN_ID of the environment; LOCALHOST discovery) and, per freeze, plans a line
(back and forth between (0.5, 0.3) and (0.5, 0.5)), stops its stream process with SIGSTOP
freeze_at s after the motion's start, for freeze_for s, lets it go with SIGCONT and waits for
the motion's end. A subscriber of its own takes joint_states, ~/dynamics and the effort
commands raw, each with rmw's source timestamp (the writer's clock when it wrote the row): a
row's lateness is its source timestamp minus its stamp (the effort rows carry no stamp: each
is the row of the joint_states sample written just before it, in the same tick). The stream's
skip rule says no row goes out later than max_late_periods periods (0.1 s at the defaults)
after its stamp; the figure is how many freezes still let one out, and the worst lateness of a
published row over all freezes (and its topic). Rows taken before the first freeze or in the
idle hold between motions count too. A loaded machine adds stalls of its own: they are in the
figures as they are in a real run.
"""
import argparse
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from nav_msgs.srv import GetPlan  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from primary_controller.control.controller_config import default_parameters  # noqa: E402
from primary_controller.ros.plan_client import build_request  # noqa: E402

NS = '/bench_freeze'
TOPICS = (('joint_states', JointState, f'{NS}/primary_controller/joint_states'),
          ('dynamics', JointTrajectory, f'{NS}/primary_controller/dynamics'),
          ('effort', Float64MultiArray, f'{NS}/effort'))
ENDS = ((0.5, 0.3), (0.5, 0.5))
VENV_BIN = Path(sys.executable).parent


class Rows:
    """Takes the three topics raw every 5 ms on a thread: (stamp or None, source ts) per row."""

    def __init__(self, node):
        qos = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
        self.subs = {key: node.create_subscription(cls, name, lambda data: None, qos, raw=True)
                     for key, cls, name in TOPICS}
        self.rows = {key: [] for key, _, _ in TOPICS}
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        unpack = struct.unpack_from
        while not self.done.wait(0.005):
            for key, sub in self.subs.items():
                taken = []
                while True:
                    with sub.handle:
                        item = sub.handle.take_message(sub.msg_type, True)
                    if item is None:
                        break
                    data, info = item
                    stamp = None
                    if key != 'effort':       # CDR: 4-byte header, then header.stamp
                        sec, nanosec = unpack('<iI', data, 4)
                        stamp = sec * 1_000_000_000 + nanosec
                    taken.append((stamp, info['source_timestamp']))
                with self.lock:
                    self.rows[key].extend(taken)

    def newest_stamp(self):
        """Return the stamp of the newest joint_states row taken (0: none)."""
        with self.lock:
            return self.rows['joint_states'][-1][0] if self.rows['joint_states'] else 0

    def lateness(self):
        """Return {topic: (stamps, lateness ns)} of every row taken so far, in arrival order."""
        with self.lock:
            taken = {key: list(value) for key, value in self.rows.items()}
        out = {}
        for key in ('joint_states', 'dynamics'):
            r = np.array(taken[key], dtype=np.int64).reshape(-1, 2)
            out[key] = (r[:, 0], r[:, 1] - r[:, 0])
        js = out['joint_states'][0], np.array(taken['joint_states'],
                                              dtype=np.int64).reshape(-1, 2)[:, 1]
        effort = np.array([source for _, source in taken['effort']], dtype=np.int64)
        # Each effort row is the row of the joint_states sample written just before it.
        order = np.argsort(js[1], kind='stable')
        at = np.maximum(np.searchsorted(js[1][order], effort, side='right') - 1, 0)
        stamps = js[0][order][at] if len(js[0]) else np.zeros(len(effort), dtype=np.int64)
        out['effort'] = (stamps, effort - stamps)
        return out


def stream_pid(controller_pid, timeout_s=30.0):
    """Return the pid of the controller's child (its stream process)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            children = Path(f'/proc/{controller_pid}/task/{controller_pid}/children').read_text()
        except OSError:
            children = ''
        if children.split():
            return int(children.split()[0])
        time.sleep(0.05)
    raise SystemExit('bench_freeze: the controller started no stream process')


def wait_until(predicate, timeout_s, what):
    """Wait until predicate() (polled every 5 ms); SystemExit naming what after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f'bench_freeze: {what}')
        time.sleep(0.005)


def plan(client, k, duration):
    """Plan motion k (alternately there and back); return (t_start, t_end) ns, or None."""
    start, goal = ENDS[k % 2], ENDS[(k + 1) % 2]
    future = client.call_async(build_request(start, goal, duration))
    wait_until(future.done, 60.0, 'no answer to a plan request')
    poses = future.result().plan.poses
    if not poses:
        return None
    stamp = (lambda p: p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec)
    return stamp(poses[0]), stamp(poses[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--freezes', type=int, default=100)
    p.add_argument('--freeze-at', type=float, default=0.3, help='s after the motion starts')
    p.add_argument('--freeze-for', type=float, default=0.6, help='s')
    p.add_argument('--duration', type=float, default=1.2, help='s, of each motion')
    args = p.parse_args(argv)
    defaults = default_parameters()
    limit_ns = int(defaults['max_late_periods'] * 1e9 / defaults['rate_hz'])
    controller = subprocess.Popen(
        [str(VENV_BIN / 'controller_node'), '--ros-args', '-r', f'__ns:={NS}',
         '-p', f'effort_command_topic:={NS}/effort'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    taker = rclpy.create_node('bench_freeze_rows')
    caller = rclpy.create_node('bench_freeze_client')
    executor = SingleThreadedExecutor()
    executor.add_node(caller)
    threading.Thread(target=executor.spin, daemon=True).start()
    rows = Rows(taker)
    client = caller.create_client(GetPlan, f'{NS}/primary_controller/plan_trajectory')
    late_freezes, planned, worst = 0, 0, (0, '', 0)
    try:
        pid = stream_pid(controller.pid)
        wait_until(lambda: client.service_is_ready(), 60.0, 'no plan service')
        wait_until(lambda: len(rows.rows['effort']) > 1000, 60.0, 'no stream')
        seen = {key: 0 for key, _, _ in TOPICS}
        for k in range(args.freezes):
            times = plan(client, k, args.duration)
            if times is None:          # refused (e.g. a stall of the loaded machine): again
                times = plan(client, k, args.duration)
                if times is None:
                    raise SystemExit('bench_freeze: two plans in a row refused')
            planned += 1
            t_start, t_end = times
            wait_until(lambda: time.time_ns() >= t_start + args.freeze_at * 1e9, 30.0, 'never')
            os.kill(pid, signal.SIGSTOP)
            time.sleep(args.freeze_for)
            os.kill(pid, signal.SIGCONT)
            wait_until(lambda: rows.newest_stamp() > t_end + 50_000_000, 60.0,
                       'the motion did not end')
            late_here = False
            for key, (stamps, late) in rows.lateness().items():
                new, new_stamps = late[seen[key]:], stamps[seen[key]:]
                seen[key] = len(late)
                if len(new) and new.max() > limit_ns:
                    late_here = True
                if len(new) and new.max() > worst[0]:
                    worst = (int(new.max()), key, int(new_stamps[int(np.argmax(new))]))
            late_freezes += late_here
            print(f'freeze {k + 1}/{args.freezes}: '
                  f'{"a row published late" if late_here else "no late row"}', flush=True)
    finally:
        rows.done.set()
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(timeout=20)
        except subprocess.TimeoutExpired:
            controller.kill()
        executor.shutdown()
        rclpy.try_shutdown()
    late_ms, topic, stamp = worst[0] * 1e-6, worst[1], worst[2]
    print(f'{late_freezes} of {planned} freezes ({args.freeze_for:g} s, {args.freeze_at:g} s '
          f'into a {args.duration:g} s motion) let a row out later than the skip limit '
          f'({limit_ns * 1e-6:g} ms); the worst lateness of a published row: {late_ms:.1f} ms '
          f'({topic}, stamp {stamp / 1e9:.6f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
