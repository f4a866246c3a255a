# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
compare_run's reference is independent of the engine that streamed the run (issue 19, item 6).

The default reference of a robot other than the paper's is the matrix route of eq. (7)-(13)
(`core.dynamics`), not the fast kernels the controller streams; `--reference pinocchio` is
Pinocchio's rnea of the recorded URDF with the joints the controller locked. Shown on the
demo's paper run, on real robot files (the fast and matrix routes, and our Pinocchio model,
against the matrix route), and on Panda runs recorded by the real `controller_node` and
`recorder_node` processes (gravity, motor inertias, the fingers locked at 0.03 m): one made by
the engine as it is passes every reference; one made by a controller whose fast kernels are
wrong (a sitecustomize shim on its PYTHONPATH drops the products of inertia of the links) fails
them, although the fast engine with the same defect agrees with it (the reference compare_run
had before, which passed it).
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
from ros_harness import stop_logged
from test_recorder_support import Recorder, without_a_skip

from chains import random_states
from robot_catalogue import CATALOGUE, robots_directory
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core.payload import with_payload
from primary_controller.core.planner import tip_pose
from primary_controller.core.urdf import load_chain
from primary_controller.review import compare_run, run_file
from primary_controller.review.comparison import matrix_forces, MATRIX_ROUTE, PAPER_ROUTE
from primary_controller.review.pinocchio_reference import pinocchio_version, recorded_chain

BIN = Path(sys.executable).parent
PANDA = robots_directory() / 'panda_description/urdf/panda.urdf'
Q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
MOTORS = [0.05, 0.05, 0.04, 0.04, 0.02, 0.02, 0.01]
PANDA_PARAMETERS = {
    'robot_description_file': str(PANDA), 'base_link': 'panda_link0',
    'tip_link': 'panda_link8', 'motor_inertias': MOTORS, 'gravity': [0.0, 0.0, -9.81],
    'initial_positions': Q0, 'locked_joint_positions': {'panda_finger_joint1': 0.03},
}
GRAVITY = [1.0, -2.0, -9.5]       # not along an axis: a gravity in the wrong frame shows
# A payload held by panda_link8 (mass kg, centre of mass m, [ixx, iyy, izz, ixy, ixz, iyz]).
PAYLOAD = (1.2, [0.01, -0.02, 0.05], [0.011, 0.013, 0.008, 0.001, -0.002, 0.0005])
# The defect: the fast kernels' link inertias without their products of inertia (both the
# torque kernel the controller streams and the rnea kernel compare_run used to take).
WRONG_KERNEL = """
import sys
from primary_controller.core.fast import chain
_right = chain._aligned_chain


def _wrong(model):
    out = _right(model)
    out['inertia'] = [[[row[b] if a == b else 0.0 for b in range(3)] for a, row in
                       enumerate(inertia)] for inertia in out['inertia']]
    return out


chain._aligned_chain = _wrong
print('sitecustomize: fast kernels without products of inertia', file=sys.stderr, flush=True)
"""
# A second defect, in the kinematics kernels only: panda_joint1's axis tilted by 1 mrad about x
# of its frame (a wrong axis in a traced kernel). At q0 (q1 = 0) the kernels agree with
# `core.kinematics`, so the controller's start checks hold; along the line its inverse geometry
# streams joint positions whose real tip leaves the line. The dynamics kernels keep the right
# chain, so the streamed torques are those of the streamed q.
WRONG_KINEMATICS = """
import sys
import numpy as np
from primary_controller.core.fast import chain, kinematics
_right_chain, _right_poses = chain.aligned_chain, kinematics.chain_poses
c, s = np.cos(1e-3), np.sin(1e-3)
Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _tilted(model):
    k = dict(_right_chain(model))
    R, p = [np.array(r) for r in k['R']], [np.array(v) for v in k['p']]
    R[0], R[1], p[1] = R[0] @ Rx, Rx.T @ R[1], Rx.T @ p[1]
    k['R'], k['p'] = [r.tolist() for r in R], [v.tolist() for v in p]
    return k


def _poses(model, q, trig, first=0):
    chain.aligned_chain = _tilted
    try:
        return _right_poses(model, q, trig, first)
    finally:
        chain.aligned_chain = _right_chain


kinematics.chain_poses = _poses
print('sitecustomize: fast kinematics with joint 1 tilted 1 mrad', file=sys.stderr, flush=True)
"""
# Under the wrong kernel: compare_run's two references, and the fast engine's own Q as the
# reference (comparison.reference of before: fast.dynamics.generalized_forces_Q).
UNDER_WRONG_KERNEL = """
import dataclasses, json, sys
from primary_controller.core.fast.dynamics import generalized_forces_Q
from primary_controller.review import compare_run
from primary_controller.review.comparison import compare, reference, verdict
from primary_controller.review.run_file import load_run
path = sys.argv[1]
codes = [compare_run.main([path]), compare_run.main([path, '--reference', 'pinocchio'])]
run = load_run(path)
ref = reference(run)
engine = dataclasses.replace(ref, Q=generalized_forces_Q(run.model, ref.q, ref.dq, ref.ddq))
print(json.dumps({'codes': codes, 'engine_passes': verdict(*compare(run, engine), 1e-6),
                  'max_error': max(j.max_error for j in compare(run, ref)[1]),
                  'tip': compare(run, ref)[0]['tip_deviation_m']}))
"""


