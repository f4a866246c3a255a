# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A run a stop cut (~/stops, `recording.stops`): closed as stopped at rest, withdrawn ones dropped.

Without DDS (recorder_rig.Rig, `runs.Run`): a 4 s motion stopped 1.5 s in with a motion queued
behind it; the run ends run_tail_s after the stop's rest with every sample to the rest (not
"incomplete ... none after" at the planned end), the stop message in its file, the queued
motion's run dropped with one INFO line; the stop's own grid (cut + round(j period)) at a rate
whose period is not a whole number of ns.
"""
import pytest
from recorder_rig import grid, MS, ns_of, plan, PREFIX, read_bag, Rig, robot, stamps_of, STRING, T0
from test_recorder_runs import joint_state

from primary_controller.recording import runs
from primary_controller.recording.stops import read_stop, stop_yaml, StopRecord
from primary_controller.stamps import format_ns

STOPS = '/primary_controller/stops'


def record(t_start, cut, rest, withdrawn=()):
    """Return the StopRecord of a 2-joint stop (values as the controller writes them)."""
    return StopRecord(t_start, cut, rest, (rest - cut) / 1e9, 0.4, 1000.0, (0.1, -0.2),
                      (0.3, 0.1 / 3), (-1.5, 2.0), (0.15, -0.19), tuple(withdrawn))


def serialized(rec):
    from recorder_rig import string
    return string(stop_yaml(rec))


def test_the_stop_record_reads_back_bit_for_bit():
    rec = record(T0, T0 + 1500 * MS, T0 + 1900 * MS, (T0 + 4000 * MS,))
    assert read_stop(stop_yaml(rec)) == rec
    idle = StopRecord(None, None, None, 0.0, 0.5, 1000.0, withdrawn=(T0,))
    assert read_stop(stop_yaml(idle)) == idle and not idle.cut
    with pytest.raises(ValueError, match='expected them in order'):
        read_stop(stop_yaml(record(T0, T0 + 2 * MS, T0 + MS)))


@pytest.mark.parametrize('split', ['per_run', 'continuous'])
def test_a_stopped_run_ends_at_rest_and_the_withdrawn_queued_run_is_dropped(tmp_path, split):
    rig = Rig(tmp_path, per_run=split == 'per_run')
    topics = robot(rig)
    stops = rig.add(STOPS, STRING, latched=True)
    assert stops is not None and stops.stop is not None     # recorded, with its role
    a = (T0 + 100 * MS, T0 + 4099 * MS)                      # 4 s
    b = (a[1], a[1] + 999 * MS)                              # queued behind it
    cut, rest = a[0] + 1500 * MS, a[0] + 1900 * MS
    rig.stream(topics['js'], grid(T0 + 10 * MS, 6000))       # the stream's grid throughout
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(T0 + 25 * MS)
    rig.receive(topics['plan'], plan(*b))
    rig.run_until(cut - 20 * MS)                             # the stop is asked 20 ms ahead
    rig.receive(stops, serialized(record(a[0], cut, rest, [b[0]])))
    rig.run_until(T0 + 6000 * MS)
    at = format_ns(cut)
    assert rig.said('INFO', f'plan with t_start {a[0]} stopped at {at} s: its run ends at '
                    f'rest at {format_ns(rest)} s'), rig.lines
    (dropped,) = rig.said('INFO', 'withdrawn')
    assert dropped == f'plan with t_start {b[0]} withdrawn by a stop at {at} s: not recorded'
    assert not rig.said('WARN', '') and not rig.said('ERROR', ''), rig.lines
    if split == 'continuous':
        rig.recorder.close_all('the recorder was stopped')
        (path,) = rig.closed
        _, custom = read_bag(tmp_path / path)
        assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('1', '0')
        assert rig.said('INFO', f'run of t_start {a[0]} in {path} stopped at t = 1.500 s of '
                        'the planned 3.999 s, at rest at t = 1.900 s: 1901 of 1901 samples '
                        'recorded (to the rest)'), rig.lines
        return
    (path,) = rig.closed                          # one file: the queued motion never ran
    messages, custom = read_bag(tmp_path / path)
    assert custom[PREFIX + 'run'] == 'stopped', custom[PREFIX + 'run_detail']
    assert custom[PREFIX + 'stopped_at_ns'] == str(cut)
    assert (custom[PREFIX + 't_end_ns'], custom[PREFIX + 'planned_t_end_ns']) == (str(rest),
                                                                                  str(a[1]))
    assert (custom[PREFIX + 'samples_expected'], custom[PREFIX + 'samples_recorded'],
            custom[PREFIX + 'samples_missing_at_end']) == ('1901', '1901', '0')
    assert [name for name, _, _ in messages].count(STOPS) == 1     # compare_run reads it
    stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
    assert rest + 500 * MS - 5 * MS <= stamps[-1] < a[1]           # closed at rest + tail


def test_a_stop_of_another_motion_leaves_the_run_alone(tmp_path):
    rig = Rig(tmp_path)
    topics = robot(rig)
    stops = rig.add(STOPS, STRING, latched=True)
    a = (T0 + 100 * MS, T0 + 599 * MS)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 1500))
    rig.run_until(T0 + 20 * MS)
    rig.receive(stops, serialized(record(T0 - 900 * MS, T0 - 800 * MS, T0 - 500 * MS)))
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(T0 + 1500 * MS)
    (path,) = rig.closed
    assert read_bag(tmp_path / path)[1][PREFIX + 'run'] == 'complete', rig.lines


@pytest.mark.parametrize('before', [0, 10])
def test_the_stop_segment_is_on_its_own_grid_at_a_period_of_fractional_ns(before):
    """
    At 300 Hz the stop's stamps cut + round(j T) are not t_start + round(k T) (1 ns off).

    before: stop samples noted before the stop message came (a message delivered late).
    """
    period = 1e9 / 300
    t_end = T0 + round(1199 * period)
    run = runs.Run((T0,), t_end, 0, T0, period)
    k_cut, stop_samples = 301, 121
    cut = T0 + round(k_cut * period)
    plan_part = [T0 + round(k * period) for k in range(k_cut)]
    stop_part = [cut + round(j * period) for j in range(stop_samples)]
    assert set(stop_part) - {T0 + round(k * period) for k in range(1200)}   # the grids differ
    run.note_samples([joint_state(t) for t in plan_part + stop_part[:before]])
    run.stop(cut, stop_part[-1], 0)
    run.note_samples([joint_state(t) for t in stop_part[before:] + [stop_part[-1] + 10 ** 7]])
    report = run.report('the stream stopped')
    assert (report.expected, report.recorded, report.off_grid) == (k_cut + stop_samples,) * 2 + (
        0,), report.describe()
    assert report.state == 'stopped' and report.last_stamp == stop_part[-1]
