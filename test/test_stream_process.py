"""
The stream process: its name in the graph, death on either side, SIGINT, refused real time.

Each test runs the installed `controller_node` as a subprocess in a namespace of its own and
watches it over DDS (the stream process is its child).
"""
import os
import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from ros_harness import (BIN, controller_status, gone, Harness, Listener, stamp_ns,
                         start_process, stream_pid, wait_for)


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


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def test_graph_names_and_remapped_topics(harness):
    """The stream node is <controller>_stream in its namespace and keeps the remappings."""
    proc = run_controller('names', '-r', '__node:=arm', '-r', 'joint_states:=/names/js')
    try:
        listener = Listener(harness, ns='/names')
        node = listener.node
        wait_for(lambda: ('arm_stream', '/names') in node.get_node_names_and_namespaces(), 20.0,
                 'no /names/arm_stream node')
        assert ('arm', '/names') in node.get_node_names_and_namespaces()
        wait_for(lambda: node.get_publishers_info_by_topic('/names/js'), 10.0, 'no /names/js')
        (info,) = node.get_publishers_info_by_topic('/names/js')
        assert (info.node_name, info.node_namespace) == ('arm_stream', '/names')
        (dyn,) = node.get_publishers_info_by_topic('/names/arm/dynamics')
        assert dyn.node_name == 'arm_stream'
        assert not node.get_publishers_info_by_topic('/names/joint_states')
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
