# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench processes: the nodes each part starts and stops, its rclpy client, its two listeners.

Measures nothing itself: `Client` times the service calls it makes (call to response) and keeps
the controller's last StreamStatus from /diagnostics; `Listeners` runs bench_listener.py twice
(normal scheduling and under chrt -f 60), each writing the receive and source timestamps of the
stream's samples that bench_figures reads.
"""
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from primary_controller.review.demo_run import interrupt

from bench_figures import stream_figures

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BIN = Path(sys.executable).parent
CONTROLLER_ARGS = []     # --controller-arg NAME:=VALUE adds -p NAME:=VALUE
FIFO_PRIORITY = [60]   # the second listener's (a real-time consumer); --fifo-priority, 0: none


def start(args, log):
    """Start a process with its output (stdout and stderr) in the open file log."""
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ))


def stop(proc, timeout=20.0):
    """Stop a process with SIGINT (demo_run.interrupt) and return its exit code."""
    return interrupt(proc, timeout)[0]


def start_recorder(rec_dir, log):
    """Start recorder_node writing one continuous file under rec_dir."""
    return start([str(BIN / 'recorder_node'), '--ros-args', '-p', f'output_dir:={rec_dir}',
                  '-p', 'split:=continuous'], open(log, 'w'))


class Client:
    """A bench-side rclpy node: plan calls, diagnostics, graph waits."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.srv import GetPlan
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node('bench_client')
        self.plan = self.node.create_client(GetPlan, '/primary_controller/plan_trajectory')
        self.check = self.node.create_client(GetPlan, '/primary_controller/check_trajectory')
        self.status = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('controller'):
                self.status = {kv.key: kv.value for kv in s.values}

    def spin_for(self, seconds):
        """Spin the node for seconds."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            left = max(0.0, deadline - time.monotonic())
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, left))

    def call(self, client, request, timeout=30.0):
        """Return (response, s from call to response) of one service call."""
        t0 = time.perf_counter()
        future = client.call_async(request)
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        dt = time.perf_counter() - t0
        if not future.done():
            raise RuntimeError('no response')
        return future.result(), dt

    def wait_service(self, client, timeout=30.0):
        """Wait for a service client's server."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'service {client.srv_name} not available')

    def wait_subscribers(self, topic, n, timeout=30.0):
        """Wait for n subscribers (n: an int, or a callable asked again at every look)."""
        deadline = time.monotonic() + timeout
        while self.node.count_subscribers(topic) < (need := n() if callable(n) else n):
            if time.monotonic() > deadline:
                raise RuntimeError(f'{topic}: fewer than {need} subscribers')
            self.spin_for(0.1)

    def close(self):
        """Destroy the node and shut rclpy down."""
        self.node.destroy_node()
        self.rclpy.try_shutdown()


class Listeners:
    """
    The bench's two listeners of the stream: one at normal scheduling, one under chrt -f 60.

    The second runs as a ros2_control consumer does (controller_manager at a SCHED_FIFO
    priority). When chrt fails (not installed, or SCHED_FIFO refused) the reason is kept in
    `fifo_error` and the run goes on with the normal listener only.
    """

    def __init__(self, npz, log):
        listener = [sys.executable, str(HERE / 'bench_listener.py'), '--out']
        self.npz, self.fifo_npz = npz, npz.with_name(npz.stem + '_fifo.npz')
        self.fifo_log = log.with_name(log.stem + '_fifo.log')
        self.fifo_npz.unlink(missing_ok=True)
        self.normal = start(listener + [str(npz)], open(log, 'w'))
        self.fifo, self.fifo_error = None, ''
        self.priority = FIFO_PRIORITY[0]
        if not self.priority:
            self.fifo_error = 'not asked for (--fifo-priority 0)'
            return
        try:
            self.fifo = start(['chrt', '-f', str(self.priority)] + listener
                              + [str(self.fifo_npz)], open(self.fifo_log, 'w'))
        except OSError as exc:
            self.fifo_error = f'chrt -f {self.priority} did not start: {exc}'

    def _fifo_ended(self):
        tail = self.fifo_log.read_text(errors='replace').strip().splitlines()[-1:]
        self.fifo_error = (f'chrt -f {self.priority} listener exited with '
                           f'{self.fifo.returncode}{": " + tail[0] if tail else ""}')
        self.fifo = None

    def count(self):
        """Return how many subscriptions the listeners make (1 once the chrt one has ended)."""
        if self.fifo is not None and self.fifo.poll() is not None:
            self._fifo_ended()
        return 1 + (self.fifo is not None)

    def stop(self):
        """Stop both listeners: each writes its file."""
        stop(self.normal)
        if self.fifo is not None:
            stop(self.fifo)
            if not self.fifo_npz.exists():
                self._fifo_ended()

    def fifo_figures(self, rate, t_from, t_to, grid=True):
        """Return the chrt listener's scheduling and its figures in a window, or why none."""
        if not self.fifo_npz.exists():
            return {'priority': self.priority, 'scheduling': None,
                    'error': self.fifo_error or 'no file'}
        return {'priority': self.priority, 'scheduling': str(np.load(self.fifo_npz)['scheduling']),
                'window': stream_figures(self.fifo_npz, rate, t_from, t_to, grid)}

    def pids(self):
        """Return the process ids of the listeners that run."""
        return [self.normal.pid] + ([self.fifo.pid] if self.fifo is not None else [])

    def files(self):
        """Return the files the listeners wrote."""
        return [f for f in (self.npz, self.fifo_npz) if f.exists()]

    def steal_file(self):
        """Return the file with the steal timeline: the chrt listener's (woken on time) if any."""
        return self.fifo_npz if self.fifo_npz.exists() else self.npz
