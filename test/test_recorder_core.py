# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's core without DDS or rclpy: its runs (the `Rig` of recorder_rig.py).

`recording.recorder.Recorder` decides everything that reaches the disk; here it is driven as
the node's take thread drives it and the files it writes are read back with the mcap reader:
runs and their reports, the pre-roll, late plans, several lanes, per_run and continuous. The
losses and a failing disk: test_recorder_core_losses.py; backlogs and the stop drain:
test_recorder_core_drain.py; queued plans: test_recorder_core_queued.py.
"""
import re

from recorder_rig import (
    grid, MS, ns_of, plan, PREFIX, read_bag, Rig, robot, stamps_of, STRING, string, T0,
)


def test_per_run_a_plan_makes_a_self_contained_complete_run_file(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05)
    topics = robot(rig)
    diagnostics = rig.add('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    assert rig.add('/other', STRING) is None          # not a recorded topic
    rig.run_until(T0 + 5 * MS)
    rig.receive(diagnostics, string('not read'))
    t_start, n = T0 + 100 * MS, 200
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    rig.stream(topics['js'], grid(t_start - 20 * MS, n + 40))
    rig.run_until(t_start + (n + 100) * MS)
    (path,) = rig.closed
    messages, custom = read_bag(tmp_path / path)
    head = {topic for topic, _, _ in messages[:3]}
    assert head == {'/robot_description', '/primary_controller/model_parameters',
                    '/primary_controller/planned_path'}     # the latched copies first
    assert len({log for _, log, _ in messages[:3]}) == 1   # logged at the plan's acceptance
    stamps = [ns_of(s) for s in stamps_of(messages, '/joint_states')]
    assert stamps == [t for t in grid(t_start - 20 * MS, n + 40) if t <= stamps[-1]]
    assert grid(t_start, n) == [t for t in stamps if t_start <= t <= t_start + (n - 1) * MS]
    assert custom[PREFIX + 'run'] == 'complete' and custom[PREFIX + 'samples_expected'] == '200'
    assert custom[PREFIX + 'messages_lost'] == '0' and 'namespace' not in str(custom)
    assert rig.said('INFO', f'run file {tmp_path / path} complete: 200 of 200 samples recorded')
    assert rig.said('INFO', 'opened run file') and not rig.said('ERROR', '')
    # The same plan again (a latched copy delivered once more) is not a new run.
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    rig.run_until(rig.now + 10 * MS)
    assert len(rig.closed) == 1 and rig.recorder.failure is None


def test_the_pre_roll_keeps_the_samples_that_overtook_the_plan(tmp_path):
    for pre_roll_s, complete in ((0.5, True), (0.0, False)):
        out = tmp_path / str(pre_roll_s)
        out.mkdir()
        rig = Rig(out, run_tail_s=0.05, pre_roll_s=pre_roll_s, late_plan_s=0.0)
        topics = robot(rig)
        t_start, n = T0 + 50 * MS, 300
        rig.stream(topics['js'], grid(t_start, n + 100))
        rig.run_until(t_start + 30 * MS)                  # 30 samples before the plan
        rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
        rig.run_until(t_start + (n + 100) * MS)
        (path,) = rig.closed
        _, custom = read_bag(out / path)
        assert (custom[PREFIX + 'run'] == 'complete') is complete, custom
        if not complete:
            assert custom[PREFIX + 'samples_missing_at_start'] == '30'
            assert 'the first 30 are missing' in custom[PREFIX + 'run_detail']


def test_a_late_plan_gets_its_run_from_what_was_kept(tmp_path):
    for split, late_plan_s in (('per_run', 10.0), ('continuous', 10.0), ('per_run', 0.0)):
        out = tmp_path / f'{split}{late_plan_s}'
        out.mkdir()
        rig = Rig(out, per_run=split == 'per_run', run_tail_s=0.05, late_plan_s=late_plan_s)
        topics = robot(rig)
        t_start, n = T0 + 50 * MS, 300
        t_end = t_start + (n - 1) * MS
        rig.stream(topics['js'], grid(t_start - 10 * MS, n + 520))
        rig.run_until(t_end + 400 * MS)                   # the plan 0.4 s after t_end
        rig.receive(topics['plan'], plan(t_start, t_end))
        rig.run_until(rig.now + 100 * MS)
        if late_plan_s == 0.0:
            assert rig.said('INFO', f'plan with t_end {t_end} already over; not a new run')
            assert rig.closed == [] and not rig.said('INFO', 'opened run file')
            continue
        (warning,) = rig.said('WARN', 'delivered late')
        assert re.fullmatch(f'plan with t_end {t_end} arrived 0.40[0-9] s after its end '
                            r'\(delivered late\): its run is made from the messages kept since '
                            'its start', warning), warning
        if split == 'continuous':
            rig.recorder.close_all('the recorder was stopped')
            assert rig.said('INFO', f'run of t_start {t_start} in ')
        (path,) = rig.closed
        messages, custom = read_bag(out / path)
        assert rig.said('INFO', f'complete: {n} of {n} samples recorded')
        assert set(grid(t_start, n)) <= {ns_of(s) for s in stamps_of(messages, '/joint_states')}
        if split == 'continuous':
            assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('1', '0')


def test_two_lanes_per_run_overlap_in_files_of_their_own(tmp_path):
    rig = Rig(tmp_path, namespaces=('/left', '/right'), run_tail_s=0.05)
    for ns in ('left', 'right'):
        (tmp_path / ns).mkdir()
    left, right = robot(rig, '/left'), robot(rig, '/right')
    diagnostics = rig.add('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    rig.run_until(T0 + 5 * MS)
    starts = {'/left': T0 + 50 * MS, '/right': T0 + 150 * MS}
    n = 300
    for ns, topics in (('/left', left), ('/right', right)):
        rig.receive(topics['plan'], plan(starts[ns], starts[ns] + (n - 1) * MS))
    rig.receive(diagnostics, string('shared'))
    for ns, topics in (('/left', left), ('/right', right)):   # at once: the runs overlap
        rig.stream(topics['js'], grid(starts[ns], n))
    rig.run_until(T0 + 600 * MS)
    assert len(rig.closed) == 2
    for ns, t_start in starts.items():
        (path,) = [p for p in rig.closed if p.startswith(str(tmp_path / ns.strip('/')))]
        messages, custom = read_bag(tmp_path / path)
        assert {topic for topic, _, _ in messages} <= {
            f'{ns}/joint_states', f'{ns}/robot_description', '/diagnostics',
            f'{ns}/primary_controller/planned_path', f'{ns}/primary_controller/model_parameters'}
        assert custom[PREFIX + 'namespace'] == ns and custom[PREFIX + 'run'] == 'complete'
        assert rig.said('INFO', f'{ns}: run file {path} complete: {n} of {n} samples recorded')


def test_continuous_one_session_file_follows_the_runs_of_every_lane(tmp_path):
    rig = Rig(tmp_path, namespaces=('/left', '/right'), per_run=False, run_tail_s=0.05)
    left, right = robot(rig, '/left'), robot(rig, '/right')
    rig.run_until(T0 + 5 * MS)
    rig.receive(left['plan'], plan(T0 + 50 * MS, T0 + 149 * MS))
    rig.receive(right['plan'], plan(T0 + 60 * MS, T0 + 259 * MS))
    rig.stream(left['js'], grid(T0 + 50 * MS, 100))
    rig.stream(right['js'], grid(T0 + 200 * MS, 60))         # started late
    rig.run_until(T0 + 300 * MS)
    rig.recorder.close_all('the recorder was stopped')
    (path,) = rig.closed
    assert path.startswith(str(tmp_path / 'session_'))
    _, custom = read_bag(tmp_path / path)
    assert (custom[PREFIX + 'runs'], custom[PREFIX + 'runs_incomplete']) == ('2', '1')
    assert custom[PREFIX + 'namespaces'] == '/left, /right'
    assert rig.said('INFO', f'/left: run of t_start {T0 + 50 * MS} in {path} complete: 100 of '
                    '100 samples recorded')
    (warning,) = rig.said('WARN', '/right: run of t_start')
    assert 'incomplete: 60 of 200 samples recorded' in warning
    assert 'the first 140 are missing' in warning
