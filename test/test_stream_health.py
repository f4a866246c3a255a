# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The watchdog's rules on a fake clock (`control/stream_health.py`) and the name claim."""
import threading

import numpy as np
import pytest

from primary_controller.ros import name_claim
from primary_controller.control.stream_health import StreamHealth

MS = 1_000_000


def health():
    return StreamHealth(50 * MS, np.array([0.0, 1.5]))


def test_a_stall_is_said_once_when_it_starts_and_once_when_it_ends():
    h = health()
    assert h.check(1000 * MS, 0) is None                     # not ticking yet
    assert h.check(1040 * MS, 1000 * MS) is None             # 40 ms: not a stall
    started = h.check(1060 * MS, 1000 * MS)
    assert started.started and started.since_ns == 1000 * MS and started.duration_ns == 60 * MS
    assert h.check(1500 * MS, 1000 * MS) is None             # still the same stall: said once
    assert h.stalled(1500 * MS) == 500 * MS
    ended = h.check(1801 * MS, 1800 * MS)                    # ticks again
    assert not ended.started and ended.duration_ns == 800 * MS
    assert (ended.stalls, ended.longest_ns) == (1, 800 * MS)
    assert h.stalled(1801 * MS) == 0
    h.check(2000 * MS, 1900 * MS)
    h.check(2300 * MS, 2299 * MS)                            # a second, shorter stall
    assert h.figures()['stalls'] == 2 and h.figures()['longest_stall_ms'] == 800.0


def test_a_stall_caught_only_after_it_ended_is_counted_nowhere_but_in_the_gaps():
    """Ticks came back between two checks: no start was seen, so there is no end either."""
    h = health()
    assert h.check(1000 * MS, 999 * MS) is None
    assert h.check(1010 * MS, 1009 * MS) is None
    assert h.figures()['stalls'] == 0


def test_the_hold_waits_for_the_report_of_the_command_asked_for():
    h = health()
    q, generation = h.held(0, 0.0)
    np.testing.assert_array_equal(q, [0.0, 1.5])
    assert generation == 0
    threading.Timer(0.05, h.on_held, ([0.2, 0.4], 7)).start()
    q, generation = h.held(7, 2.0)                           # the plan's hold, reported late
    assert generation == 7 and q.tolist() == [0.2, 0.4]
    q, generation = h.held(9, 0.05)                          # never reported: what there is
    assert generation == 7


def test_skips_add_up():
    h = health()
    h.on_skipped(400)
    h.on_skipped(3)
    assert h.figures()['skipped_samples'] == 403 and h.figures()['skips'] == 2


def test_a_name_is_claimed_once_per_domain(tmp_path, monkeypatch):
    monkeypatch.setattr(name_claim.tempfile, 'gettempdir', lambda: str(tmp_path))
    first = name_claim.claim('/left/primary_controller', '7')
    try:
        with pytest.raises(name_claim.NameTaken) as info:
            name_claim.claim('/left/primary_controller', '7')
        assert str(info.value).startswith('a node named /left/primary_controller already runs '
                                          'in ROS_DOMAIN_ID 7 (pid ')
        other = name_claim.claim('/left/primary_controller', '8')    # another domain
        other.close()
    finally:
        first.close()
    name_claim.claim('/left/primary_controller', '7').close()       # free again