def _tilted_panda():
    """Return the Panda on a stand: a revolute joint and a turned fixed joint above its base."""
    stand = ('<link name="mount"/><link name="stand"><inertial><mass value="3.0"/><inertia '
             'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
             '<joint name="mount_joint" type="revolute"><parent link="mount"/><child '
             'link="stand"/><axis xyz="1 0 0"/><limit lower="0.2" upper="1.0" effort="10" '
             'velocity="1"/></joint><joint name="stand_joint" type="fixed"><parent '
             'link="stand"/><child link="panda_link0"/><origin xyz="0.1 0 0.3" '
             'rpy="0.3 -0.2 0.5"/></joint>')
    text = PANDA.read_text()
    head = text.index('>', text.index('<robot')) + 1
    return text[:head] + stand + text[head:]


@pytest.fixture(scope='module')
def real_robots():
    """{name: ChainModel} of the catalogue, the Panda on a stand and with a payload."""
    out = {}
    chains = [(c.name, c.urdf(), c.base_link, c.tip_link) for c in CATALOGUE]
    for name, urdf, base, tip in chains + [('panda_on_a_stand', _tilted_panda(), 'panda_link0',
                                            'panda_link8')]:
        n = load_chain(urdf, base, tip).n
        out[name] = load_chain(urdf, base, tip, np.linspace(0.01, 0.05, n), GRAVITY)
    out['panda_with_payload'] = with_payload(out['panda'], *PAYLOAD)
    return out


