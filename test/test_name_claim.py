# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
One controller per name in a ROS domain: this host's lock file, and the ROS graph beyond it.

Two real controller_node processes of the same name: the second one started with a temporary
directory of its own (so that it cannot see the first one's lock file, as on another machine)
finds the first in the ROS graph and ends with one line and exit 2; the first is unharmed.
`check_graph` itself on a fake graph: the bounded wait, one look with no wait, the message.
"""
import os
import signal
import subprocess
import sys

import pytest
from ros_harness import Harness, Listener, start_process

from primary_controller.ros import name_claim

START, GOAL = (0.5, 0.3), (0.5, 0.5)


def test_a_second_controller_of_the_same_name_beyond_the_lock_file_is_refused_by_the_graph(
        tmp_path):
    harness = Harness()
    first = start_process('controller_node', '--ros-args', '-r', '__ns:=/graphname')
    second = None
    try:
        listener = Listener(harness, ns='/graphname')
        listener.wait_for_stream(timeout=30.0)
        # Another TMPDIR: another lock file, as a controller on another machine would have.
        second = start_process('controller_node', '--ros-args', '-r', '__ns:=/graphname', '-p',
                               'name_check_wait_s:=30.0', env={'TMPDIR': str(tmp_path)})
        out, err = second.communicate(timeout=30)
        assert second.returncode == 2, err + out
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, err
        assert ('a node named /graphname/primary_controller already runs in ROS_DOMAIN_ID '
                f'{os.environ["ROS_DOMAIN_ID"]} (found in the ROS graph: on another machine, '
                'or a process with another TMPDIR): stop it, or start this one with another '
                'name (-r __node:=NAME) or namespace (-r __ns:=/NS)') in lines[0], err
        assert len(listener.plan(START, GOAL, 0.3).plan.poses) == 301      # unharmed
    finally:
        harness.close()
        if second is not None and second.poll() is None:    # it started: the defect
            second.kill()
            second.wait()
        first.send_signal(signal.SIGINT)
        out, err = first.communicate(timeout=30)
    assert first.returncode == 0, err


class FakeGraph:
    """A node whose graph lists its own name once, then `later` polls later twice."""

    def __init__(self, later=None):
        self.later, self.polls = later, 0

    def get_fully_qualified_name(self):
        return '/ns/primary_controller'

    def get_node_names_and_namespaces(self):
        self.polls += 1
        twice = self.later is not None and self.polls > self.later
        return [('primary_controller', '/ns')] * (2 if twice else 1) + [('other', '/ns')]


class Clock:
    def __init__(self):
        self.t = 0.0

    def monotonic(self):
        return self.t

    def sleep(self, seconds):
        self.t += seconds


def test_the_graph_is_looked_at_until_the_wait_ends_or_the_name_is_found():
    clock = Clock()
    alone = FakeGraph()
    name_claim.check_graph(alone, 1.0, monotonic=clock.monotonic, sleep=clock.sleep)
    assert clock.t >= 1.0 and alone.polls == pytest.approx(1.0 / name_claim.GRAPH_POLL_S, abs=2)
    clock.t = 0.0
    once = FakeGraph()
    name_claim.check_graph(once, 0.0, monotonic=clock.monotonic, sleep=clock.sleep)
    assert once.polls == 1 and clock.t == 0.0          # name_check_wait_s 0: one look
    stopped = FakeGraph()
    stopped.context = type('Context', (), {'ok': lambda self: False})()   # Ctrl-C came
    clock.t = 0.0
    name_claim.check_graph(stopped, 30.0, monotonic=clock.monotonic, sleep=clock.sleep)
    assert stopped.polls == 1 and clock.t == 0.0
    found = FakeGraph(later=10)
    with pytest.raises(name_claim.NameTaken, match='found in the ROS graph') as info:
        name_claim.check_graph(found, 30.0, domain_id=7, monotonic=clock.monotonic,
                               sleep=clock.sleep)
    assert found.polls == 11 and str(info.value).startswith(
        'a node named /ns/primary_controller already runs in ROS_DOMAIN_ID 7 (')


def test_a_duplicate_after_a_dead_holder_of_this_hosts_lock_says_the_lease():
    dead = subprocess.Popen([sys.executable, '-c', 'pass'])   # a process that has ended
    dead.wait(timeout=60)
    clock = Clock()
    with pytest.raises(name_claim.NameTaken) as info:
        name_claim.check_graph(FakeGraph(later=0), 1.0, dead.pid, monotonic=clock.monotonic,
                               sleep=clock.sleep)
    assert (f'pid {dead.pid}, the last one of this name here, has ended: if it died (SIGKILL, '
            'a crash), DDS forgets it when its lease ends (about 20 s): try again then') \
        in str(info.value)


def test_the_lock_file_refuses_a_second_claim_on_this_host_with_the_holders_pid(tmp_path,
                                                                                monkeypatch):
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    monkeypatch.setattr(name_claim.tempfile, 'tempdir', None)
    first = name_claim.claim('/lock/primary_controller', domain_id=3)
    try:
        with pytest.raises(name_claim.NameTaken, match=f'ROS_DOMAIN_ID 3 \\(pid {os.getpid()}'):
            name_claim.claim('/lock/primary_controller', domain_id=3)
    finally:
        first.close()
    again = name_claim.claim('/lock/primary_controller', domain_id=3)
    assert again.previous_holder == os.getpid()
    again.close()


def test_a_refusal_on_this_host_names_the_holder_and_its_lifecycle_state(tmp_path, monkeypatch):
    """The lock file holds 'pid state' (`note_state`); a holder that wrote no state: pid only."""
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    lock = name_claim.claim('/ns/primary_controller', domain_id=3)
    try:
        with pytest.raises(name_claim.NameTaken, match=rf'\(pid {os.getpid()}\): stop it'):
            name_claim.claim('/ns/primary_controller', domain_id=3)
        name_claim.note_state(lock, 'inactive')
        with pytest.raises(name_claim.NameTaken) as info:
            name_claim.claim('/ns/primary_controller', domain_id=3)
        assert (f'already runs in ROS_DOMAIN_ID 3 (pid {os.getpid()}, lifecycle state '
                'inactive): stop it') in str(info.value)
    finally:
        lock.close()
    again = name_claim.claim('/ns/primary_controller', domain_id=3)
    assert again.previous_holder == os.getpid()
    again.close()
