# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The launch files run: the real `ros2 launch` / `ros2 run` / `ros2 pkg` of the Jazzy wheels.

From ../shared/ros2-jazzy-wheels (launch_support.install_ros2_wheels; skipped without them):
each description builds and shows its arguments, the demo runs in the namespace given, the
view follows the controller (stand-ins of robot_state_publisher and rviz2), and ros2 finds
the package through resource/editable_prefix. The launch files' syntax-tree checks:
test_launch_files.py.
"""
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from conftest import REPO
from launch_support import (
    _console_scripts, _constants, _declared, _tree, EDITABLE_PREFIX, install_ros2_wheels,
    LAUNCH_FILES, PACKAGE, Ros2,
)


@pytest.fixture(scope='module')
def ros2(tmp_path_factory):
    """Return the wheels' `ros2` with the package found through resource/editable_prefix."""
    target = install_ros2_wheels(tmp_path_factory.mktemp('ros2_wheels'))
    return Ros2(target, [EDITABLE_PREFIX])


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_descriptions_build(ros2, path):
    """launch_ros loads each file; `ros2 launch --show-args` lists what the file declares."""
    code = ('import json, sys, importlib.util, launch\n'
            'spec = importlib.util.spec_from_file_location("f", sys.argv[1])\n'
            'module = importlib.util.module_from_spec(spec); spec.loader.exec_module(module)\n'
            'd = module.generate_launch_description()\n'
            'assert isinstance(d, launch.LaunchDescription)\n'
            'print(json.dumps([a.name for a in d.get_launch_arguments()]))\n')
    out = subprocess.run([sys.executable, '-c', code, str(path)], env=ros2.env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    tree = _tree(path)
    assert _declared(tree, _constants(tree)) <= set(json.loads(out.stdout))
    shown = ros2.run('launch', '--show-args', PACKAGE, path.name)
    assert shown.returncode == 0, shown.stdout + shown.stderr
    for name in _declared(tree, _constants(tree)):
        assert f"'{name}':" in shown.stdout, shown.stdout


def _wildcard_params(tmp_path, **values):
    """Return a copy of the installed paper_2dof.yaml under the key /**/primary_controller."""
    document = yaml.safe_load((REPO / 'config' / 'paper_2dof.yaml').read_text())
    (parameters,) = [v['ros__parameters'] for k, v in document.items()
                     if k.rsplit('/', 1)[-1] == PACKAGE]
    parameters.update(values)
    path = tmp_path / 'wildcard.yaml'
    path.write_text(yaml.safe_dump({f'/**/{PACKAGE}': {'ros__parameters': parameters}}))
    return path


def _mcap_topics(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        return {c.topic for c in make_reader(f).get_summary().channels.values()}


@pytest.mark.timeout(300)
def test_demo_runs_in_the_namespace_given(ros2, tmp_path):
    """
    ros2 launch primary_controller demo.launch.py namespace:=left: every node in /left.

    The controller gets the params_file given to the demo (a /**/primary_controller key, at
    500 Hz: the request's 1.15 s are 576 samples, not 1151), the recorder records /left's
    topics, the request goes to /left/primary_controller/plan_trajectory and is accepted.
    Before the fix the namespace was '' whatever namespace:= said.
    """
    out = tmp_path / 'runs'
    params = _wildcard_params(tmp_path, rate_hz=500.0)
    demo = ros2.popen('launch', PACKAGE, 'demo.launch.py', 'namespace:=left',
                      f'output_dir:={out}', f'params_file:={params}', cwd=tmp_path)
    try:
        demo.wait_for(r'plan_trajectory exited with code \d+', timeout=180)
        assert 'plan_trajectory exited with code 0' in demo.output, demo.output
        assert re.search(r'accepted: 576 samples', demo.output), demo.output
        closed = demo.wait_for(r'closed run file (\S+) \((\d+) messages\)', timeout=60)
        wanted = {'/left/primary_controller', '/left/primary_controller_stream',
                  '/left/mcap_recorder'}
        listed = set()
        for _ in range(5):   # discovery on a loaded machine: a node may come in a later look
            nodes = ros2.run('node', 'list', '--no-daemon', '--spin-time', '3')
            listed |= set(nodes.stdout.split())
            if wanted <= listed:
                break
    finally:
        code = demo.stop()
    assert code == 0, demo.output
    assert wanted <= listed, (listed, nodes.stderr)
    assert not {'/primary_controller', '/primary_controller_stream', '/mcap_recorder'} & listed
    # Each node logs under its namespace.name (the request's client prints, does not log: its
    # call reached /left/primary_controller/plan_trajectory, it was accepted).
    for logger in ('left.primary_controller', 'left.primary_controller_stream',
                   'left.mcap_recorder'):
        assert f'[{logger}]:' in demo.output, logger
    assert 'subscribed to /left/primary_controller/joint_states' in demo.output
    topics = _mcap_topics(closed.group(1))
    assert {'/left/primary_controller/joint_states', '/left/primary_controller/dynamics',
            '/left/primary_controller/planned_path',
            '/left/primary_controller/robot_description'} <= topics, topics
    assert not any(t.startswith('/primary_controller/') for t in topics), topics


FAKE_NODE = """#!{python}
# A stand-in of {package}'s {executable} for test_ros2_launch.py: starts a node as the real one
# does (its name, the launch's arguments), reports what it was given and what it received.
import json, os, sys, time
import xml.etree.ElementTree as ET
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String

rclpy.init(args=sys.argv)
node = rclpy.create_node({node!r}, automatically_declare_parameters_from_overrides=True)
argv = rclpy.utilities.remove_ros_args(sys.argv)[1:]
report = {{'node': node.get_fully_qualified_name(), 'argv': argv,
          'parameters': {{n: p.value for n, p in node._parameters.items()}}, 'topics': {{}}}}
got = {{}}
if {executable!r} == 'robot_state_publisher':
    wanted = {{'joint_states': JointState}}
    report['topics'] = {{'joint_states': node.resolve_topic_name('joint_states')}}
else:   # rviz2: the topics of its displays in the -d configuration
    import yaml
    with open(argv[argv.index('-d') + 1]) as f:
        displays = yaml.safe_load(f)['Visualization Manager']['Displays']
    report['topics'] = {{d[k]['Value']: node.resolve_topic_name(d[k]['Value'])
                        for d in displays for k in d if k.endswith('Topic')}}
    wanted = {{d['Description Topic']['Value']: String for d in displays
              if 'Description Topic' in d}}
for name, kind in wanted.items():
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL if kind is String
                     else DurabilityPolicy.VOLATILE)
    node.create_subscription(kind, name, lambda msg, n=name: got.setdefault(n, msg), qos)
deadline = time.monotonic() + 60
while len(got) < len(wanted) and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.1)
report['received'] = {{n: (list(m.name) if isinstance(m, JointState)
                          else [j.get('name') for j in ET.fromstring(m.data).iter('joint')])
                      for n, m in got.items()}}
with open(os.path.join(os.environ['FAKE_REPORTS'], {executable!r} + '.json'), 'w') as f:
    json.dump(report, f)
"""


def _fake_prefix(root):
    """Return an ament prefix with stand-ins of robot_state_publisher and rviz2."""
    for package, executable, node in (('robot_state_publisher', 'robot_state_publisher',
                                       'robot_state_publisher'), ('rviz2', 'rviz2', 'rviz')):
        marker = root / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text('')
        (root / 'share' / package).mkdir(parents=True, exist_ok=True)
        exe = root / 'lib' / package / executable
        exe.parent.mkdir(parents=True, exist_ok=True)
        exe.write_text(FAKE_NODE.format(python=sys.executable, package=package,
                                        executable=executable, node=node))
        exe.chmod(0o755)
    return root


@pytest.mark.timeout(300)
@pytest.mark.parametrize('namespace', ['', 'left'])
def test_view_follows_the_controller(ros2, tmp_path, namespace):
    """
    view.launch.py next to controller.launch.py, in the root and in /left.

    robot_state_publisher and rviz2 are stand-ins (not installable here) that start their node
    from the launch's command line as the real ones do: robot_state_publisher gets the URDF as
    its robot_description string parameter and receives the controller's joint states on its
    remapped joint_states; RViz's configuration topics resolve to the controller's
    ~/robot_description (the URDF received, transient local) in the namespace.
    """
    fake = _fake_prefix(tmp_path / 'fake_prefix')
    reports = tmp_path / 'reports'
    reports.mkdir()
    env = dict(ros2.env, FAKE_REPORTS=str(reports),
               AMENT_PREFIX_PATH=os.pathsep.join([str(fake), ros2.env['AMENT_PREFIX_PATH']]))
    ns = f'/{namespace}' if namespace else ''
    given = [f'namespace:={namespace}'] if namespace else []   # '': the default
    controller = ros2.popen('launch', PACKAGE, 'controller.launch.py', *given, env=env,
                            cwd=tmp_path)
    try:
        controller.wait_for(r'stream process pid \d+', timeout=120)
        view = ros2.run('launch', PACKAGE, 'view.launch.py', *given, env=env, cwd=tmp_path,
                        timeout=180)
    finally:
        code = controller.stop()
    assert view.returncode == 0, view.stdout + view.stderr
    assert code == 0, controller.output
    rsp = json.loads((reports / 'robot_state_publisher.json').read_text())
    rviz = json.loads((reports / 'rviz2.json').read_text())
    assert rsp['node'] == f'{ns}/robot_state_publisher' and rviz['node'] == f'{ns}/rviz'
    assert rsp['topics'] == {'joint_states': f'{ns}/primary_controller/joint_states'}
    assert rsp['received'] == {'joint_states': ['joint1', 'joint2']}
    urdf = ET.fromstring(rsp['parameters']['robot_description'])
    paper = ET.parse(REPO / 'config' / 'paper_2dof.urdf').getroot()
    assert [j.get('name') for j in urdf.iter('joint')] == [
        j.get('name') for j in paper.iter('joint')]
    assert rviz['argv'][0] == '-d' and Path(rviz['argv'][1]).samefile(
        REPO / 'config' / 'primary_controller.rviz')
    assert rviz['topics'] == {f'/{PACKAGE}/{t}': f'{ns}/{PACKAGE}/{t}'
                              for t in ('robot_description', 'planned_path')}
    assert rviz['received'] == {'/primary_controller/robot_description': [
        j.get('name') for j in paper.iter('joint')]}


def test_ros2_finds_the_package_through_the_editable_prefix(ros2, tmp_path):
    """The README's editable route: ros2 pkg / ros2 run resolve primary_controller."""
    prefix = ros2.run('pkg', 'prefix', PACKAGE)
    assert prefix.returncode == 0 and Path(prefix.stdout.strip()) == EDITABLE_PREFIX, (
        prefix.stdout + prefix.stderr)
    executables = ros2.run('pkg', 'executables', PACKAGE)
    assert {f'{PACKAGE} {name}' for name in _console_scripts()} <= set(
        executables.stdout.splitlines()), executables.stdout + executables.stderr
    demo = ros2.run('run', PACKAGE, 'paper_demo', cwd=tmp_path)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    assert f'model: {EDITABLE_PREFIX}/share/{PACKAGE}/config/paper_2dof.urdf' in demo.stdout
    # The venv alone (AMENT_PREFIX_PATH=$PWD/.venv, the route before) does not register it.
    venv_only = dict(ros2.env, AMENT_PREFIX_PATH=sys.prefix)
    before = ros2.run('pkg', 'prefix', PACKAGE, env=venv_only)
    assert before.returncode != 0 and 'Package not found' in before.stdout + before.stderr


AUTOSTART_PROBE = """
import importlib.util, sys
from launch import LaunchContext
spec = importlib.util.spec_from_file_location('controller_launch', sys.argv[1])
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
context = LaunchContext()
context.launch_configurations.update({'autostart': sys.argv[2], 'params_file': 'robot.yaml',
                                      'namespace': '', 'log_level': 'info'})
(node,) = module._controller(context)
given = node._Node__parameters[1:]        # launch_ros keeps them in order, keys as substitutions
print(repr([{''.join(part.text for part in key): value for key, value in d.items()}
            for d in given]))
"""


@pytest.mark.parametrize('given, after', [
    ('', '[]'), ('false', "[{'autostart': False}]"), ('true', "[{'autostart': True}]")])
def test_autostart_overrides_the_params_file_only_when_given(ros2, given, after):
    """controller.launch.py autostart:='' (the default) leaves a file's 'autostart: false'."""
    probe = subprocess.run([sys.executable, '-c', AUTOSTART_PROBE,
                            str(REPO / 'launch' / 'controller.launch.py'), given],
                           env=ros2.env, capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == after, probe.stdout
