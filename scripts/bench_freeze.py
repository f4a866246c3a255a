# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Freezes of the stream process in a motion: how often a row long due is still published after one.

    python scripts/bench_freeze.py --freezes 100 [--freeze-at 0.3] [--freeze-for 0.6]
        [--duration 1.2]

Starts a `controller_node` (the paper arm, effort_command_topic set, in namespace /bench_freeze
(--namespace) of the ROS_DOMAIN_ID of the environment; LOCALHOST discovery) and, per freeze,
plans a line from where the arm is to the farther of (0.5, 0.3) and (0.5, 0.5) (a plan refused
or not answered in 60 s on a loaded machine is planned again, counted), stops its stream
process with SIGSTOP freeze_at s after the motion's start, for freeze_for s, lets it go with
SIGCONT and waits for the motion's end. A subscriber of its own takes joint_states, ~/dynamics
and the effort commands raw, each with rmw's source timestamp (the writer's clock when it wrote
the row): a row's lateness is its source timestamp minus its stamp (the effort rows carry no
stamp: each is the row of the joint_states sample written just before it, in the same tick).
The stream's skip rule says no row goes out later than max_late_periods periods (0.1 s at the
defaults) after its stamp; the figure is how many freezes still let one out (written late, by the
source timestamp: the stream's decision; or received late, by rmw's receive timestamp: a
freeze inside the write, after its timestamp, shows only there), and the worst
lateness of a published row over all freezes (and its topic). Rows taken before the first
freeze or in the idle hold between motions count too. A loaded machine adds stalls of its own:
they are in the figures as they are in a real run. Effort rows whose joint_states
sample this subscriber lost are left out (counted).
"""
import argparse
import os
import signal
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

from rclpy.serialization import deserialize_message  # noqa: E402

from primary_controller.control.controller_config import (config_from_file,  # noqa: E402
                                                          default_parameters)
from primary_controller.core.planner import tip_pose  # noqa: E402
from primary_controller.recording.cdr import header_stamp_ns  # noqa: E402
from primary_controller.ros.plan_client import build_request  # noqa: E402
from primary_controller.ros.taken import take_queued  # noqa: E402

NS = '/bench_freeze'      # the controller's namespace (--namespace)


def topics(ns):
    """Return (key, class, name) of the three stream topics of the controller in ns."""
    return (('joint_states', JointState, f'{ns}/primary_controller/joint_states'),
            ('dynamics', JointTrajectory, f'{ns}/primary_controller/dynamics'),
            ('effort', Float64MultiArray, f'{ns}/effort'))


ENDS = ((0.5, 0.3), (0.5, 0.5))   # m: each line goes to the farther one from the tip
VENV_BIN = Path(sys.executable).parent
TAKE_ALL = 1_000_000            # messages taken per topic and wake-up: all that are queued


class Rows:
    """Takes the three topics raw every 5 ms on a thread: (stamp or None, source ts) per row."""

    def __init__(self, node, ns):
        qos = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
        self.subs = {key: node.create_subscription(cls, name, lambda data: None, qos, raw=True)
                     for key, cls, name in topics(ns)}
        self.rows = {key: [] for key in self.subs}
        self.newest = None           # the newest joint_states row (serialized)
        self.unpaired = 0            # effort rows whose joint_states sample is unknown
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.done.wait(0.005):
            for key, sub in self.subs.items():
                taken = []
                for data, info in take_queued(sub, TAKE_ALL, raw=True) or []:
                    stamp = None if key == 'effort' else header_stamp_ns(data)
                    taken.append((stamp, info['source_timestamp'],
                                  info['publication_sequence_number'],
                                  info['received_timestamp']))
                    if key == 'joint_states':
                        self.newest = data
                with self.lock:
                    self.rows[key].extend(taken)

    def newest_joint_state(self):
        """Return the newest joint_states row taken (serialized), None before one."""
        return self.newest

    def newest_stamp(self):
        """Return the stamp of the newest joint_states row taken (0: none)."""
        with self.lock:
            return self.rows['joint_states'][-1][0] if self.rows['joint_states'] else 0

    def lateness(self):
        """
        Return {topic: (stamps, written, received)} of every row taken so far, in arrival order.

        written: the row's source timestamp minus its stamp (ns), received: rmw's receive
        timestamp minus its stamp (a freeze inside the write, after the writer took its
        timestamp, shows only there).

        An effort row is the row of the joint_states sample written just before it (by source
        timestamp) when that one and the next joint_states row are consecutive writes (their
        publication sequence numbers): if this subscriber lost joint_states rows in between,
        its sample is unknown and it is left out (counted by `unpaired`).
        """
        with self.lock:
            taken = {key: np.array(value, dtype=np.int64).reshape(-1, 4)
                     for key, value in self.rows.items() if key != 'effort'}
            both = np.array([row[1::2] for row in self.rows['effort']],
                            dtype=np.int64).reshape(-1, 2)
        effort, received = both[:, 0], both[:, 1]
        out = {key: (r[:, 0], r[:, 1] - r[:, 0], r[:, 3] - r[:, 0]) for key, r in taken.items()}
        js = taken['joint_states'][np.argsort(taken['joint_states'][:, 1], kind='stable')]
        at = np.searchsorted(js[:, 1], effort, side='right') - 1
        # Written after the newest joint_states row taken: paired at a later call (the rows of
        # each topic are taken in turn, so the effort rows may be ahead).
        ready = at < len(js) - 1
        effort, received, at = effort[ready], received[ready], at[ready]
        known = (at >= 0) & (js[at + 1, 2] == js[np.maximum(at, 0), 2] + 1)
        stamps = np.where(known, js[np.maximum(at, 0), 0], -1)
        self.unpaired = int(np.count_nonzero(~known))
        out['effort'] = (stamps, np.where(known, effort - stamps, 0),
                         np.where(known, received - stamps, 0))
        return out


def stream_pid(controller_pid, timeout_s=120.0):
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


def plan(client, rows, model, duration):
    """
    Plan a line from where the arm is to the farther of ENDS; return (t_start, t_end) ns.

    None when refused, or not answered within 60 s (a loaded machine: the motion, if it was
    accepted after all, is over when the next plan starts from where the arm is then).
    """
    q = np.array(deserialize_message(rows.newest_joint_state(), JointState).position)
    x = tip_pose(model, q)[0]
    goal = max(ENDS, key=lambda end: np.hypot(end[0] - x[0], end[1] - x[1]))
    future = client.call_async(build_request((x[0], x[1]), goal, duration))
    deadline = time.monotonic() + 60.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.005)
    if not future.done() or not future.result().plan.poses:
        return None
    poses = future.result().plan.poses
    stamp = (lambda p: p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec)
    return stamp(poses[0]), stamp(poses[-1])


def _arguments(argv):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--freezes', type=int, default=100)
    p.add_argument('--freeze-at', type=float, default=0.3, help='s after the motion starts')
    p.add_argument('--freeze-for', type=float, default=0.6, help='s')
    p.add_argument('--duration', type=float, default=1.2, help='s, of each motion')
    p.add_argument('--namespace', default=NS, help='of the controller it starts')
    p.add_argument('--out', help='also write every row (stamp, source timestamp) to this .npz')
    return p.parse_args(argv)


class Tally:
    """What the freezes let out late: per freeze, and the worst row written and received."""

    def __init__(self, keys, limit_ns):
        self.limit_ns = limit_ns
        self.seen = {key: 0 for key in keys}
        self.late_freezes = self.planned = self.refused = 0
        self.worst = {'written': (0, '', 0), 'received': (0, '', 0)}
        self.late_by = {'written': 0, 'received': 0}

    def judge(self, rows, t_start, t_end):
        """Return what the rows taken since the last freeze say: [] when none was late."""
        said, counted = [], set()
        for key, (stamps, written, received) in rows.lateness().items():
            new, new_stamps = written[self.seen[key]:], stamps[self.seen[key]:]
            arrived = received[self.seen[key]:]
            self.seen[key] = len(written)
            for what, late in (('written', new), ('received', arrived)):
                over = np.flatnonzero(late > self.limit_ns)
                if len(over):
                    said.append(f'{key}: {len(over)} rows {what} late, the latest '
                                f'{late.max() * 1e-6:.1f} ms (stamp '
                                f'{new_stamps[int(np.argmax(late))] / 1e9:.6f} s, the motion '
                                f'{t_start / 1e9:.6f} to {t_end / 1e9:.6f} s)')
                    self.late_by[what] += 1 if what not in counted else 0
                    counted.add(what)
                if len(late) and late.max() > self.worst[what][0]:
                    self.worst[what] = (int(late.max()), key,
                                        int(new_stamps[int(np.argmax(late))]))
        self.late_freezes += bool(said)
        return said

    def report(self, args):
        print(f'{self.late_freezes} of {self.planned} freezes ({args.freeze_for:g} s, '
              f'{args.freeze_at:g} s into a {args.duration:g} s motion) let a row out later than '
              f'the skip limit ({self.limit_ns * 1e-6:g} ms): {self.late_by["written"]} written '
              f'late (source timestamp), {self.late_by["received"]} received late (receive '
              'timestamp)')
        for what in ('written', 'received'):
            late, topic, stamp = self.worst[what]
            print(f'the worst lateness of a published row, {what}: {late * 1e-6:.1f} ms '
                  f'({topic}, stamp {stamp / 1e9:.6f} s)')


def _planned(client, rows, model, args, tally):
    """Return (t_start, t_end) of the next motion, planned again while refused or late."""
    times = plan(client, rows, model, args.duration)
    while times is None:       # refused or late (a stall of the loaded machine): again
        tally.refused += 1
        if tally.refused > max(10, args.freezes // 5):
            raise SystemExit(f'bench_freeze: {tally.refused} plans refused or not answered')
        newest = rows.newest_stamp()
        wait_until(lambda: rows.newest_stamp() > newest, 120.0, 'no stream')
        times = plan(client, rows, model, args.duration)
    tally.planned += 1
    return times


def _freezes(args, controller, client, rows, model, tally):
    """Freeze the stream once per motion and say, per freeze, what came out late."""
    pid = stream_pid(controller.pid)
    wait_until(lambda: client.service_is_ready(), 120.0, 'no plan service')
    wait_until(lambda: len(rows.rows['effort']) > 1000 and rows.newest is not None, 120.0,
               'no stream')
    for k in range(args.freezes):
        t_start, t_end = _planned(client, rows, model, args, tally)
        wait_until(lambda: time.time_ns() >= t_start + args.freeze_at * 1e9, 30.0, 'never')
        os.kill(pid, signal.SIGSTOP)
        time.sleep(args.freeze_for)
        os.kill(pid, signal.SIGCONT)
        wait_until(lambda: rows.newest_stamp() > t_end + 50_000_000, 60.0,
                   'the motion did not end')
        said = tally.judge(rows, t_start, t_end)
        print(f'freeze {k + 1}/{args.freezes}: '
              f'{"late: " + "; ".join(said) if said else "no late row"}', flush=True)


def main(argv=None):
    args = _arguments(argv)
    defaults = default_parameters()
    model = config_from_file().model
    controller = subprocess.Popen(
        [str(VENV_BIN / 'controller_node'), '--ros-args', '-r', f'__ns:={args.namespace}',
         '-p', f'effort_command_topic:={args.namespace}/effort'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    taker = rclpy.create_node('bench_freeze_rows', namespace=args.namespace)
    caller = rclpy.create_node('bench_freeze_client', namespace=args.namespace)
    executor = SingleThreadedExecutor()
    executor.add_node(caller)
    threading.Thread(target=executor.spin, daemon=True).start()
    rows = Rows(taker, args.namespace)
    client = caller.create_client(GetPlan,
                                  f'{args.namespace}/primary_controller/plan_trajectory')
    tally = Tally(rows.subs, int(defaults['max_late_periods'] * 1e9 / defaults['rate_hz']))
    try:
        _freezes(args, controller, client, rows, model, tally)
    except KeyboardInterrupt:        # Ctrl-C: the figures of the freezes done
        pass
    finally:
        rows.done.set()
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(timeout=20)
        except subprocess.TimeoutExpired:
            controller.kill()
        executor.shutdown()
        rclpy.try_shutdown()
    if args.out:
        with rows.lock:
            np.savez(args.out, **{key: np.array([[-1 if v is None else v for v in row]
                                                 for row in value], dtype=np.int64)
                                  for key, value in rows.rows.items()})
    tally.report(args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
