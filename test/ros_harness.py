# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Test helpers: an rclpy context with an executor thread, a stream listener and a plan client.

Imported by the node tests only (conftest.py has already pinned DDS to localhost and a domain).
"""
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from primary_controller.ros.messages import RawTopics, stamp_ns  # noqa: F401 (tests import it)
from primary_controller.ros.plan_client import build_request

STREAM_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
BIN = Path(sys.executable).parent
# A client's first request goes this long after it saw its service (Listener.call: the server's
# side of the response match).
FIRST_CALL_PAUSE_S = 0.5


class Harness:
    """
    One rclpy context; every node added gets an executor and a thread of its own.

    The node under test runs on a MultiThreadedExecutor (as in its main()); listeners run on
    a SingleThreadedExecutor of their own, so that the plan callback never delays them.
    """

    def __init__(self, args=None):
        """Start a context; args: a command line for it (['--ros-args', '--params-file', F])."""
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context)
        self.spinning = []

    def add(self, node, events=False):
        if events:
            executor = SingleThreadedExecutor(context=self.context)
        else:
            executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        executor.add_node(node)
        thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
        thread.start()
        self.spinning.append((node, executor, thread))
        return node

    def _spin(self, executor):
        try:
            executor.spin()
        except Exception:   # the context is shutting down; anything else is a failure to see
            if self.context.ok():
                import traceback
                traceback.print_exc()

    def close(self):
        for node, executor, _ in self.spinning:
            if hasattr(node, 'stop'):
                node.stop()
        for node, executor, thread in self.spinning:
            executor.shutdown(timeout_sec=2.0)
            thread.join(timeout=2.0)
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Listener:
    """
    Takes joint_states and dynamics raw (`messages.RawTopics`); /diagnostics and the services.

    The stream topics are taken in batches by a thread of their own, not by an executor: a
    callback per message fell behind at 2 x 1 kHz on a loaded machine (samples missing from a
    run, "stream did not reach the expected stamp").
    """

    count_made = 0

    def __init__(self, harness, ns=''):
        namespace = ns + '/primary_controller'
        Listener.count_made += 1    # one name per listener: rosout keeps one publisher per name
        self.node = rclpy.create_node(f'test_listener_{Listener.count_made}',
                                      context=harness.context)
        self.lock = threading.Lock()
        self.used_clients = set()
        self.diag = []
        self.stream = RawTopics(self.node, (('joint', JointState, namespace + '/joint_states'),
                                            ('dyn', JointTrajectory, namespace + '/dynamics')),
                                STREAM_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))
        self.plan_client = self.node.create_client(GetPlan, namespace + '/plan_trajectory')
        self.reset_client = self.node.create_client(Trigger, namespace + '/reset')
        self.ready_since = {}   # client -> time.monotonic() since when it sees its service
        self.node.create_timer(0.05, self._note_ready)
        harness.add(self.node, events=True)

    def _note_ready(self):
        """Note since when the listener's own clients see their service (dropped when not)."""
        for client in (self.plan_client, self.reset_client):
            if client.service_is_ready():
                self.ready_since.setdefault(client, time.monotonic())
            else:
                self.ready_since.pop(client, None)

    def _on_diag(self, msg):
        with self.lock:
            self.diag.extend(msg.status)

    def joint_states(self, start=0):
        return self.stream.messages('joint', start)

    def dynamics(self, start=0):
        return self.stream.messages('dyn', start)

    def count(self):
        return self.stream.count('joint')

    def wait_for_stream(self, n=20, timeout=10.0):
        """
        Wait until n more samples of both stream topics came (both readers matched).

        With the stream on Fast DDS's shared memory (PRIMARY_CONTROLLER_STREAM_TRANSPORT=shm),
        a reader that matches the stream's writer later holds that writer for ~330 ms (README
        "No reader holds it"): the stream stalls and skips; a test that planned meanwhile
        would lose samples it counts. Waiting for both readers keeps such tests meaningful
        under either transport.
        """
        deadline = time.monotonic() + timeout
        start = {key: self.stream.count(key) for key in ('joint', 'dyn')}
        while any(self.stream.count(key) < start[key] + n for key in start):
            if time.monotonic() > deadline:
                raise AssertionError('no joint_states stream' if self.stream.count('joint') <
                                     start['joint'] + n else 'no dynamics stream')
            time.sleep(0.01)

    def rejection_reasons(self):
        with self.lock:
            return [s.message for s in self.diag if s.level == DiagnosticStatus.ERROR
                    and s.name.endswith(('plan_trajectory', 'check_trajectory'))]

    def call(self, client, request, timeout=20.0):
        assert client.wait_for_service(timeout_sec=timeout), 'service not available'
        if client not in self.used_clients:
            # wait_for_service returns once the request reader is matched; rmw_fastrtps drops a
            # response whose reader has not matched within 100 ms (ros2/rmw_fastrtps#390, #467),
            # which a loaded 2-core machine can take: give the first call of a client time,
            # FIRST_CALL_PAUSE_S since it saw its service (the listener's own clients: as noted
            # by its timer, often long before this call; any other: from now).
            self.used_clients.add(client)
            since = self.ready_since.get(client, time.monotonic())
            time.sleep(max(0.0, since + FIRST_CALL_PAUSE_S - time.monotonic()))
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise AssertionError(f'no service response on {client.srv_name} '
                                     f'({self._fresh_client_answers(client, request)})')
            time.sleep(0.002)
        return future.result()

    def _fresh_client_answers(self, client, request):
        """Tell whether a new client of the same service gets an answer (what failed)."""
        fresh = self.node.create_client(client.srv_type, client.srv_name)
        try:
            if not fresh.wait_for_service(timeout_sec=5.0):
                return 'the service is gone'
            time.sleep(0.5)
            future = fresh.call_async(request)
            deadline = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            return ('a new client of it is answered' if future.done()
                    else 'a new client of it is not answered either')
        finally:
            self.node.destroy_client(fresh)

    def plan(self, start, goal, duration, **kwargs):
        return self.call(self.plan_client, build_request(start, goal, duration, **kwargs))

    def reset(self):
        return self.call(self.reset_client, Trigger.Request())

    def wait_reason(self, before, timeout=5.0):
        deadline = time.monotonic() + timeout
        while len(self.rejection_reasons()) <= before:
            if time.monotonic() > deadline:
                raise AssertionError('no rejection status on /diagnostics')
            time.sleep(0.01)
        return self.rejection_reasons()[-1]


