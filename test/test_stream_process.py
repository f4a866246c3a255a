# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stream process: its name in the graph, death on either side, SIGINT, refused real time.

Most tests run the installed `controller_node` as a subprocess in a namespace of its own and
watch it over DDS (the stream process is its child). The queued motions and the last effort
command are driven through a `StreamLink` of the test's own (or of a controller-like parent
process, this file run as a script), as the controller drives it.
"""
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import (BIN, controller_status, gone, Harness, Listener, RawTopics, stamp_ns,
                         start_process, stream_pid, wait_for)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from primary_controller.control.stream_protocol import Held

# What the watchdog says of a loaded machine (a stall: no tick for 50 ms, a skip), not of the
# behaviour under test.
WATCHDOG = ('stream stalled for ', 'stream recovered after a stall', 'samples after a stall of')


def lines_at(level, text):
    """Return the log lines at level ('ERROR', 'WARN') of text, but the watchdog's."""
    return [line for line in text.splitlines()
            if level in line and not any(w in line for w in WATCHDOG)]


def run_controller(ns, *ros_args, prefix=()):
    args = ['--ros-args', '-r', f'__ns:=/{ns}', *ros_args]
    if not prefix:
        return start_process('controller_node', *args)
    return subprocess.Popen([*prefix, str(BIN / 'controller_node'), *args],
                            env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_graph_names_and_remapped_topics(harness):
    """The stream node is <controller>_stream in its namespace and keeps the remappings."""
    proc = run_controller('names', '-r', '__node:=arm', '-r', '~/joint_states:=/names/js')
    try:
        listener = Listener(harness, ns='/names')
        node = listener.node
        # The two processes are two DDS participants, discovered each in its own time (a CI
        # run saw arm_stream before arm): wait for every fact, never assert one after another.
        for name in ('arm_stream', 'arm'):
            wait_for(lambda: (name, '/names') in node.get_node_names_and_namespaces(), 20.0,
                     f'no /names/{name} node')
        for topic in ('/names/js', '/names/arm/dynamics', '/names/arm/robot_description'):
            wait_for(lambda: node.get_publishers_info_by_topic(topic), 10.0, f'no {topic}')
        (info,) = node.get_publishers_info_by_topic('/names/js')
        assert (info.node_name, info.node_namespace) == ('arm_stream', '/names')
        (dyn,) = node.get_publishers_info_by_topic('/names/arm/dynamics')
        assert dyn.node_name == 'arm_stream'
        # The controller's own endpoints are known by now (its ~/robot_description is): had it
        # a ~/joint_states publisher, it would be in the graph too.
        assert not node.get_publishers_info_by_topic('/names/arm/joint_states')
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_to_the_controller_stops_both_processes(harness, signum):
    ns = f'stop{signum}'
    proc = run_controller(ns)
    listener = Listener(harness, ns=f'/{ns}')
    listener.wait_for_stream(timeout=20.0)
    pid = stream_pid(listener)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    wait_for(lambda: gone(pid), 5.0, 'the stream process outlived the controller')
    assert 'Traceback' not in err + out and not lines_at('ERROR', err + out), err + out


def test_killed_stream_process_is_reported_and_the_controller_exits_1(harness):
    proc = run_controller('killstream')
    listener = Listener(harness, ns='/killstream')
    listener.wait_for_stream(timeout=20.0)
    pid = stream_pid(listener)
    os.kill(pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 1, err
    errors = lines_at('ERROR', err + out)
    assert len(errors) == 1 and f'pid {pid}) was killed by SIGKILL' in errors[0], errors
    wait_for(lambda: any(s.level == DiagnosticStatus.ERROR and s.name.endswith(': stream')
                         for s in listener.diag), 5.0, 'no ERROR status on /diagnostics')
    assert 'Traceback' not in err + out
    # A status timer that published once the context was down left 'The following exception
    # was never retrieved: Failed to publish: publisher's context is invalid'.
    assert 'never retrieved' not in err + out and 'context is invalid' not in err + out, err


def test_killed_controller_takes_the_stream_process_with_it(harness):
    proc = run_controller('killcontroller')
    listener = Listener(harness, ns='/killcontroller')
    listener.wait_for_stream(timeout=20.0)
    pid = stream_pid(listener)
    proc.kill()
    proc.communicate(timeout=10)
    wait_for(lambda: gone(pid), 5.0, 'the stream process outlived a killed controller')
    count = listener.count()
    time.sleep(0.3)
    assert listener.count() == count


def test_refused_real_time_is_one_warning_and_the_stream_runs(harness):
    """
    Without CAP_SYS_NICE / CAP_IPC_LOCK and with rtprio 0, SCHED_FIFO and mlockall are refused.

    One WARN line says so and what to configure; the stream still ticks at the rate.
    """
    prefix = ['setpriv', '--inh-caps', '-sys_nice,-ipc_lock', '--bounding-set',
              '-sys_nice,-ipc_lock', 'prlimit', '--rtprio=0', '--memlock=65536']
    proc = run_controller('nort', prefix=prefix)
    try:
        listener = Listener(harness, ns='/nort')
        listener.wait_for_stream(timeout=20.0)
        start = listener.count()
        time.sleep(1.0)
        # On the grid for the second (a loaded machine may delay, even skip, samples of a
        # stream on normal scheduling: the stamps, not the count).
        stamps = [stamp_ns(m.header.stamp) for m in listener.joint_states(start)]
        assert 0.8e9 <= stamps[-1] - stamps[0] <= 1.2e9, (stamps[0], stamps[-1])
        wait_for(lambda: 'stream_scheduling' in controller_status(listener), 5.0, 'no status')
        assert controller_status(listener)['stream_scheduling'] == 'normal scheduling'
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    warnings = lines_at('WARN', err + out)
    assert len(warnings) == 1, warnings
    assert 'SCHED_FIFO priority 50 refused (Operation not permitted)' in warnings[0]
    assert 'memory not locked' in warnings[0] and 'limits.conf' in warnings[0]


def test_real_time_when_permitted():
    """On this machine (root) SCHED_FIFO is granted: the stream thread runs at priority 50."""
    proc = run_controller('rt')
    try:
        deadline = time.monotonic() + 20.0
        pid = None
        while pid is None and time.monotonic() < deadline:
            children = subprocess.run(['pgrep', '-P', str(proc.pid)], capture_output=True,
                                      text=True).stdout.split()
            pid = int(children[0]) if children else None
            time.sleep(0.1)
        assert pid is not None
        wait_for(lambda: os.sched_getscheduler(pid) == os.SCHED_FIFO, 20.0, 'not SCHED_FIFO')
        assert os.sched_getparam(pid).sched_priority == 50
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)


# ------------------------------------------------------------ a StreamLink of the test's own
PERIOD_NS = 1_000_000
Q0 = [0.0, math.pi / 2]
LINK_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def gravity_model():
    """Return the paper arm with gravity along -y (its plane): G(q) is not 0, nor Q mid-motion."""
    from chains import paper_model
    return paper_model().with_extras(gravity=np.array([0.0, -9.81, 0.0]))


def line(model, q_from, goal, duration):
    """Return the plan of a line from where q_from puts the tip to goal (x, y), at 1 kHz."""
    from primary_controller.core.planner import PlannerSettings, plan_line, tip_pose
    start = tip_pose(model, q_from)[0]
    return plan_line(model, np.array(q_from, dtype=float), start,
                     np.array([goal[0], goal[1], start[2]]), duration, PlannerSettings())


def start_link(ns, stop_command='hold', on_event=None):
    """Start a stream process as the controller does; return (link, its StreamRows)."""
    from primary_controller.control.stream_link import StreamLink
    from primary_controller.control.stream_protocol import StreamConfig
    from primary_controller.ros.stream_rows import StreamRows
    rows = StreamRows(gravity_model(), PERIOD_NS, [0, 1])
    config = StreamConfig(
        node_name='link_stream', namespace=f'/{ns}',
        topics=((f'/{ns}/joint_states', 'sensor_msgs/msg/JointState', 1000),
                (f'/{ns}/dynamics', 'trajectory_msgs/msg/JointTrajectory', 1000),
                (f'/{ns}/effort', 'std_msgs/msg/Float64MultiArray', 1000)),
        period_ns=PERIOD_NS, row_sizes=rows.row_sizes(), stamp_offsets=rows.stamp_offsets(),
        hold=rows.hold_rows(Q0), q=Q0, max_late_periods=100, spin_margin_ns=200_000,
        max_queued_motions=16, stop_command=stop_command, stop_row=rows.stop_row(stop_command))
    return StreamLink(config, lambda reason: None, on_event), rows


def offer(link, rows, plan, requested_start):
    """Hand a plan over as the controller does; return (t_start, command id)."""
    rel = rows.offsets_ns(len(plan.t))
    return link.offer(rows.plan_rows(plan, rel), requested_start, 0, rows.hold_rows(plan.q[-1]),
                      plan.q[-1])


def plan_maps(pid):
    """Return how many mappings of plan rows (memfd) the stream process pid holds."""
    with open(f'/proc/{pid}/maps') as f:
        return sum('memfd:primary_controller_plan' in line for line in f)


@pytest.fixture
def stream_topics(request):
    """Return a function ns -> RawTopics of ns's joint_states and effort (a context of its own)."""
    harness = Harness()
    made = []

    def listen(ns):
        import rclpy
        node = rclpy.create_node(f'link_listener_{len(made)}', context=harness.context)
        made.append(node)
        harness.add(node, events=True)
        return RawTopics(node, (('joint', JointState, f'/{ns}/joint_states'),
                                ('effort', Float64MultiArray, f'/{ns}/effort')), LINK_QOS)
    yield listen
    harness.close()


def settled(topics, key):
    """Wait until no message of key came for 0.3 s (the stream is over); return the count."""
    count = -1
    while count != topics.count(key):
        count = topics.count(key)
        time.sleep(0.3)
    return count


def test_two_queued_plans_run_back_to_back_through_the_stream_process(stream_topics):
    """
    A, and B queued at A's end stamp, handed to a real stream process at once.

    The joint states run on one grid from A's start to B's end, each stamp once: A's samples
    but its last, then B's (its first at A's end stamp). The status says B's end and two
    motions; the plans' shared memory is unmapped as each ends; the hold reported is B's, not
    A's (never held).
    """
    events = []
    model = gravity_model()
    a = line(model, Q0, (0.5, 0.4), 0.5)
    b = line(model, a.q[-1], (0.5, 0.5), 1.5)
    topics = stream_topics('queued')
    link, rows = start_link('queued', on_event=events.append)
    try:
        wait_for(lambda: topics.count('joint') > 20, 20.0, 'no joint_states')
        t_a, id_a = offer(link, rows, a, time.time_ns() + 500_000_000)
        end_a = t_a + (len(a.t) - 1) * PERIOD_NS
        t_b, id_b = offer(link, rows, b, end_a)
        end_b = t_b + (len(b.t) - 1) * PERIOD_NS
        assert t_b == end_a
        assert (link.status.active_end_ns(), link.status.queued_motions()) == (end_b, 2)
        wait_for(lambda: plan_maps(link.pid) == 8, 5.0, 'not 2 x 4 plan mappings')
        wait_for(lambda: plan_maps(link.pid) == 4, 10.0, "A's rows were not unmapped")
        wait_for(lambda: plan_maps(link.pid) == 0, 10.0, "B's rows were not unmapped")
        wait_for(lambda: link.status.active_end_ns() == 0, 5.0, 'still busy')
        assert link.status.queued_motions() == 0
    finally:
        link.stop()
    run = [m for m in topics.messages('joint') if t_a <= stamp_ns(m.header.stamp) <= end_b]
    stamps = np.array([stamp_ns(m.header.stamp) for m in run])
    np.testing.assert_array_equal(stamps, t_a + PERIOD_NS * np.arange(len(a.t) + len(b.t) - 1))
    expected = np.concatenate([a.q[:-1], b.q])
    np.testing.assert_array_equal(np.array([m.position for m in run]), expected)
    held = [(e.generation, e.stamp_ns) for e in events if isinstance(e, Held)]
    assert (id_b, end_b + PERIOD_NS) in held and id_a not in [g for g, _ in held], held


def _parent(ns, stop_command):
    """
    Run the controller-like parent (this file as a script): a link, a plan on demand, a wait.

    Prints the stream's pid, then, for a line on stdin (the listener hears the stream), offers
    the plan and prints its t_start; SIGINT stops the link (as the controller's Ctrl-C does: the
    'stop' command); a SIGKILL leaves the stream process to notice.
    """
    stopping = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    link, rows = start_link(ns, stop_command)
    print(json.dumps({'pid': link.pid}), flush=True)
    sys.stdin.readline()
    t_start, _ = offer(link, rows, parent_plan(), time.time_ns() + 200_000_000)
    print(json.dumps({'t_start': t_start}), flush=True)
    stopping.wait()
    link.stop()


def parent_plan():
    """Return the parent's plan: 3 s from Q0's tip to (0.5, 0.5), in gravity."""
    return line(gravity_model(), Q0, (0.5, 0.5), 3.0)


@pytest.mark.parametrize('stop_command, signum', [
    ('hold', signal.SIGINT), ('hold', signal.SIGKILL), ('zero', signal.SIGINT),
    ('nan', signal.SIGKILL), ('none', signal.SIGINT)])
def test_the_stream_ends_with_one_last_effort_command(stream_topics, stop_command, signum):
    """
    Mid-motion, the controller-like parent is interrupted (it sends stop) or killed.

    The effort topic gets exactly one message more than the last published sample's command
    (Q of that sample): 'hold' its G row as sent with the plan (bytes equal; G differs from Q
    mid-motion), 'zero' zeros, 'nan' NaN, 'none' none. No joint_states sample after it.
    """
    from primary_controller.ros.stream_rows import StreamRows
    ns = f'last_{stop_command}_{signum}'
    topics = stream_topics(ns)
    parent = subprocess.Popen([sys.executable, __file__, ns, stop_command], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        pid = json.loads(parent.stdout.readline())['pid']
        wait_for(lambda: topics.count('joint') > 20, 20.0, 'no joint_states')
        parent.stdin.write('offer\n')
        parent.stdin.flush()
        t_start = json.loads(parent.stdout.readline())['t_start']
        wait_for(lambda: (last := topics.last('joint')) is not None
                 and stamp_ns(last.header.stamp) > t_start + 500_000_000, 20.0, 'no motion')
        parent.send_signal(signum)
        parent.wait(timeout=20)
        wait_for(lambda: gone(pid), 10.0, 'the stream process outlived its parent')
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
    settled(topics, 'effort')
    last_state = topics.last('joint')
    k = (stamp_ns(last_state.header.stamp) - t_start) // PERIOD_NS
    plan = parent_plan()
    assert 0 < k < len(plan.t) - 1                                  # mid-motion
    np.testing.assert_array_equal(last_state.position, plan.q[k])
    efforts = topics.messages('effort', topics.count('effort') - 2)
    rows = StreamRows(gravity_model(), PERIOD_NS, [0, 1])
    g_rows = rows.plan_rows(plan, rows.offsets_ns(len(plan.t)), shared=False)[3]
    if stop_command == 'none':
        assert _plan_sample(efforts[-1].data, plan, k) is not None
        return
    # The message before the last command is the last sample's command, Q[k] (or, when this
    # reader lost effort samples under load, as one fresh-clone run's did after sample 2, an
    # earlier sample's Q: still a plan command, never a second last command).
    assert _plan_sample(efforts[0].data, plan, k) is not None
    with topics.lock:
        last_bytes = bytes(topics.raw['effort'][-1])
    last = np.array(efforts[-1].data)
    if stop_command == 'hold':
        assert last_bytes == g_rows[k].tobytes()
        np.testing.assert_array_equal(last, plan.terms.gravity[k])
        assert not np.allclose(last, plan.terms.Q[k], atol=1e-3)
    elif stop_command == 'zero':
        np.testing.assert_array_equal(last, [0.0, 0.0])
    else:
        assert np.all(np.isnan(last))


def _plan_sample(data, plan, k):
    """Return j <= k whose Q row data is (k itself first), or None."""
    rows = np.asarray(plan.terms.Q[:k + 1])
    if np.array_equal(data, rows[k]):
        return k
    found = np.flatnonzero(np.all(rows == np.asarray(data), axis=1))
    return int(found[-1]) if len(found) else None


if __name__ == '__main__':
    _parent(*sys.argv[1:])
