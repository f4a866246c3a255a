# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Two robots on one graph, one recorder (issue 13, item 3): both runs recorded and compared.

The paper's arm in /left (the default parameters) and a planar 3R arm in a vertical plane in
/right (test/chains.py's planar_chain, gravity along -y, motor inertias: a different robot, a
different reference) run as `controller_node` processes; after a first motion of each (before
the recorders start: its latched plan shows them matched), the way back is sent to both at the
same time with `plan_trajectory --namespace`, so the two runs overlap. One `recorder_node` with
`namespaces: [/left, /right]` records both into one continuous bag, a second one (per_run) into
a file per run and robot. compare_run passes on each robot of the bag (--namespace), asks
which robot without it, and takes the only robot of a per-run file by itself. Both stream at
250 Hz: two controllers, two recorders and four stream topics at 1 kHz starved a recorder on the
loaded 2-core machine (thousands of messages lost, a fresh-clone run); the rate is not what is
tested here.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from ros_harness import accepted_t_end_ns, start_logged, stop_logged, wait_past
from test_recorder_support import Recorder

from chains import planar_chain
from primary_controller.core.planner import tip_pose
from primary_controller.core.trajectory import sample_count
from primary_controller.review import compare_run

BIN = Path(sys.executable).parent
Q0_RIGHT = [0.3, 0.6, 0.4]
RATE_HZ = 250.0
LEFT_N, RIGHT_N = sample_count(1.15, RATE_HZ), sample_count(0.5, RATE_HZ)   # 289, 126
ROBOT_TOPICS = ('primary_controller/joint_states', 'primary_controller/robot_description',
                'primary_controller/dynamics', 'primary_controller/planned_path',
                'primary_controller/model_parameters')


def _right_params(tmp_path):
    chain = planar_chain()
    urdf = tmp_path / 'planar.urdf'
    urdf.write_text(chain.urdf)
    params = tmp_path / 'right.yaml'
    params.write_text(yaml.safe_dump({'/right/primary_controller': {'ros__parameters': {
        'robot_description_file': str(urdf), 'base_link': chain.base_link,
        'tip_link': chain.tip_link, 'motor_inertias': [0.01, 0.02, 0.005],
        'gravity': [0.0, -9.81, 0.0], 'initial_positions': Q0_RIGHT, 'rate_hz': RATE_HZ}}}))
    return params, chain.model()


