# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
control/ros2_control_block: the mock bring-up generated from the controller's own URDF.

No ROS: the block's interfaces and initial values, the URDF the controller gets back (it builds
the same chain from it, with the same gravity), the controllers' YAML, bad input. The real
controller_manager loading it: test_ros2_control_stack.py.
"""
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from conftest import REPO
from primary_controller.control import ros2_control_block as block
from primary_controller.control.controller_config import config_from_file, default_parameters, \
    load_config
from primary_controller.control.parameters import ConfigError, node_parameters

PAPER = REPO / 'config' / 'paper_2dof.yaml'
PUMA = REPO / 'config' / 'puma560.yaml'


def node_config(params_file, overrides):
    """Return the Config controller_node builds from params_file then overrides (as ROS layers)."""
    given = node_parameters(yaml.safe_load(params_file.read_text()), 'primary_controller', True)
    values = {**default_parameters(), **given, **overrides}

    def prefixed(prefix):
        return {k[len(prefix) + 1:]: v for k, v in values.items() if k.startswith(prefix + '.')}
    return load_config(values.__getitem__, prefixed)


def systems(urdf):
    """Return the <ros2_control> elements of a URDF text."""
    return ET.fromstring(urdf).findall('ros2_control')


def test_the_paper_arm_block():
    setup = block.bring_up(str(PAPER))
    (system,) = systems(setup.robot_description)
    assert system.get('type') == 'system'
    assert system.find('hardware/plugin').text == 'mock_components/GenericSystem'
    joints = system.findall('joint')
    assert [j.get('name') for j in joints] == ['joint1', 'joint2']
    for joint, q0 in zip(joints, [0.0, np.pi / 2]):
        assert [c.get('name') for c in joint.findall('command_interface')] == ['effort',
                                                                               'position']
        states = {s.get('name'): float(s.find("param[@name='initial_value']").text)
                  for s in joint.findall('state_interface')}
        assert states == {'position': q0, 'velocity': 0.0, 'effort': 0.0}


@pytest.mark.parametrize('params_file', [PAPER, PUMA], ids=['paper', 'puma560'])
def test_the_controller_builds_the_same_chain_from_the_urdf_with_the_block(params_file):
    """
    The text the controller is given (and publishes to the controller_manager) is its own robot.

    Same joints, masses, inertias, limits and gravity: the paper arm's 0 too, although the text
    is no longer the shipped paper_2dof.urdf (without the explicit gravity override it would
    get standard gravity).
    """
    original = config_from_file(params_file)
    setup = block.bring_up(str(params_file))
    started = node_config(params_file, setup.controller_overrides)
    assert started.urdf == setup.robot_description != original.urdf
    for key in ('joint_names', 'masses', 'coms', 'inertias', 'lower', 'upper', 'effort',
                'motor_inertias', 'gravity', 'joint_origins'):
        assert np.array_equal(getattr(started.model, key), getattr(original.model, key)), key
    np.testing.assert_array_equal(started.initial_positions, original.initial_positions)
    without = dict(setup.controller_overrides)
    del without['gravity']
    if params_file == PAPER:   # the defect the override guards against
        assert not np.array_equal(node_config(params_file, without).model.gravity, np.zeros(3))


def test_the_topics_and_the_controllers_yaml():
    setup = block.bring_up(str(PAPER))
    overrides = setup.controller_overrides
    assert overrides['effort_command_topic'] == 'effort_controller/commands'
    assert overrides['measured_joint_states_topic'] == 'joint_states'
    assert overrides['joint_trajectory_topic'] == 'joint_trajectory_controller/joint_trajectory'
    manager = setup.manager_parameters
    params = manager['/**/controller_manager']['ros__parameters']
    assert params['update_rate'] == 1000
    assert {k: v['type'] for k, v in params.items() if k != 'update_rate'} == {
        'joint_state_broadcaster': 'joint_state_broadcaster/JointStateBroadcaster',
        'effort_controller': 'effort_controllers/JointGroupEffortController',
        'joint_trajectory_controller': 'joint_trajectory_controller/JointTrajectoryController'}
    assert manager['/**/effort_controller']['ros__parameters'] == {'joints': ['joint1', 'joint2']}
    trajectory = manager['/**/joint_trajectory_controller']['ros__parameters']
    assert trajectory['command_interfaces'] == ['position']
    assert yaml.safe_load(yaml.safe_dump(manager)) == manager
    plain = block.bring_up(str(PAPER), trajectory_controller=False)
    assert 'joint_trajectory_topic' not in plain.controller_overrides
    assert '/**/joint_trajectory_controller' not in plain.manager_parameters


def test_command_joints_order_the_effort_controller(tmp_path):
    params = tmp_path / 'reversed.yaml'
    params.write_text(PAPER.read_text().replace('command_joints: []',
                                                'command_joints: [joint2, joint1]'))
    setup = block.bring_up(str(params))
    assert setup.command_joints == ('joint2', 'joint1')
    assert setup.manager_parameters['/**/effort_controller']['ros__parameters'] == {
        'joints': ['joint2', 'joint1']}
    assert setup.controller_overrides['command_joints'] == ['joint2', 'joint1']
    # The hardware's joints stay in chain order (joint_states is matched by name).
    assert [j.get('name') for j in systems(setup.robot_description)[0].findall('joint')] == [
        'joint1', 'joint2']


def test_description_file_replaces_the_params_files_robot():
    # The paper file's tip_link (payload) is not in the PUMA: the controller's own one line.
    with pytest.raises(ConfigError, match='payload'):
        block.bring_up(str(PAPER), str(REPO / 'config' / 'puma560.urdf'))
    puma = block.bring_up(str(PUMA), str(REPO / 'config' / 'puma560.urdf'))
    assert len(systems(puma.robot_description)[0].findall('joint')) == 6


def test_an_existing_block_is_replaced():
    urdf = (REPO / 'config' / 'paper_2dof.urdf').read_text()
    real = ('<ros2_control name="RealArm" type="system"><hardware><plugin>vendor/Arm</plugin>'
            '</hardware><joint name="joint1"><command_interface name="effort"/></joint>'
            '</ros2_control>')
    with_real = urdf.replace('</robot>', real + '\n</robot>')
    text = block.with_ros2_control(with_real, block.ros2_control_block(['joint1'], [0.0]))
    (system,) = systems(text)
    assert system.get('name') == block.SYSTEM_NAME
    # Everything else is kept as it was.
    assert ET.tostring(ET.fromstring(text).find("link[@name='link1']")) == ET.tostring(
        ET.fromstring(urdf).find("link[@name='link1']"))


def test_bad_input():
    with pytest.raises(ValueError, match='does not end with </robot>'):
        block.with_ros2_control('<robot name="a">', '<ros2_control/>')
    with pytest.raises(ValueError, match='one position per joint'):
        block.ros2_control_block(['a', 'b'], [0.0])
    with pytest.raises(ValueError, match='each joint once'):
        block.ros2_control_block(['a', 'a'], [0.0, 0.0])
    with pytest.raises(ValueError, match='not finite'):
        block.ros2_control_block(['a'], [float('nan')])
    with pytest.raises(ConfigError, match="robot_description_file='/no/such.urdf'"):
        block.bring_up(str(PAPER), '/no/such.urdf')
    with pytest.raises(ConfigError, match="params_file='/no/such.yaml'"):
        block.bring_up('/no/such.yaml')


# -- the build script (scripts/ros2_control/build.sh): its inputs and its gate, without building
SCRIPTS = REPO / 'scripts' / 'ros2_control'
SOURCES = REPO.parent / 'shared' / 'ros2-control-src'


def test_the_repos_file_pins_the_manifest():
    """The .repos file (vcs import, with network) is the pinned set of MANIFEST.tsv."""
    repos = yaml.safe_load((SCRIPTS / 'ros2_control.repos').read_text())['repositories']
    if not (SOURCES / 'MANIFEST.tsv').is_file():
        pytest.skip(f'no {SOURCES}/MANIFEST.tsv to hold the .repos file against')
    rows = [line.split('\t') for line in (SOURCES / 'MANIFEST.tsv').read_text().splitlines()[1:]]
    assert {archive[:-len('.tar.gz')]: (f'https://github.com/{repo}.git', commit)
            for repo, _, commit, archive in rows} == {
        name: (entry['url'], entry['version']) for name, entry in repos.items()}
    assert all(entry['type'] == 'git' for entry in repos.values())


@pytest.mark.parametrize('name, folder', [
    ('pal_statistics-gcc12-vector-bool-swap.patch', 'pal_statistics'),
    ('ros2_control-old-pal_statistics-compat.patch', 'ros2_control'),
    ('control_toolbox-tf2-vector3-header.patch', 'control_toolbox')])
def test_the_patches_apply_to_the_pinned_sources(tmp_path, name, folder):
    import subprocess
    patch = SCRIPTS / 'patches' / name
    assert patch.read_text().startswith('# '), 'a patch says why, first'
    archive = SOURCES / f'{folder}.tar.gz'
    if not archive.is_file():
        pytest.skip(f'no {archive}')
    files = [line[len('+++ b/'):].split('\t')[0] for line in patch.read_text().splitlines()
             if line.startswith('+++ b/')]
    subprocess.run(['tar', 'xzf', str(archive), '-C', str(tmp_path)]
                   + [f'{folder}/{f}' for f in files], check=True)
    out = subprocess.run(['patch', '--dry-run', '-p1', '-d', str(tmp_path / folder), '-i',
                          str(patch)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def run_build(*args, **env):
    import os
    import subprocess
    import sys
    return subprocess.run(['bash', str(SCRIPTS / 'build.sh'), *args], capture_output=True,
                          text=True, timeout=120,
                          env={**os.environ, 'VENV': sys.prefix, **env})


@pytest.mark.parametrize('args, env, words', [
    (['--fast'], {}, 'unknown argument --fast'),
    ([], {'ROS2_CONTROL_JTC': 'yes'}, 'ROS2_CONTROL_JTC=yes: 0 or 1'),
    ([], {'ROS2_CONTROL_WS': str(REPO / 'ws')}, 'is inside the clone'),
    ([], {'VENV': '/no/venv'}, 'VENV=/no/venv has no bin/python')])
def test_build_bad_input_one_line_exit_2(args, env, words):
    out = run_build(*args, **env)
    assert out.returncode == 2, out.stdout + out.stderr
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_check_says_absent_partial_or_stale(tmp_path):
    ws = tmp_path / 'ws'
    out = run_build('--check', ROS2_CONTROL_WS=str(ws))
    assert out.returncode == 3 and 'no ros2_control workspace' in out.stdout, out.stdout
    (ws / 'install').mkdir(parents=True)
    out = run_build('--check', ROS2_CONTROL_WS=str(ws))
    assert out.returncode == 3 and 'partial' in out.stdout, out.stdout
    (ws / '.built').write_text('hash: 0\ntargets: controller_manager\npackages: rclcpp\n')
    out = run_build('--check', ROS2_CONTROL_WS=str(ws))
    assert out.returncode == 3 and 'stale' in out.stdout, out.stdout


# -- the launch file's wiring, with stand-ins for the C++ executables ---------------------------
# The real `ros2 launch` of the Jazzy wheels runs launch/ros2_control.launch.py with our real
# controller_node; `controller_manager`'s ros2_control_node and spawner are stand-ins (a prefix
# of their own) that write down what they were started with. The real ones:
# test_ros2_control_stack.py, once `make ros2-control` has built them.
STAND_IN = """#!{python}
import json, os, signal, sys, time
with open({record!r} + '/' + os.path.basename(sys.argv[0]) + '-' + str(os.getpid()), 'w') as f:
    json.dump({{'argv': sys.argv[1:], 'LD_PRELOAD': os.environ.get('LD_PRELOAD')}}, f)
