# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Fast DDS shared memory that no process uses any more, removed (as `fastdds shm clean` does).

A DDS process that is killed (SIGKILL, a crash) leaves its segments in /dev/shm: its
participant's `fastrtps_<id>` (0.5 MB each) and, worse, its port `fastrtps_portN` with the
port's semaphore. A later participant of the same domain that gets the same port number can
then lose what is sent to it: seen here as `make sim` and the robustness tests failing on a
domain used before by test runs with kills, and passing once the stale port files were gone.
The `fastdds` command-line tool is not in the PyPI wheels, so the test sessions and the demos
(`review.demo_run`, `review.sim_demo`) do its job before they start DDS: a file is stale when no
process maps it (/proc/*/maps) and it is older than MIN_AGE_S (a segment is mapped the moment
it is created; the age guards another process's start-up). No rclpy here.
"""
import glob
import os
import time
from pathlib import Path

SHM = Path('/dev/shm')
MIN_AGE_S = 5.0


def mapped_shm_names():
    """Return the names of the /dev/shm files that some process maps (from /proc/*/maps)."""
    names = set()
    for maps in glob.glob('/proc/[0-9]*/maps'):
        try:
            with open(maps, encoding='utf-8', errors='replace') as f:
                text = f.read()
        except OSError:     # the process ended, or it is not ours to read
            continue
        for line in text.splitlines():
            i = line.find('/dev/shm/')
            if i >= 0:
                names.add(line[i + len('/dev/shm/'):].replace(' (deleted)', '').strip())
    return names


def stale_fastdds_segments(shm=SHM, now=None, in_use=None):
    """Return the Fast DDS files of shm that no process maps and are older than MIN_AGE_S."""
    now = time.time() if now is None else now
    in_use = mapped_shm_names() if in_use is None else in_use
    stale = []
    for path in sorted(shm.glob('fastrtps_*')) + sorted(shm.glob('sem.fastrtps_*')):
        name = path.name
        segment = name[:-len('_el')] if name.endswith('_el') else name
        if segment.startswith('sem.'):
            segment = segment[len('sem.'):].removesuffix('_mutex')
        if name in in_use or segment in in_use or f'sem.{segment}_mutex' in in_use:
            continue
        try:
            if now - path.stat().st_mtime < MIN_AGE_S:
                continue
        except FileNotFoundError:
            continue
        stale.append(path)
    return stale


def remove_stale_fastdds_segments(shm=SHM):
    """Remove the stale Fast DDS files of shm (see the module docstring); return how many."""
    removed = 0
    for path in stale_fastdds_segments(shm):
        try:
            os.unlink(path)
            removed += 1
        except OSError:
            pass
    return removed
