# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
idle_effort measured_gravity without ROS: the shared block, the stream's gate, the parameter.

The block's sequence lock (a row read while one is written is not taken: the last whole one
is), the age rule (a row older than its max age is not published: the hold's own is, and the
state says 'fallback' from that tick), the controller's writer (only while active, only a
fresh, well-stamped state, G of eq. (13) at it), the gate (the slot's row on hold samples only,
never on a plan's), and the parameter's refusals.
"""
import numpy as np
import pytest
from test_controller_session import CONFIG

from primary_controller.control.controller_config import default_parameters, load_config
from primary_controller.control.idle_effort import (FALLBACK, IdleEffortSlot, IdleGravity,
                                                    MEASURED, NONE_YET)
from primary_controller.control.measured_state import MeasuredState
from primary_controller.control.parameters import ConfigError
from primary_controller.core.planner import holding_torque
from primary_controller.ros.stream_process import EffortGate

SIZE = 40
AGE_NS = 100_000_000


def slot():
    return IdleEffortSlot(bytearray(IdleEffortSlot.size(SIZE)), SIZE)


def test_a_fresh_row_is_published_and_an_old_one_falls_back_to_the_hold():
    s = slot()
    assert s.row(5) is None and s.state()[0] == NONE_YET
    s.write(b'a' * SIZE, 1_000, AGE_NS)
    assert bytes(s.row(1_000 + AGE_NS)) == b'a' * SIZE and s.state() == (MEASURED, 1_000 + AGE_NS)
    assert s.row(1_001 + AGE_NS) is None and s.state() == (FALLBACK, 1_001 + AGE_NS)
    s.write(b'b' * SIZE, 2 * AGE_NS, AGE_NS)
    assert bytes(s.row(2 * AGE_NS + 1)) == b'b' * SIZE and s.state()[0] == MEASURED


def test_a_row_being_written_is_not_read_the_last_whole_one_is():
    s = slot()
    s.write(b'a' * SIZE, 1_000, AGE_NS)
    assert bytes(s.row(1_001)) == b'a' * SIZE
    s.words[s.SEQUENCE] += 1                               # a write begun: odd
    s.buffer[s._row_at:s._row_at + SIZE] = b'x' * SIZE     # half of it in
    assert bytes(s.row(1_002)) == b'a' * SIZE


def test_a_write_that_ends_during_a_read_is_read_again_whole():
    """The sequence word changed between the two looks: the torn row is not taken."""
    class Racing(bytearray):
        slot = None

        def __getitem__(self, index):
            out = bytearray.__getitem__(self, index)
            if isinstance(index, slice) and self.slot is not None:
                slot, self.slot = self.slot, None      # a whole write, once, mid-read
                slot.write(b'b' * SIZE, 2_000, AGE_NS)
            return out

    s = IdleEffortSlot(Racing(IdleEffortSlot.size(SIZE)), SIZE)
    s.write(b'a' * SIZE, 1_000, AGE_NS)
    s.buffer.slot = s
    assert bytes(s.row(2_001)) == b'b' * SIZE          # the torn 'a' copy was dropped


class FakeScheduler:
    def __init__(self, is_hold):
        self.stream = type('S', (), {'is_hold': is_hold})()
        self.stop_command = 'hold'


@pytest.mark.parametrize('is_hold', [True, False])
def test_the_gate_takes_the_slot_row_on_hold_samples_only(is_hold):
    s = slot()
    s.write(b'm' * SIZE, 2**62, AGE_NS)        # fresh for the test's clock
    out = []
    gate = EffortGate(True, out.append, s)
    gate.scheduler = FakeScheduler(is_hold)
    gate(b'h' * SIZE)
    assert bytes(out[0]) == (b'm' if is_hold else b'h') * SIZE


RECEIVED_S = 5.0       # the measured state's arrival on the fake monotonic clock


def writer(stamp_age_s=0.0, now=10**18, take=True):
    model = CONFIG.model
    measured = MeasuredState('/measured', model.joint_names, monotonic=lambda: RECEIVED_S)
    measured.take(list(model.joint_names), [0.3, 1.1], now - int(stamp_age_s * 1e9))
    s = slot()
    params = dict(default_parameters(), measured_state_max_age_s=0.1)
    rows = []

    def effort_row(G):
        rows.append(G)
        return np.asarray(G, dtype=float).tobytes().ljust(SIZE, b'\0')

    gravity = IdleGravity(s, measured, lambda: model, effort_row, params.__getitem__)
    if take:
        gravity.take(clock_ns=lambda: now)
    return gravity, rows, s, measured


def test_the_controller_writes_g_of_a_fresh_measured_state_stamped_with_its_arrival():
    """Arrival on CLOCK_MONOTONIC (no clock step moves it), the state's own, not the write's."""
    gravity, rows, s, measured = writer()
    np.testing.assert_allclose(rows[0], holding_torque(CONFIG.model, np.array([0.3, 1.1])),
                               rtol=0, atol=1e-12)
    assert s.words[s.ARRIVAL_NS] == RECEIVED_S * 1e9 and s.words[s.MAX_AGE_NS] == AGE_NS
    assert writer(stamp_age_s=5.0)[1] == []           # stamped too long ago: not written
    measured.take(['joint1'], [0.3], 10**18)           # dropped (a joint lacks): not fresher
    gravity.take(clock_ns=lambda: 10**18)
    assert s.words[s.ARRIVAL_NS] == RECEIVED_S * 1e9


def test_each_change_of_what_the_stream_used_is_said_once():
    gravity, _, s, _ = writer()
    arrival = int(RECEIVED_S * 1e9)
    assert gravity.change() is None                    # the stream used nothing yet
    s.row(arrival + 1)
    assert gravity.change() is None                    # its first use: nothing came back
    s.row(arrival + AGE_NS + 1)
    level, text = gravity.change()
    assert level == 'warn' and 'falls back to the hold' in text and gravity.falling_back()
    assert gravity.status().startswith('hold (measured_gravity fallback')
    s.write(b'n' * SIZE, arrival + AGE_NS, AGE_NS)
    s.row(arrival + AGE_NS + 2)
    assert gravity.change()[0] == 'info' and gravity.change() is None


def test_a_row_is_copied_only_when_a_new_one_was_written():
    s = slot()
    s.write(b'a' * SIZE, 1_000, AGE_NS)
    first = s.row(1_001)
    assert s.row(1_002) is first                       # no new write: the same bytes object
    s.write(b'b' * SIZE, 1_000, AGE_NS)
    assert bytes(s.row(1_003)) == b'b' * SIZE


@pytest.mark.parametrize('values, reason', [
    ({'idle_effort': 'gravity'},
     "parameter idle_effort='gravity': expected one of hold, measured_gravity"),
    ({'idle_effort': 'measured_gravity', 'effort_command_topic': 'effort'},
     "parameter idle_effort='measured_gravity': needs measured_joint_states_topic (it is '')"),
    ({'idle_effort': 'measured_gravity', 'measured_joint_states_topic': '/joint_states'},
     "parameter idle_effort='measured_gravity': needs effort_command_topic (it is '')"),
])
def test_the_parameter_is_refused_without_the_topics_it_needs(values, reason):
    with pytest.raises(ConfigError) as refused:
        load_config(dict(default_parameters(), **values).__getitem__)
    assert str(refused.value) == reason
    load_config(dict(default_parameters(), idle_effort='measured_gravity',
                     effort_command_topic='e', measured_joint_states_topic='m').__getitem__)


def test_a_measured_state_that_goes_stale_while_active_is_said_once_and_when_fresh():
    from primary_controller.control.measured_state import StaleWatch
    clock = [5.0]
    measured = MeasuredState('/measured', ('joint1', 'joint2'), monotonic=lambda: clock[0])
    measured.take(['joint1', 'joint2'], [0.1, 0.2], 1)
    watch = StaleWatch(measured, lambda: 0.1, monotonic=lambda: clock[0])
    assert watch.change(True) is None
    clock[0] += 0.2
    level, text = watch.change(True)
    assert level == 'warn' and 'went stale: none for 0.2 s' in text and watch.stale
    assert watch.change(True) is None                        # said once
    measured.take(['joint1', 'joint2'], [0.1, 0.2], 2)
    assert watch.change(True) == ('info', 'the measured state on /measured is fresh again')
    clock[0] += 1.0
    assert watch.change(False) is None and not watch.stale  # inactive: not watched
