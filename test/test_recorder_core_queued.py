# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's core without DDS (recorder_rig.Rig): queued plans, each run a file of its own.

As plan_trajectory --then sends them: back to back, one delivered after its start, one
overlapped by a new plan, one still queued at the stop.
"""
from recorder_rig import grid, MS, ns_of, plan, PREFIX, read_bag, Rig, robot, stamps_of, T0


def plan_messages(messages):
    """Return the (t_start, t_end) of the plan messages of a file, in file order."""
    from primary_controller.recording.cdr import plan_span
    return [(span.t_start, span.t_end) for span in (
        plan_span(data) for name, _, data in messages
        if name == '/primary_controller/planned_path')]


def test_queued_plans_back_to_back_each_get_a_complete_file_of_their_own(tmp_path):
    """
    Three motions queued at once (as plan_trajectory --then sends them), run back to back.

    A, then B from A's end stamp (the seam sample is published once: B's first replaces A's
    last), then C after a 0.2 s dwell. Each plan arrives while the run before it is open; each
    run still gets its file: complete, its own plan only, pre_roll_s before its t_start and
    run_tail_s after its t_end. (They were cut short at the next plan: 'incomplete: ... (a new
    plan arrived)', the first two with no sample at all.) continuous: three complete runs.
    """
    runs = [(T0 + 600 * MS, 300), (T0 + 899 * MS, 301), (T0 + 1399 * MS, 300)]
    spans = [(t, t + (n - 1) * MS) for t, n in runs]
    assert spans[0][1] == spans[1][0] and spans[2][0] - spans[1][1] == 200 * MS
    for split in ('per_run', 'continuous'):
        out = tmp_path / split
        out.mkdir()
        rig = Rig(out, per_run=split == 'per_run')      # the defaults: 0.5 s pre-roll, tail
        topics = robot(rig)
        rig.stream(topics['js'], grid(T0 + 10 * MS, 2500))   # each stamp once, the seam too
        rig.run_until(T0 + 20 * MS)
        for k, span in enumerate(spans):                  # queued one after the other
            rig.receive(topics['plan'], plan(*span))
            rig.run_until(rig.now + MS)
        rig.run_until(T0 + 2600 * MS)
        if split == 'continuous':
            rig.recorder.close_all('the recorder was stopped')
            (path,) = rig.closed
            _, custom = read_bag(out / path)
            assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('3', '0')
            for (t_start, _), (_, n) in zip(spans, runs):
                assert rig.said('INFO', f'run of t_start {t_start} in {path} complete: {n} of '
                                f'{n} samples recorded'), rig.lines
            assert not rig.said('WARN', '') and not rig.said('ERROR', '')
            continue
        assert len(rig.closed) == 3, rig.lines
        assert not rig.said('WARN', '') and not rig.said('ERROR', ''), rig.lines
        # The first from pre_roll_s before its plan message (from idle: the stream's first
        # sample), the queued ones from pre_roll_s before their t_start.
        firsts = [T0 + 10 * MS, spans[1][0] - 500 * MS, spans[2][0] - 500 * MS]
        for path, (t_start, t_end), (_, n), first in zip(rig.closed, spans, runs, firsts):
            messages, custom = read_bag(out / path)
            assert custom[PREFIX + 'run'] == 'complete', custom[PREFIX + 'run_detail']
            assert custom[PREFIX + 'samples_recorded'] == str(n)
            assert plan_messages(messages) == [(t_start, t_end)]   # its own plan, once
            stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
            assert stamps == sorted(set(stamps))
            assert stamps[0] == first                                 # the pre-roll
            assert stamps[-1] >= t_end + 500 * MS - 5 * MS      # the tail (the batch lags 2 ms)
            assert path == str(out / f'{bag_name(t_start)}/{bag_name(t_start)}_0.mcap')
            assert rig.said('INFO', f'run file {path} complete: {n} of {n} samples recorded')


def bag_name(t_ns):
    from primary_controller.recording.lanes import bag_name as name
    return name('run', t_ns)


def test_a_queued_plan_delivered_after_its_start_gets_its_pre_roll_from_what_was_kept(tmp_path):
    """B queued at A's end, its plan message 50 ms after B's t_start (lost once, repeated)."""
    rig = Rig(tmp_path)
    topics = robot(rig)
    a, b = (T0 + 100 * MS, T0 + 899 * MS), (T0 + 899 * MS, T0 + 1198 * MS)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 2500))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(b[0] + 50 * MS)
    rig.receive(topics['plan'], plan(*b))
    rig.run_until(T0 + 2500 * MS)
    assert len(rig.closed) == 2 and not rig.said('WARN', ''), rig.lines
    messages, custom = read_bag(tmp_path / rig.closed[1])
    assert custom[PREFIX + 'run'] == 'complete' and custom[PREFIX + 'samples_recorded'] == '300'
    stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
    assert stamps[0] == b[0] - 500 * MS and stamps == sorted(set(stamps))
    assert plan_messages(messages) == [b]
    assert read_bag(tmp_path / rig.closed[0])[1][PREFIX + 'run'] == 'complete'


def test_a_plan_overlapping_the_runs_replaces_them_the_queued_ones_are_dropped(tmp_path):
    """
    A running, B queued after a dwell; then P, overlapping A: the controller was restarted.

    A ends there (incomplete: 'a new plan arrived', as any run a new plan cuts), B is dropped
    with a WARN (it will never run), P gets its complete file.
    """
    rig = Rig(tmp_path)
    topics = robot(rig)
    a, b, p = ((T0 + 100 * MS, T0 + 599 * MS), (T0 + 1099 * MS, T0 + 1398 * MS),
               (T0 + 400 * MS, T0 + 699 * MS))
    rig.stream(topics['js'], grid(T0 + 10 * MS, 1500))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(T0 + 25 * MS)
    rig.receive(topics['plan'], plan(*b))
    rig.run_until(T0 + 300 * MS)
    rig.receive(topics['plan'], plan(*p))
    rig.run_until(T0 + 1500 * MS)
    (dropped,) = rig.said('WARN', 'not recorded')
    assert dropped == (f'plan with t_start {b[0]} not recorded: a plan that overlaps it '
                       f'(t_start {p[0]}) arrived before its run began')
    assert len(rig.closed) == 2, rig.lines
    _, custom = read_bag(tmp_path / rig.closed[0])
    assert custom[PREFIX + 'run'] == 'incomplete'
    assert custom[PREFIX + 'run_detail'].endswith(': a new plan arrived')
    messages, custom = read_bag(tmp_path / rig.closed[1])
    assert custom[PREFIX + 'run'] == 'complete' and plan_messages(messages) == [p]


def test_a_plan_still_queued_when_the_recorder_stops_is_said(tmp_path):
    rig = Rig(tmp_path)
    topics = robot(rig)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 300))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(T0 + 100 * MS, T0 + 299 * MS))
    rig.run_until(T0 + 25 * MS)
    rig.receive(topics['plan'], plan(T0 + 1299 * MS, T0 + 1598 * MS))   # after a 1 s dwell
    rig.run_until(T0 + 400 * MS)
    rig.recorder.close_all('the recorder was stopped')
    assert len(rig.closed) == 1
    assert rig.said('INFO', f'plan with t_start {T0 + 1299 * MS} not recorded: the recorder was '
                    'stopped before its run began')
