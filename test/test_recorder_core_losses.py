# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The recorder's core without DDS (recorder_rig.Rig): losses counted and said, a failing disk."""
from recorder_rig import grid, MS, plan, PREFIX, read_bag, Rig, robot, stamps_of, string, T0


def test_losses_are_counted_logged_once_a_second_and_in_custom_data(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05, queue_depth=5)
    topics = robot(rig)
    rig.run_until(T0 + 5 * MS)                # the model parameters (rate_hz) before the plan
    t_start, n = T0 + 50 * MS, 300
    rig.receive(topics['plan'], plan(t_start, t_start + (n - 1) * MS))
    samples = [t for k, t in enumerate(grid(t_start, n)) if not 100 <= k < 110 and k != 200]
    rig.stream(topics['js'], samples, lost=set(grid(t_start, n)) - set(samples))
    rig.run_until(t_start + 150 * MS)
    for skip in (3, 2):                       # two sequence gaps within one second
        rig.receive(topics['desc'], string('<robot/>'), skip=skip)
    rig.rmw_lost_pending[topics['js']] = 4    # what rmw reports when the file closes
    rig.run_until(t_start + (n + 100) * MS)
    (path,) = rig.closed
    messages, custom = read_bag(tmp_path / path)
    assert len(stamps_of(messages, '/joint_states')) == n - 11
    assert custom[PREFIX + 'samples_lost'] == '11' and custom[PREFIX + 'run'] == 'incomplete'
    assert custom[PREFIX + 'samples_skipped'] == '0' and custom[PREFIX + 'stalls'] == '0'
    assert custom[PREFIX + 'run_detail'] == ('incomplete: 289 of 300 samples recorded; 11 '
                                             'samples lost (DDS) in 2 holes (samples 100-109, '
                                             '200)')
    assert custom[PREFIX + 'holes'] == '100-109 lost, 200 lost'
    assert custom[PREFIX + 'messages_lost'] == '16'     # the 11 samples: sequence gaps too
    assert custom[PREFIX + 'messages_lost_by_topic'] == ('/joint_states: 11, '
                                                         '/robot_description: 5')
    assert custom[PREFIX + 'rmw_messages_lost'] == '4'
    (sequence,) = rig.said('ERROR', 'of /robot_description before they were taken')
    assert sequence == ('lost 3 messages of /robot_description before they were taken '
                        '(publication sequence numbers 2-4...; 3 so far; queue_depth 5)')
    (holes,) = rig.said('ERROR', 'samples of /joint_states in the run')   # once a second
    assert holes.startswith('lost 10 samples of /joint_states in the run of ')
    assert rig.said('ERROR', f'run file {path}: 11 samples lost (DDS) in 2 holes (samples '
                    '100-109, 200)')
    assert rig.said('WARN', f'run file {path} incomplete: 289 of 300 samples recorded; 11 '
                    'samples lost (DDS) in 2 holes')
    assert rig.said('ERROR', 'rmw reports 4 messages of /joint_states lost (4 so far)')
    assert rig.said('ERROR', f'{path}: 16 messages lost before they were taken '
                    '(/joint_states: 11, /robot_description: 5); rmw reported 4 lost')


def test_a_failing_disk_stops_the_recording_with_one_line_naming_the_file(tmp_path):
    rig = Rig(tmp_path, run_tail_s=0.05)
    topics = robot(rig)
    rig.receive(topics['plan'], plan(T0 + 20 * MS, T0 + 119 * MS))
    rig.stream(topics['js'], grid(T0 + 20 * MS, 100) + grid(T0 + 320 * MS, 180))
    rig.run_until(T0 + 300 * MS)
    (first,) = rig.closed
    rig.receive(topics['plan'], plan(T0 + 320 * MS, T0 + 419 * MS))
    rig.run_until(T0 + 350 * MS)
    rig.disk_full = True
    rig.run_until(T0 + 400 * MS)
    failure = rig.recorder.failure
    assert failure is not None and failure.reason == 'No space left on device'
    assert failure.path.endswith('_0.mcap') and failure.path != first
    (line,) = rig.said('ERROR', 'cannot write')
    assert line == (f'cannot write {failure.path}: No space left on device; recording stopped '
                    '(earlier files are complete)')
    rig.disk_full = False
    rig.run_until(T0 + 450 * MS)           # nothing more is written
    rig.recorder.close_all('the recorder was stopped')
    assert rig.closed == [first] and len(rig.said('ERROR', '')) == 1
    assert read_bag(tmp_path / first)[1][PREFIX + 'run'] == 'complete'
    assert not (tmp_path / failure.path).with_name('metadata.yaml').exists()
    # An output directory that cannot be written: the session file does not open.
    blocked = tmp_path / 'blocked'
    blocked.write_text('a file, not a directory')
    stuck = Rig(blocked, per_run=False)
    assert stuck.recorder.failure.path.startswith(str(blocked / 'session_'))
