# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A 300 s check (robustness item 3): the stream is not held up, the memory comes back.

A module of its own, so that no other node of the suite runs in this process or beside it
meanwhile: in test_robustness.py the module's in-process node and its stream process shared the
2 cores with it, and the 300 001-pose answer took 120+ s instead of ~30 s under a full run.
"""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.srv import GetPlan
from ros_harness import Harness, Listener, start_process, wait_next_status

from primary_controller.ros.plan_client import build_request

START = (0.5, 0.3)
GOAL = (0.5, 0.5)


def rss_mb(pid):
    """Return the resident memory of process pid, MB."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    raise AssertionError('no VmRSS')


@pytest.mark.slow
@pytest.mark.timeout(320)      # 240 s, and the wait for the other worker's heavy test; < 330
def test_a_300_s_check_neither_pauses_the_stream_nor_keeps_memory(cores_to_itself):
    """
    A 300 s check (300 001 samples) in a controller process.

    The stream keeps every stamp and is never held up by the request (before the stream had a
    process of its own a 300 s check stopped it for ~0.3 s, a 600 s one for 0.57 s; the bound
    here, 150 ms, catches that, not this VM's late wake-ups, which reach 50-125 ms: the longest
    pause is a `make bench` figure), and the controller's
    resident memory comes back to near what it was: the issue's target, within 50 MB, is a
    `make bench` figure (25 MB on a quiet machine, up to 60 MB under a full test run: Python's
    allocator keeps arenas that a survivor pins); the bound here, 100 MB, catches the defect
    it replaced (117 MB -> 765 MB, never returned).
    """
    proc = start_process('controller_node', '--ros-args', '-r', '__ns:=/long')
    # The stamps are taken in a process of their own: this one receives the 300 001-pose
    # response (about 20 MB), which holds up its own middleware threads, not the stream. The
    # probe is ready once past the writer's hold after its match: 'ready' used to mean
    # subscribed only, and a pause of 332 ms, the hold's length, failed a fresh-clone run once
    # (taken for a late match; where the pause fell was not printed then, it is now).
    probe = subprocess.Popen([sys.executable, str(Path(__file__).with_name('stamp_probe.py')),
                              '/long/primary_controller/joint_states'], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    harness = Harness()
    try:
        assert probe.stdout.readline().strip() == 'ready', 'the probe received no stream'
        listener = Listener(harness, ns='/long')
        listener.wait_for_stream(timeout=20.0)
        client = listener.node.create_client(GetPlan, '/long/primary_controller/check_trajectory')
        assert client.wait_for_service(timeout_sec=20.0)
        # Warm: one short check, then the idle size.
        listener.call(client, build_request(START, GOAL, 1.15))
        wait_next_status(listener)    # the status after the answer hands memory back
        idle = rss_mb(proc.pid)
        begin = time.time_ns()
        response = listener.call(client, build_request(START, GOAL, 300.0), timeout=120.0)
        assert len(response.plan.poses) == 300_001
        # Memory is handed back at the status after the answer (1 s timer): wait up to 5 s.
        deadline = time.monotonic() + 5.0
        after = rss_mb(proc.pid)
        while after - idle > 50.0 and time.monotonic() < deadline:
            time.sleep(0.25)
            after = rss_mb(proc.pid)
        out, _ = probe.communicate('\n', timeout=30)
        stamps = np.sort(np.array(json.loads(out), dtype=np.int64))
        during = stamps[stamps >= begin]
        assert len(during) > 1000, len(during)
        gaps = np.diff(during)
        pause_ms = (gaps.max() - 1e6) * 1e-6
        where = (f'{(during[int(np.argmax(gaps))] - begin) * 1e-9:.3f} s into the check, '
                 f'{len(during)} stamps, the first {(begin - stamps[0]) * 1e-9:.3f} s before it')
    finally:
        probe.kill()
        harness.close()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)
    assert pause_ms <= 150.0, f'the stream paused {pause_ms:.2f} ms during the check ({where})'
    assert after - idle <= 100.0, f'resident memory {idle:.0f} MB -> {after:.0f} MB'