def effort_reader(harness, ns, depth=10000):
    """Read /ns/effort_controller/commands (reliable) on harness; return (node, messages)."""
    from std_msgs.msg import Float64MultiArray
    got = []
    probe = harness.add(rclpy.create_node(f'effort_probe_{os.getpid()}_{len(harness.spinning)}',
                                          context=harness.context), events=True)
    probe.create_subscription(Float64MultiArray, f'/{ns}/effort_controller/commands',
                              got.append, QoSProfile(depth=depth,
                                                     reliability=ReliabilityPolicy.RELIABLE))
    return probe, got


def wait_for(predicate, timeout, what):
    """Wait until predicate() is true; fail with what after timeout s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def wait_past(t_ns, timeout, what):
    """Wait until the system clock (the nodes' ROS time) is past t_ns; fail with what."""
    wait_for(lambda: time.time_ns() > t_ns, timeout, what)


def accepted_t_end_ns(answer):
    """Return t_end (ns, ROS time) of the last 'accepted: ...' line plan_trajectory printed."""
    ends = re.findall(r'^accepted: .*, t_end = (\d+)\.(\d{9}) s', answer, re.M)
    assert ends, f'no accepted motion in {answer!r}'
    return int(ends[-1][0]) * 10**9 + int(ends[-1][1])


def controller_status(listener):
    """Return the KeyValues of the last controller status the listener got ({} before one)."""
    with listener.lock:
        found = [s for s in listener.diag if s.name.endswith(': controller')]
    return {kv.key: kv.value for kv in found[-1].values} if found else {}


def controller_status_count(listener):
    """Return how many controller statuses the listener got (each one: the 1 s status timer)."""
    with listener.lock:
        return sum(1 for s in listener.diag if s.name.endswith(': controller'))


def wait_next_status(listener, timeout=10.0):
    """Wait for the controller's next status on /diagnostics (after what was done before)."""
    before = controller_status_count(listener)
    wait_for(lambda: controller_status_count(listener) > before, timeout,
             'no controller status on /diagnostics')


def stream_pid(listener, timeout=20.0):
    """Return the pid of the controller's stream process, from its status."""
    wait_for(lambda: 'stream_pid' in controller_status(listener), timeout, 'no status')
    return int(controller_status(listener)['stream_pid'])


def gone(pid):
    """Return True once process pid has ended (a zombie counts as ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f'/proc/{pid}/stat') as f:   # a zombie awaiting its parent counts as gone
            return f.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except (FileNotFoundError, ProcessLookupError):   # reaped between the two looks
        return True


def start_process(executable, *args, env=None):
    """Start an installed console script of the venv (as ros2 run would) and return it."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.Popen([str(BIN / executable), *args], env=full_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def start_logged(log_dir, name, executable, *args):
    """Start an installed console script with its output in log_dir/NAME.log; (proc, log)."""
    log = open(Path(log_dir) / f'{name}.log', 'w', encoding='utf-8')
    proc = subprocess.Popen([str(BIN / executable), *args], env=dict(os.environ), stdout=log,
                            stderr=subprocess.STDOUT, text=True)
    return proc, log


def stop_logged(proc, log, timeout=20.0):
    """SIGINT, as Ctrl-C; return the exit code (None: it had to be killed)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None
    finally:
        log.close()