def _plan_both(left, right):
    """Plan (start, goal) in /left (1.15 s) and in /right (0.5 s) at the same time."""
    calls = [subprocess.Popen(
        [str(BIN / 'plan_trajectory'), '--namespace', ns, '--start', *start, '--goal',
         *goal, '--duration', duration, '--timeout', '30'], env=dict(os.environ),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for ns, (start, goal), duration in (('/left', left, '1.15'), ('/right', right, '0.5'))]
    answers = [call.communicate(timeout=60)[0] for call in calls]
    assert [call.returncode for call in calls] == [0, 0], answers
    assert answers[0].startswith(f'accepted: {LEFT_N} samples'), answers
    assert answers[1].startswith(f'accepted: {RIGHT_N} samples'), answers
    return answers


def _xyz(point):
    return [repr(float(v)) for v in point]


@pytest.mark.slow
def test_two_robots_one_recorder_both_runs_compare(tmp_path, capsys):
    params, right_model = _right_params(tmp_path)
    x0 = tip_pose(right_model, np.array(Q0_RIGHT))[0]
    x1 = x0 + np.array([-0.05, 0.04, 0.0])
    procs, recorders = [], []
    bag_dir, runs_dir = tmp_path / 'bag', tmp_path / 'runs'
    try:
        procs.append(start_logged(tmp_path, 'left', 'controller_node', '--ros-args', '-r',
                                  '__ns:=/left', '-p', f'rate_hz:={RATE_HZ}'))
        procs.append(start_logged(tmp_path, 'right', 'controller_node', '--ros-args', '-r',
                                  '__ns:=/right', '--params-file', str(params)))
        # A first motion of each, recorded by no one, leaves a latched plan: a recorder that
        # receives both ('already over; not a new run') shows that each controller's
        # planned_path writer has matched its reader, which its 'subscribed to' line does not.
        answers = _plan_both((['0.5', '0.3'], ['0.5', '0.5']), (_xyz(x0), _xyz(x1)))
        wait_past(max(map(accepted_t_end_ns, answers)), 30.0, 'the first motions never ended')
        recorders = [Recorder(bag_dir, 'split:=continuous', 'namespaces:=[/left, /right]',
                              'run_tail_s:=0.2'),
                     Recorder(runs_dir, 'namespaces:=[left, right]', 'run_tail_s:=0.2')]
        for rec in recorders:
            for ns in ('/left', '/right'):
                for topic in ROBOT_TOPICS:
                    rec.wait_for_line(f'subscribed to {ns}/{topic} ', timeout=60)
            rec.wait_for_line('already over; not a new run', count=2, timeout=60)
        time.sleep(1.0)   # the stream writers' side of their matching (loaded machine)
        # The way back, both at once: the two runs overlap.
        _plan_both((['0.5', '0.5'], ['0.5', '0.3']), (_xyz(x1), _xyz(x0)))
        for ns in ('/left', '/right'):
            recorders[0].wait_for_line(f'{ns}: run of t_start', timeout=30)
        recorders[1].wait_for_line('closed run file', count=2, timeout=30)
    finally:
        codes = [rec.stop() for rec in recorders]
        controller_codes = [stop_logged(*proc) for proc in procs]
    logs = '\n'.join((tmp_path / f'{n}.log').read_text() for n in ('left', 'right'))
    assert codes == [0, 0], '\n'.join(rec.output for rec in recorders)
    assert controller_codes == [0, 0], logs
    for ns, n in (('/left', LEFT_N), ('/right', RIGHT_N)):
        assert f'{ns}: run of t_start' in recorders[0].output
        assert any(f'{ns}: run of t_start' in line and f'complete: {n} of {n} samples' in line
                   for line in recorders[0].lines), recorders[0].output

    (bag,) = [p for p in bag_dir.iterdir() if p.is_dir()]
    bag_file = str(bag / f'{bag.name}_0.mcap')
    capsys.readouterr()
    assert compare_run.main([bag_file]) == 2
    out, err = capsys.readouterr()
    assert out == '' and err.strip() == (f'compare_run: {bag_file} holds 2 robots, namespaces '
                                         '/left, /right: choose one with --namespace')
    reports = {}
    for ns in ('/left', '/right'):
        report_file = tmp_path / f'{ns.strip("/")}.json'
        assert compare_run.main([bag_file, '--namespace', ns, '--json', str(report_file),
                                 '--csv', str(tmp_path / f'{ns.strip("/")}.csv')]) == 0
        printed = capsys.readouterr().out
        assert printed.splitlines()[-1].startswith('PASS'), printed
        reports[ns] = json.loads(report_file.read_text())
    left, right = reports['/left'], reports['/right']
    assert left['facts']['robot'] == 'paper_2dof' and left['facts']['namespace'] == '/left'
    assert left['facts']['reference'].startswith('closed form eq. (20)-(24)')
    assert left['facts']['samples_recorded'] == left['facts']['samples_expected'] == LEFT_N
    assert right['facts']['robot'] == 'planar' and right['facts']['namespace'] == '/right'
    assert right['facts']['reference'].startswith('core.dynamics matrix route')
    assert right['facts']['samples_recorded'] == right['facts']['samples_expected'] == RIGHT_N
    assert [j['name'] for j in right['joints']] == ['joint1', 'joint2', 'joint3']
    sizing = right['motor_sizing']
    assert [r['joint'] for r in sizing['joints']] == ['joint1', 'joint2', 'joint3']
    assert sizing['samples'] == RIGHT_N
    assert all(r['peak_torque'] > 0 for r in sizing['joints'])   # gravity
    csv_lines = (tmp_path / 'right.csv').read_text().splitlines()
    assert len(csv_lines) == RIGHT_N + 1 and len(csv_lines[0].split(',')) == 1 + 3 * 8
    assert csv_lines[0].split(',')[-1] == 'joint3.gravity'

    # per_run: a file per run and robot, which compare_run takes without --namespace.
    for ns, robot in (('left', 'paper_2dof'), ('right', 'planar')):
        (run_file,) = sorted((runs_dir / ns).glob('run_*/run_*_0.mcap'))
        assert compare_run.main([str(run_file)]) == 0
        printed = capsys.readouterr().out
        assert f'robot: {robot} in /{ns}; reference:' in printed, printed