if os.path.basename(sys.argv[0]) == 'ros2_control_node':
    signal.signal(signal.SIGINT, lambda *a: sys.exit(0))
    while True:
        time.sleep(1)
"""


def _stand_in_prefix(folder, record):
    import sys
    prefix = folder / 'prefix'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'controller_manager').write_text('')
    (prefix / 'share' / 'controller_manager').mkdir(parents=True)
    lib = prefix / 'lib' / 'controller_manager'
    lib.mkdir(parents=True)
    for name in ('ros2_control_node', 'spawner'):
        (lib / name).write_text(STAND_IN.format(python=sys.executable, record=str(record)))
        (lib / name).chmod(0o755)
    return prefix


def _records(record):
    import json
    return {path.name: json.loads(path.read_text()) for path in record.iterdir()}


@pytest.mark.timeout(200)
def test_the_launch_file_wires_the_bring_up(tmp_path):
    """
    ros2_control_node gets the controllers' YAML, the remap to our description and the preload.

    The spawners activate the broadcaster and the effort controller and load the trajectory
    controller inactive; our controller starts with the overrides and publishes the URDF with
    the block on the topic the controller_manager is remapped to, and streams on
    effort_controller/commands.
    """
    import os
    import time
    from launch_support import EDITABLE_PREFIX, install_ros2_wheels, Ros2
    import rclpy
    import rclpy.executors
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    record = tmp_path / 'record'
    record.mkdir()
    ros2 = Ros2(install_ros2_wheels(tmp_path / 'wheels'),
                [EDITABLE_PREFIX, _stand_in_prefix(tmp_path, record)])
    env = dict(ros2.env, ROS2_CONTROL_LD_PRELOAD='/lib/preloaded.so')
    launched = ros2.popen('launch', 'primary_controller', 'ros2_control.launch.py',
                          'trajectory_controller:=true', 'namespace:=wired', env=env)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('wiring_probe', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = []
    node.create_subscription(
        String, '/wired/primary_controller/robot_description', lambda m: got.append(m.data),
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                   reliability=ReliabilityPolicy.RELIABLE))
    try:
        launched.wait_for(r'streaming .*/wired/effort_controller/commands')
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.2)
        assert got and block.SYSTEM_NAME in got[0] and '<ros2_control' in got[0]
        topics = dict(node.get_topic_names_and_types())
        assert '/wired/joint_trajectory_controller/joint_trajectory' in topics
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        code = launched.stop()
    assert code == 0, launched.output
    runs = _records(record)
    (manager,) = [r for name, r in runs.items() if name.startswith('ros2_control_node')]
    argv = manager['argv']
    assert manager['LD_PRELOAD'] == '/lib/preloaded.so'
    assert 'robot_description:=primary_controller/robot_description' in argv
    assert '__ns:=/wired' in argv
    params = yaml.safe_load(open(argv[argv.index('--params-file') + 1]))
    assert params['/**/controller_manager']['ros__parameters']['update_rate'] == 1000
    spawned = sorted(r['argv'] for name, r in runs.items() if name.startswith('spawner'))
    assert [a[:2] for a in spawned] == [['joint_state_broadcaster', 'effort_controller'],
                                        ['joint_trajectory_controller', '--inactive']]
    for argv in spawned:
        assert argv[argv.index('--controller-manager') + 1] == '/wired/controller_manager'
        assert os.path.samefile(argv[argv.index('--param-file') + 1],
                                manager['argv'][manager['argv'].index('--params-file') + 1])
