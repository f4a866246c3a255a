# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""/dev/shm hygiene (ros.fastdds_shm): only the Fast DDS files nobody maps, not just made."""
import mmap
import os
import time

from primary_controller.ros.fastdds_shm import (mapped_shm_names, MIN_AGE_S, SHM,
                                                stale_fastdds_segments)


def _touch(path, age_s):
    path.write_bytes(b'\0' * 4096)
    old = time.time() - age_s
    os.utime(path, (old, old))


def test_stale_files_are_the_unmapped_old_ones(tmp_path):
    for name in ('fastrtps_0a1b', 'fastrtps_0a1b_el', 'fastrtps_port7411',
                 'sem.fastrtps_port7411_mutex', 'fastrtps_port7413', 'other_file'):
        _touch(tmp_path / name, 2 * MIN_AGE_S)
    _touch(tmp_path / 'fastrtps_new', 1.0)
    stale = stale_fastdds_segments(tmp_path, in_use={'fastrtps_port7413'})
    assert sorted(p.name for p in stale) == ['fastrtps_0a1b', 'fastrtps_0a1b_el',
                                             'fastrtps_port7411', 'sem.fastrtps_port7411_mutex']
    # A port whose semaphore is mapped is in use: neither is stale.
    stale = stale_fastdds_segments(tmp_path, in_use={'sem.fastrtps_port7411_mutex'})
    assert 'fastrtps_port7411' not in [p.name for p in stale]


def test_a_segment_mapped_by_a_live_process_is_kept():
    path = SHM / f'fastrtps_pc_test_{os.getpid()}'
    _touch(path, 2 * MIN_AGE_S)
    try:
        with open(path, 'r+b') as f, mmap.mmap(f.fileno(), 4096) as mapped:
            assert mapped[0] == 0
            assert path.name in mapped_shm_names()
            assert path not in stale_fastdds_segments()
        assert path in stale_fastdds_segments()     # unmapped and old: stale
    finally:
        path.unlink()