def _relative(got, ref):
    return float(np.max(np.abs(got - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


def test_fast_and_matrix_routes_agree_on_real_robots(real_robots):
    """The streamed Q (torque kernel) and the rnea kernel equal the matrix route, 1e-12."""
    for name, model in real_robots.items():
        q, dq, ddq = random_states(model, 30, seed=19)
        ref = matrix_forces(model, q, dq, ddq, chunk=8)       # 4 calls
        assert np.array_equal(ref, matrix_forces(model, q, dq, ddq))
        streamed = fast_dyn.generalized_forces(model, q, dq, ddq).Q
        assert _relative(streamed, ref) <= 1e-12, name
        assert _relative(fast_dyn.generalized_forces_Q(model, q, dq, ddq), ref) <= 1e-12, name


def test_pinocchio_reference_of_real_robots_equals_the_matrix_route(real_robots):
    """
    `recorded_chain` from what a run records: the same Q as the matrix route, 1e-9.

    Locked joints, mimic fingers, a joint named as a link (SO-100), continuous joints, armature,
    a base whose gravity Pinocchio must turn into its world frame (the stand), a payload.
    """
    assert real_robots['panda_on_a_stand'].gravity.tolist() == GRAVITY
    for name, model in real_robots.items():
        chain = recorded_chain(model)
        q, dq, ddq = random_states(model, 20, seed=6)
        assert _relative(chain.rnea(q, dq, ddq), matrix_forces(model, q, dq, ddq)) <= 1e-9, name
    # The stand's joint is locked too (at its nearest limit, 0.2 rad), and both fingers.
    assert recorded_chain(real_robots['panda_on_a_stand']).count_locked == 3


@pytest.fixture(scope='module')
def demo(demo_run_dir):
    return demo_run_dir[1]


def _report(args, tmp_path, capsys):
    """Return (exit code, JSON report, printed lines) of compare_run args."""
    code = compare_run.main(list(args) + ['--json', str(tmp_path / 'r.json')])
    return code, json.loads((tmp_path / 'r.json').read_text()), capsys.readouterr().out


def test_the_paper_run_against_every_reference(demo, tmp_path, capsys):
    """Paper closed forms by default, the matrix route, Pinocchio: each says so, each passes."""
    for route, expected in (('independent', PAPER_ROUTE), ('matrix', MATRIX_ROUTE),
                            ('pinocchio', f'pinocchio rnea {pinocchio_version()}')):
        code, report, out = _report([str(demo), '--reference', route], tmp_path, capsys)
        assert code == 0, out
        assert report['facts']['reference_route'] == expected
        assert f'reference: {report["facts"]["reference"]}' in out
        assert max(j['max_error'] for j in report['joints']) < 1e-9, out
    assert report['facts']['reference'].startswith(f'{expected} of the recorded URDF')


def test_reference_pinocchio_without_pinocchio_is_one_line_and_exit_2(demo, monkeypatch,
                                                                      capsys):
    monkeypatch.setitem(sys.modules, 'pinocchio', None)      # import pinocchio: ImportError
    assert compare_run.main([str(demo), '--reference', 'pinocchio']) == 2
    out, err = capsys.readouterr()
    assert out == '' and len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert err.startswith('compare_run: --reference pinocchio: Pinocchio is not installed'), err


def _record_panda(tmp_path, name, env, attempts=3):
    """
    Return (run file, controller log) of a 1 s Panda line by controller_node and recorder_node.

    A run the stream skipped samples of after a stall (the loaded machine; the log says so and
    compare_run would call it incomplete) is recorded again: these tests judge the reference.
    """
    return without_a_skip(
        lambda attempt: _record_panda_once(tmp_path / f'{name}{attempt}', name, env),
        lambda recorded: recorded[1], 'samples after a stall of', attempts)


def _record_panda_once(tmp_path, name, env):
    """Return (run file, controller log) of one recording (`_record_panda`)."""
    tmp_path.mkdir()
    params = tmp_path / f'{name}.yaml'
    params.write_text(yaml.safe_dump({'primary_controller': {
        'ros__parameters': PANDA_PARAMETERS}}))
    log = open(tmp_path / f'{name}.log', 'w', encoding='utf-8')
    controller = subprocess.Popen([str(BIN / 'controller_node'), '--ros-args', '--params-file',
                                   str(params)], env=dict(os.environ, **env), stdout=log,
                                  stderr=subprocess.STDOUT, text=True)
    recorder = Recorder(tmp_path / name)
    try:
        for topic in run_file.robot_topics('/').values():
            recorder.wait_for_line(f'subscribed to {topic} ', timeout=60)
        time.sleep(1.0)    # the writers' side of the matching (a loaded machine)
        model = load_chain(PANDA.read_text(), 'panda_link0', 'panda_link8')
        x0 = tip_pose(model, np.array(Q0))[0]
        call = subprocess.run(
            [str(BIN / 'plan_trajectory'), '--start', *map(str, x0), '--goal',
             *map(str, x0 + [0.1, -0.08, 0.06]), '--duration', '1.0', '--timeout', '30'],
            capture_output=True, text=True, timeout=60)
        assert call.stdout.startswith('accepted: 1001 samples'), call.stdout + call.stderr
        recorder.wait_for_line('closed run file', timeout=30)
    finally:
        codes = (stop_logged(controller, log), recorder.stop())
    assert codes == (0, 0), (codes, (tmp_path / f'{name}.log').read_text(), recorder.output)
    (path,) = sorted((tmp_path / name).glob('*/*.mcap'))
    return path, (tmp_path / f'{name}.log').read_text()


@pytest.fixture(scope='module')
def panda_runs(tmp_path_factory):
    """
    Return ({'right', 'wrong', 'wrong_kinematics'}: (run file, controller log), {shim: env}).

    The engine as it is, with its dynamics kernels wrong (WRONG_KERNEL), with its kinematics
    kernels wrong (WRONG_KINEMATICS).
    """
    tmp = tmp_path_factory.mktemp('panda_runs')
    shim = tmp / 'wrong_kernel'
    shim.mkdir()
    (shim / 'sitecustomize.py').write_text(WRONG_KERNEL)
    tip_shim = tmp / 'wrong_kinematics'
    tip_shim.mkdir()
    (tip_shim / 'sitecustomize.py').write_text(WRONG_KINEMATICS)
    rest = [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]
    path = os.pathsep.join([str(shim)] + rest)
    tip_path = os.pathsep.join([str(tip_shim)] + rest)
    runs = {'right': _record_panda(tmp, 'right', {}),
            'wrong': _record_panda(tmp, 'wrong', {'PYTHONPATH': path}),
            'wrong_kinematics': _record_panda(tmp, 'wrong_kinematics',
                                              {'PYTHONPATH': tip_path})}
    return runs, {'wrong': {'PYTHONPATH': path}, 'wrong_kinematics': {'PYTHONPATH': tip_path}}


def test_a_recorded_panda_run_passes_the_matrix_route_and_pinocchio(panda_runs, tmp_path,
                                                                    capsys):
    runs, _ = panda_runs
    path, log = runs['right']
    assert 'sitecustomize' not in log
    model = run_file.load_run(str(path)).model
    assert model.gravity.tolist() == [0.0, 0.0, -9.81] and model.motor_inertias.tolist() == MOTORS
    assert [(j.name, j.value) for j in model.locked_joints] == [
        ('panda_finger_joint1', 0.03), ('panda_finger_joint2', 0.03)]
    for route, expected in (('independent', MATRIX_ROUTE),
                            ('pinocchio', f'pinocchio rnea {pinocchio_version()}')):
        code, report, out = _report([str(path), '--reference', route], tmp_path, capsys)
        assert code == 0, out
        assert report['facts']['reference_route'] == expected
        assert report['facts']['samples_recorded'] == 1001
        assert max(j['max_error'] for j in report['joints']) < 1e-9, out
    assert '(2 joint(s) locked, armature = motor inertias)' in report['facts']['reference']


def test_a_run_of_a_wrong_fast_kernel_fails_though_the_engine_agrees_with_it(panda_runs):
    """
    The shim's controller streamed wrong efforts; compare_run with the same defect fails them.

    In a process with the same shim: both references fail it (exit 1, naming a joint), while
    the fast engine's own Q, the reference compare_run had before, passes it.
    """
    runs, envs = panda_runs
    path, log = runs['wrong']
    assert 'sitecustomize: fast kernels without products of inertia' in log
    result = subprocess.run([sys.executable, '-c', UNDER_WRONG_KERNEL, str(path)],
                            env=dict(os.environ, **envs['wrong']), capture_output=True, text=True,
                            timeout=120)
    assert 'sitecustomize: fast kernels without products of inertia' in result.stderr
    outcome = json.loads(result.stdout.splitlines()[-1])
    assert outcome['codes'] == [1, 1], result.stdout
    assert result.stdout.count("FAIL: joint 'panda_joint") == 2, result.stdout
    assert outcome['engine_passes'][0] is True, outcome


def test_a_run_of_a_wrong_kinematics_kernel_fails_on_the_tip_though_its_torques_agree(
        panda_runs):
    """
    The shim's controller streamed joint positions off the line (WRONG_KINEMATICS).

    compare_run in a process with the same shim rebuilds the same motion, so the torques agree
    to rounding with both references (what compare_run checked before passed the run); the
    forward kinematics of eq. (1)-(3) of the recorded q (`core.kinematics`) fails it.
    """
    runs, envs = panda_runs
    path, log = runs['wrong_kinematics']
    assert 'sitecustomize: fast kinematics with joint 1 tilted 1 mrad' in log
    result = subprocess.run([sys.executable, '-c', UNDER_WRONG_KERNEL, str(path)],
                            env=dict(os.environ, **envs['wrong_kinematics']),
                            capture_output=True, text=True, timeout=120)
    outcome = json.loads(result.stdout.splitlines()[-1])
    assert outcome['codes'] == [1, 1], result.stdout
    assert outcome['max_error'] < 1e-9, outcome               # the torques agree
    assert outcome['tip'] > 1e-5, outcome
    fails = [line for line in result.stdout.splitlines() if line.startswith('FAIL: ')]
    assert len(fails) == 2 and all(
        line.startswith('FAIL: the recorded joint positions put the tip ')
        and "joint 'panda" not in line for line in fails), result.stdout


def test_the_right_run_keeps_the_tip_on_the_line(panda_runs, tmp_path, capsys):
    """The engine as it is: the recorded q's tip within rounding of eq. (14), and turned 0."""
    runs, _ = panda_runs
    code, report, out = _report([str(runs['right'][0])], tmp_path, capsys)
    assert code == 0, out
    facts = report['facts']
    assert facts['tip_deviation_m'] < 1e-9 and facts['tip_rotation_deviation_rad'] < 1e-9, facts
    assert 'tip of the recorded q vs eq. (14) (forward kinematics eq. (1)-(3)): ' in out
