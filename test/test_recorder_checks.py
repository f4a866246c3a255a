# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's run checks on its core without DDS: holes skipped after a stall or lost, jumps.

Driven as in test_recorder_core (its `Rig`: fake clocks and queues, CDR bytes by hand), with
JointStates that carry positions and velocities: a run with a hole the stream skipped after a
stall and one of samples lost on the way; a position jump at the first sample after the
pre-roll; the tolerance of the jump check on the quintic law.
"""
import math

import numpy as np

from recorder_rig import grid, joint_state, MS, ns_of, plan, PREFIX, read_bag, Rig, robot, \
    stamps_of, T0


def quintic(t_start, n, q0=(0.0, 1.5708), q1=(0.4183, 1.0083)):
    """Return make(stamp): JointState bytes of the quintic law from q0 to q1 over n samples."""
    t_f = (n - 1) * MS / 1e9

    def make(stamp):
        s = min(max((stamp - t_start) / 1e9 / t_f, 0.0), 1.0)
        ramp, rate = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / t_f
        return joint_state(stamp, [a + (b - a) * ramp for a, b in zip(q0, q1)],
                           [(b - a) * rate for a, b in zip(q0, q1)])
    return make


def test_holes_are_skipped_after_a_stall_or_lost_and_the_run_is_incomplete(tmp_path):
    """
    A stall: the stream skips what is more than 100 periods late, then catches up.

    Samples 400-648 are never published (no sequence gap), 649 comes 350 ms after 399 (100 ms
    late, the burst of the late ones): skipped after a stall of 349 ms (350 less the period).
    Samples 300-309 were published and never taken (a sequence gap): lost. Both are holes of
    an incomplete run, said by kind.
    """
    for split in ('per_run', 'continuous'):
        out = tmp_path / split
        out.mkdir()
        rig = Rig(out, per_run=split == 'per_run', run_tail_s=0.05)
        topics = robot(rig)
        rig.run_until(T0 + 5 * MS)
        t_start, n = T0 + 50 * MS, 1000
        rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
        burst_end = t_start + 749 * MS          # the stream woke then: 649-749 at once
        rig.stream(topics['js'], [t for k, t in enumerate(grid(t_start, n))
                                  if not 300 <= k < 310 and not 400 <= k < 649],
                   make=quintic(t_start, n),
                   late=lambda t: max(0, burst_end - t) if t >= t_start + 649 * MS else 0,
                   lost=grid(t_start + 300 * MS, 10))
        rig.run_until(t_start + (n + 100) * MS)
        rig.recorder.close_all('the recorder was stopped')
        (path,) = rig.closed
        _, custom = read_bag(out / path)
        detail = ('incomplete: 741 of 1000 samples recorded; 249 samples skipped after a stall '
                  'of 349 ms, 10 samples lost (DDS) (samples 300-309, 400-648)')
        assert rig.said('ERROR', f'the stream skipped 249 samples of /joint_states in the run '
                        f'of {path} after a stall of 349 ms (samples 400-648 from t = 0.400 s; '
                        '249 skipped in the run so far)')
        assert rig.said('ERROR', f'lost 10 samples of /joint_states in the run of {path} '
                        '(samples 300-309 from t = 0.300 s; 10 lost in the run so far)')
        assert rig.said('ERROR', '249 samples skipped after a stall of 349 ms, 10 samples lost '
                        '(DDS) (samples 300-309, 400-648)')
        assert not rig.said('ERROR', 'position jump')      # the quintic law: no jump
        if split == 'continuous':
            assert rig.said('WARN', f'run of t_start {t_start} in {path} {detail}')
            assert (custom[PREFIX + 'runs_incomplete'], custom[PREFIX + 'samples_lost'],
                    custom[PREFIX + 'samples_skipped']) == ('1', '10', '249')
            continue
        assert rig.said('WARN', f'run file {path} {detail}')
        assert custom[PREFIX + 'run'] == 'incomplete' and custom[PREFIX + 'run_detail'] == detail
        assert (custom[PREFIX + 'samples_lost'], custom[PREFIX + 'samples_skipped'],
                custom[PREFIX + 'stalls']) == ('10', '249', '1')
        assert custom[PREFIX + 'holes'] == '300-309 lost, 400-648 skipped (stall 349 ms)'
        assert custom[PREFIX + 'position_jumps'] == '0' and custom[PREFIX + 'position_jump'] == ''


def test_a_position_jump_at_the_first_sample_after_the_pre_roll_fails_the_run(tmp_path):
    """
    Every sample is in, but the positions jump at sample 0: the run failed.

    The stream held (0.4183, 1.0083) rad (a plan nobody accepted ran to its end), then the next
    plan started from (0, 1.5708), where the controller thought the arm was, with q' = 0.
    Before: 'complete: 1001 of 1001'.
    """
    rig = Rig(tmp_path, run_tail_s=0.05)
    topics = robot(rig)
    t_start, n = T0 + 100 * MS, 1001
    held = (0.4183, 1.0083)
    rig.stream(topics['js'], grid(t_start - 60 * MS, 60),
               make=lambda t: joint_state(t, held, (0.0, 0.0)))
    rig.stream(topics['js'], grid(t_start, n + 60),
               make=quintic(t_start, n, q0=(0.0, 1.5708), q1=held))
    rig.run_until(t_start - 20 * MS)
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    rig.run_until(t_start + (n + 100) * MS)
    (path,) = rig.closed
    messages, custom = read_bag(tmp_path / path)
    assert ns_of(stamps_of(messages, '/joint_states')[0]) < t_start    # the pre-roll is in it
    jump = ('position jump of joint1 at sample 0 (t = 0.000 s): q 0.4183 -> 0 in 1 ms, where its '
            'velocities 0 -> 0 allow a step of 0 within 1e-06')
    assert custom[PREFIX + 'run'] == 'failed'
    assert custom[PREFIX + 'run_detail'] == f'failed: 1001 of 1001 samples recorded; {jump}'
    assert (custom[PREFIX + 'position_jumps'], custom[PREFIX + 'position_jump']) == ('1', jump)
    assert custom[PREFIX + 'samples_lost'] == custom[PREFIX + 'samples_skipped'] == '0'
    assert rig.said('ERROR', f'run file {path} failed: 1001 of 1001 samples recorded; {jump}')
    assert not rig.said('INFO', 'complete: 1001 of 1001')


def test_the_jump_tolerance_is_met_by_the_quintic_law_and_not_by_a_small_step():
    """
    The trapezoid rule leaves ~1e-8 rad of the quintic at 1 kHz, 1e-6 rad + 1 % allowed.

    3 and 4 rad in 1 s (peak 7.5 rad/s): a step of 5e-6 rad where the joint barely moves
    fails, and one of 1e-4 rad at full speed (7.5e-5 rad allowed there).
    """
    from primary_controller.recording.cdr import joint_motion
    from primary_controller.recording.run_checks import find_jumps, JUMP_ABS, JUMP_REL
    t_start, n = T0, 1001
    make = quintic(t_start, n, q0=(0.0, -2.0), q1=(3.0, 2.0))
    motion = joint_motion([make(t) for t in grid(t_start, n)])
    args = (MS, t_start, t_start + (n - 1) * MS, motion.layout.names)
    assert find_jumps(motion.stamps, motion.q, motion.dq, *args) == (0, None)
    dt = 1e-3
    off = np.abs(np.diff(motion.q, axis=0) - dt * (motion.dq[1:] + motion.dq[:-1]) / 2)
    assert off.max() < 3e-8 < JUMP_ABS / 30        # the third derivative peaks at 240 rad/s^3
    assert JUMP_REL * dt * 7.5 < 1e-4
    for sample, step in ((3, 5e-6), (500, 1e-4)):
        q = motion.q.copy()
        q[sample:, 1] += step
        count, jump = find_jumps(motion.stamps, q, motion.dq, *args)
        assert count == 1 and (jump.joint, jump.sample) == ('joint2', sample)
        assert math.isclose(jump.q1 - jump.q0 - jump.allowed, step, abs_tol=5e-8)
        assert jump.tolerance < step
