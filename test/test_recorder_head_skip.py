# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's core (recorder_rig.Rig) on a run whose first samples the stream skipped.

Issue 28, item 7: a stall that began before the run's pre-roll and ended inside the motion
left the run without a sample before its first one, and its report said "the first N are
missing", not the stall. The recorder saw the sample before the stall (kept for late plans:
pre_roll_s + late_plan_s); with it and the first sample after the stall (their publication
sequence numbers, their receive times) the samples are a hole the stream skipped, said as
every other one. Samples published and lost on the way stay "the first N are missing".
"""
from recorder_rig import grid, MS, plan, PREFIX, read_bag, Rig, robot, T0

N = 1000                          # samples of the run (1 kHz)
T_START = T0 + 850 * MS
RESUMED = 300                     # the first sample after the stall
STALL_MS = 940                    # from the last hold sample (T0 + 209 ms) to sample 300


def stalled_run(out, per_run, lost=False):
    """
    Record a run: the stream holds, is silent from 0.6 s before the plan, resumes at 300.

    lost: samples 0-299 were published and lost on the way (a sequence gap) instead.
    """
    rig = Rig(out, per_run=per_run, run_tail_s=0.05)      # pre_roll_s 0.5, late_plan_s 10
    topics = robot(rig)
    hold = grid(T0 + 10 * MS, 200)                         # the last at T0 + 209 ms
    rest = grid(T_START + RESUMED * MS, N - RESUMED + 100)
    rig.stream(topics['js'], hold + rest, lost=grid(T_START, RESUMED) if lost else ())
    rig.run_until(T0 + 800 * MS)
    rig.receive(topics['plan'], plan(T_START, T_START + (N - 1) * MS))
    rig.run_until(T_START + (N + 200) * MS)
    if not per_run:
        rig.recorder.close_all('the recorder was stopped')
    return rig


def test_a_stall_before_the_pre_roll_is_a_skip_of_the_first_samples(tmp_path):
    skipped = (f'700 of {N} samples recorded; 300 samples skipped after a stall of {STALL_MS} '
               'ms (samples 0-299)')
    for split in ('per_run', 'continuous'):
        out = tmp_path / split
        out.mkdir()
        rig = stalled_run(out, split == 'per_run')
        (path,) = rig.closed
        assert rig.said('ERROR', f'the stream skipped 300 samples of /joint_states in the run '
                        f'of {path} after a stall of {STALL_MS} ms (samples 0-299 from t = '
                        '0.000 s; 300 skipped in the run so far)'), rig.lines
        assert not rig.said('WARN', 'are missing'), rig.lines          # was: the first 300
        _, custom = read_bag(out / path)
        if split == 'continuous':
            assert rig.said('WARN', f'run of t_start {T_START} in {path} incomplete: {skipped}')
            assert custom[PREFIX + 'samples_skipped'] == '300'
            continue
        assert rig.said('WARN', f'run file {path} incomplete: {skipped}'), rig.lines
        assert custom[PREFIX + 'run_detail'] == f'incomplete: {skipped}'
        assert (custom[PREFIX + 'samples_skipped'], custom[PREFIX + 'stalls'],
                custom[PREFIX + 'samples_missing_at_start']) == ('300', '1', '0')
        assert custom[PREFIX + 'holes'] == f'0-299 skipped (stall {STALL_MS} ms)'


def test_first_samples_lost_on_the_way_are_still_missing_not_skipped(tmp_path):
    rig = stalled_run(tmp_path, True, lost=True)
    (path,) = rig.closed
    _, custom = read_bag(tmp_path / path)
    assert custom[PREFIX + 'run_detail'] == (f'incomplete: 700 of {N} samples recorded; the '
                                             'first 300 are missing')
    assert (custom[PREFIX + 'samples_skipped'], custom[PREFIX + 'samples_missing_at_start'],
            custom[PREFIX + 'messages_lost']) == ('0', '300', '300')
    assert not rig.said('ERROR', 'the stream skipped')


def test_a_queued_run_whose_pre_roll_the_stall_covers_says_the_skip(tmp_path):
    """
    A runs, B is queued 0.7 s after A's end; the stream stalls 0.1 s after A's end.

    B's run opens at its t_start - pre_roll_s while the stream is silent (no sample of it),
    and the stream resumes 400 samples into B: a skip after a stall of 1000 ms, said in B's
    report; A's run is complete.
    """
    rig = Rig(tmp_path)                         # the defaults: 0.5 s pre-roll and tail
    topics = robot(rig)
    a = (T0 + 100 * MS, T0 + 399 * MS)
    b = (T0 + 1100 * MS, T0 + 2099 * MS)
    rig.stream(topics['js'], grid(T0 + 10 * MS, 490) + grid(b[0] + 400 * MS, 1200))
    rig.run_until(T0 + 20 * MS)
    rig.receive(topics['plan'], plan(*a))
    rig.run_until(rig.now + MS)
    rig.receive(topics['plan'], plan(*b))          # queued: its run opens at T0 + 600 ms
    rig.run_until(T0 + 3000 * MS)
    assert len(rig.closed) == 2, rig.lines
    first, second = rig.closed
    assert rig.said('INFO', f'run file {first} complete: 300 of 300 samples recorded')
    _, custom = read_bag(tmp_path / second)
    assert custom[PREFIX + 'run_detail'] == ('incomplete: 600 of 1000 samples recorded; 400 '
                                             'samples skipped after a stall of 1000 ms '
                                             '(samples 0-399)'), rig.lines
