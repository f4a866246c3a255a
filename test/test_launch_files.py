"""
The launch files (launch/*.launch.py) and the live-view files (RViz config, Foxglove layout).

`launch` and `launch_ros` are not installable in the venv (no ros-jazzy-launch* wheels on PyPI),
so the files are checked in two ways: their descriptions are built when launch_ros is
importable (a ROS 2 Jazzy install), skipped otherwise; and, always, from their syntax tree:
the executables and files they name exist, the launch API names and keywords they use are
those of Jazzy's launch / launch_ros, every LaunchConfiguration is declared, and the demo's
recorder-output gate works on the recorder's own log lines.
"""
import ast
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from conftest import REPO

PACKAGE = 'primary_controller'
LAUNCH_DIR = REPO / 'launch'
LAUNCH_FILES = sorted(LAUNCH_DIR.glob('*.launch.py'))
BIN = Path(sys.executable).parent
LAUNCH_PACKAGES = ('launch', 'launch_ros')

# The Jazzy launch / launch_ros API the files may use: (module, name) -> keyword arguments.
# From the Jazzy API docs (docs.ros.org/en/jazzy/p/launch, .../p/launch_ros) and the Jazzy
# launch tutorials; every action also takes `condition`.
_EXEC = {'name', 'cwd', 'env', 'additional_env', 'output', 'emulate_tty', 'respawn',
         'respawn_delay', 'sigterm_timeout', 'sigkill_timeout', 'prefix', 'shell', 'condition'}
JAZZY_API = {
    ('launch', 'LaunchDescription'): set(),
    ('launch.actions', 'DeclareLaunchArgument'): {'default_value', 'description', 'choices',
                                                  'condition'},
    ('launch.actions', 'IncludeLaunchDescription'): {'launch_arguments', 'condition'},
    ('launch.actions', 'LogInfo'): {'msg', 'condition'},
    ('launch.actions', 'RegisterEventHandler'): {'condition'},
    ('launch.actions', 'TimerAction'): {'period', 'actions', 'cancel_on_shutdown', 'condition'},
    ('launch.actions', 'GroupAction'): {'scoped', 'forwarding', 'launch_configurations',
                                        'condition'},
    ('launch.actions', 'ExecuteProcess'): {'cmd'} | _EXEC,
    ('launch.actions', 'OpaqueFunction'): {'function', 'args', 'kwargs', 'condition'},
    ('launch.conditions', 'IfCondition'): {'predicate_expression'},
    ('launch.event_handlers', 'OnProcessStart'): {'target_action', 'on_start'},
    ('launch.event_handlers', 'OnProcessExit'): {'target_action', 'on_exit'},
    ('launch.event_handlers', 'OnProcessIO'): {'target_action', 'on_stdin', 'on_stdout',
                                               'on_stderr'},
    ('launch.launch_description_sources', 'PythonLaunchDescriptionSource'): set(),
    ('launch.substitutions', 'LaunchConfiguration'): {'default'},
    ('launch.substitutions', 'Command'): {'command', 'on_stderr'},
    ('launch.substitutions', 'FindExecutable'): {'name'},
    ('launch.substitutions', 'PathJoinSubstitution'): set(),
    ('launch.substitutions', 'ThisLaunchFileDir'): set(),
    ('launch_ros.actions', 'Node'): {'executable', 'package', 'name', 'namespace', 'exec_name',
                                     'parameters', 'remappings', 'ros_arguments',
                                     'arguments'} | _EXEC,
    ('launch_ros.actions', 'PushROSNamespace'): {'namespace', 'condition'},
    ('launch_ros.parameter_descriptions', 'ParameterValue'): {'value_type'},
    ('launch_ros.substitutions', 'FindPackageShare'): set(),
    ('launch_ros.substitutions', 'ExecutableInPackage'): {'executable', 'package'},
}


def _tree(path):
    return ast.parse(path.read_text(encoding='utf-8'), filename=str(path))


def _constants(tree):
    """Return the module-level NAME = 'text' assignments."""
    out = {}
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name)
                and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)):
            out[node.targets[0].id] = node.value.value
    return out


def _imports(tree):
    """Return local name -> (module, name) of the `from X import Y` of launch and launch_ros."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module.split('.')[0] in LAUNCH_PACKAGES:
            for alias in node.names:
                out[alias.asname or alias.name] = (node.module, alias.name)
    return out


def _calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name) and node.func.id == name]


def _keyword(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


def _text(node, constants):
    """Return the str a Constant or a module-level str constant's Name stands for, else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.Name):
        return constants.get(node.id)
    return None


def _console_scripts():
    tree = _tree(REPO / 'setup.py')
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return {s.value.split('=')[0].strip() for s in value.elts}
    raise AssertionError('no console_scripts in setup.py')


def _interface_topics():
    """Return the topic names of docs/interfaces.md's table (services left out)."""
    topics = set()
    for line in (REPO / 'docs' / 'interfaces.md').read_text(encoding='utf-8').splitlines():
        match = re.match(r'\| `(/[^`]+)` \| `([^`]+)` \|', line)
        if match and '/srv/' not in match.group(2):
            topics.add(match.group(1))
    return topics


def test_the_launch_files():
    assert [p.name for p in LAUNCH_FILES] == ['controller.launch.py', 'demo.launch.py',
                                              'view.launch.py']


def _exec_depends():
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter('exec_depend')}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_named_executables_and_files_exist(path):
    """
    Every executable is a console script of ours or in a package of package.xml's exec_depend.

    Every named file is in the tree.
    """
    tree = _tree(path)
    constants = _constants(tree)
    scripts = _console_scripts()
    named = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        executable = _text(_keyword(node, 'executable'), constants)
        if executable is not None:
            package = _text(_keyword(node, 'package'), constants)
            assert package is not None, f'{path.name}:{node.lineno}: no package'
            named.append((package, executable))
            if package == PACKAGE:
                assert executable in scripts, f'{path.name}: {executable} is not in setup.py'
            else:
                assert package in _exec_depends(), f'{path.name}: {package} not in package.xml'
    assert named, f'{path.name} starts no executable'
    # PathJoinSubstitution([FindPackageShare(PACKAGE), 'config', 'x.yaml']): the share
    # directory mirrors the source tree (setup.py data_files), so 'config/x.yaml' must exist.
    for call in _calls(tree, 'PathJoinSubstitution'):
        (parts,) = call.args
        rel = [_text(e, constants) for e in parts.elts[1:]]
        assert None not in rel, ast.dump(call)
        assert (REPO.joinpath(*rel)).is_file(), f'{path.name}: {"/".join(rel)} missing'
    for node in ast.walk(tree):
        text = _text(node, constants)
        if text and re.fullmatch(r'[\w.-]+\.(yaml|urdf|xacro|rviz)', text):
            assert (REPO / 'config' / text).is_file(), f'{path.name}: config/{text} missing'
        if text and text.endswith('.launch.py'):
            assert (LAUNCH_DIR / text).is_file(), f'{path.name}: launch/{text} missing'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_only_jazzy_launch_api_with_its_keywords(path):
    tree = _tree(path)
    imports = _imports(tree)
    assert imports, f'{path.name} imports nothing from launch'
    for local, where in imports.items():
        assert where in JAZZY_API, f'{path.name}: {where} is not in the Jazzy API table'
        for call in _calls(tree, local):
            for keyword in call.keywords:
                assert keyword.arg in JAZZY_API[where], (
                    f'{path.name}:{call.lineno}: {where[1]}() takes no {keyword.arg}=')
    assert callable_named(tree, 'generate_launch_description')


def callable_named(tree, name):
    """Return whether the module defines a function `name` taking no argument."""
    return any(isinstance(n, ast.FunctionDef) and n.name == name and not n.args.args
               for n in tree.body)


def _declared(tree, constants):
    return {_text(c.args[0], constants) for c in _calls(tree, 'DeclareLaunchArgument')}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_arguments_declared_and_used(path):
    tree = _tree(path)
    constants = _constants(tree)
    declared = _declared(tree, constants)
    used = {_text(c.args[0], constants) for c in _calls(tree, 'LaunchConfiguration')}
    assert None not in declared | used
    assert used == declared, f'{path.name}: used {sorted(used)}, declared {sorted(declared)}'
    for call in _calls(tree, 'DeclareLaunchArgument'):
        assert _keyword(call, 'description') is not None, f'{path.name}: undocumented argument'


def test_controller_arguments():
    tree = _tree(LAUNCH_DIR / 'controller.launch.py')
    assert _declared(tree, _constants(tree)) == {'params_file', 'namespace', 'log_level'}
    doc = ast.get_docstring(tree)
    for words in ('fully qualified name', '/**/primary_controller:', '/**:',
                  '/left/primary_controller:'):
        assert words in doc


def test_demo_includes_the_controller_with_its_arguments():
    tree = _tree(LAUNCH_DIR / 'demo.launch.py')
    assert _declared(tree, _constants(tree)) == {'namespace', 'output_dir', 'split', 'log_level',
                                                 'request_delay'}
    controller = _tree(LAUNCH_DIR / 'controller.launch.py')
    accepted = _declared(controller, _constants(controller))
    (include,) = _calls(tree, 'IncludeLaunchDescription')
    given = _keyword(include, 'launch_arguments').func.value
    assert {k.value for k in given.keys} <= accepted
    # Each one is passed on as the demo's own argument of that name (the namespace was '',
    # whatever namespace:= said), never a constant.
    for key, value in zip(given.keys, given.values):
        assert isinstance(value, ast.Call) and value.func.id == 'LaunchConfiguration'
        assert value.args[0].value == key.value


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_in_the_namespace_keeping_its_name(path):
    """Every Node gets namespace=LaunchConfiguration('namespace') and no name= of its own."""
    tree = _tree(path)
    nodes = _calls(tree, 'Node')
    assert nodes and 'namespace' in _declared(tree, _constants(tree))
    for call in nodes:
        namespace = _keyword(call, 'namespace')
        assert namespace is not None, f'{path.name}:{call.lineno}: no namespace'
        if isinstance(namespace, ast.Name):   # namespace = LaunchConfiguration('namespace')
            (namespace,) = [n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                            and getattr(n.targets[0], 'id', None) == namespace.id]
        if isinstance(namespace, ast.Call) and isinstance(namespace.func, ast.Attribute):
            assert namespace.func.attr == 'perform'   # LaunchConfiguration(...).perform(context)
            namespace = namespace.func.value
        assert isinstance(namespace, ast.Call), ast.dump(namespace)
        assert namespace.func.id == 'LaunchConfiguration' and namespace.args[0].value == (
            'namespace'), f'{path.name}:{call.lineno}'
        # The installed params files are keyed by the node names of the executables.
        assert _keyword(call, 'name') is None, f'{path.name}:{call.lineno}: renamed node'


def rcl_key_matches(key, fqn):
    """
    Return whether a params file's node key applies to the node fqn, as rcl_yaml_param_parser.

    A key without a leading '/' is absolute ('primary_controller' is '/primary_controller');
    '*' stands for one name token, '**' for any number of them (none included).
    """
    pattern = '/'.join({'*': '[^/]+', '**': '.*'}.get(part, re.escape(part))
                       for part in key.strip('/').split('/'))
    pattern = pattern.replace('.*/', '(?:.*/)?')   # '/**/name' matches '/name' too
    return re.fullmatch(pattern, fqn.strip('/')) is not None


def test_rcl_key_matching():
    assert rcl_key_matches('primary_controller', '/primary_controller')
    assert not rcl_key_matches('primary_controller', '/left/primary_controller')
    for key in ('/**/primary_controller', '/**', '/left/primary_controller',
                '/*/primary_controller'):
        assert rcl_key_matches(key, '/left/primary_controller'), key
    assert rcl_key_matches('/**/primary_controller', '/primary_controller')
    assert not rcl_key_matches('/**/primary_controller', '/left/primary_controller_stream')
    assert not rcl_key_matches('/right/primary_controller', '/left/primary_controller')


# The node names of our executables (what the installed params files are keyed by).
NODE_NAMES = {'controller_node': 'primary_controller', 'recorder_node': 'mcap_recorder',
              'plant_node': 'plant'}


def _installed_params_files(tree, constants):
    """Yield (executable, config file name) of every installed params file a Node gets."""
    defaults = {_text(c.args[0], constants): _keyword(c, 'default_value')
                for c in _calls(tree, 'DeclareLaunchArgument')}
    for call in _calls(tree, 'Node'):
        executable = _text(_keyword(call, 'executable'), constants)
        parameters = _keyword(call, 'parameters')
        for item in (parameters.elts if parameters is not None else []):
            if isinstance(item, ast.Name):   # params_file = LaunchConfiguration('params_file')
                (item,) = [n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                           and getattr(n.targets[0], 'id', None) == item.id]
            if isinstance(item, ast.Call) and item.func.id == 'LaunchConfiguration':
                item = defaults[item.args[0].value]
            if isinstance(item, ast.Call) and item.func.id == 'PathJoinSubstitution':
                parts = [_text(e, constants) for e in item.args[0].elts[1:]]
                assert parts[0] == 'config', parts
                yield executable, parts[-1]


@pytest.mark.parametrize('namespace', ['', '/left', '/left/arm'])
def test_installed_params_files_apply_in_the_namespace(namespace):
    """
    Every installed params file a launch file passes has a key for the node in the namespace.

    The files are passed as they are and the nodes keep their names, so the files' own keys
    (/**/primary_controller, ...) must match /NAMESPACE/NODE; a file that matches nothing is
    silently ignored by rcl and the node runs on its defaults.
    """
    passed = []
    for path in LAUNCH_FILES:
        tree = _tree(path)
        passed += list(_installed_params_files(tree, _constants(tree)))
    assert {e for e, _ in passed} == {'controller_node', 'recorder_node'}, passed
    for executable, name in passed:
        keys = list(yaml.safe_load((REPO / 'config' / name).read_text()))
        fqn = f'{namespace}/{NODE_NAMES[executable]}'
        assert any(rcl_key_matches(k, fqn) for k in keys), (name, keys, fqn)


def _demo_helpers():
    """Compile RecorderWatch and its constants out of demo.launch.py (no launch needed)."""
    tree = _tree(LAUNCH_DIR / 'demo.launch.py')
    wanted = ('RecorderWatch', 'RUN_TOPICS', 'SUBSCRIBED', 'PAPER_REQUEST', 'absolute_namespace')
    body = [n for n in tree.body
            if isinstance(n, (ast.ClassDef, ast.FunctionDef)) and n.name in wanted
            or isinstance(n, ast.Assign) and getattr(n.targets[0], 'id', None) in wanted]
    names = {'re': re}
    exec(compile(ast.Module(body=body, type_ignores=[]), 'demo.launch.py', 'exec'), names)
    return names


def _recorder_line(topic, type_name):
    """Return the recorder's log line for a subscription (as its f-string writes it)."""
    return (f'[INFO] [1797210732.916709917] [mcap_recorder]: subscribed to {topic} '
            f'[{type_name}] (reliable, volatile, depth 10000)\n')


def test_demo_gate_opens_once_on_the_recorder_subscriptions():
    helpers = _demo_helpers()
    source = (REPO / 'primary_controller' / 'ros' / 'recorder_node.py').read_text()
    assert "f'subscribed to {name} [{type_name}]" in source, 'the recorder log line changed'
    assert {'/' + t for t in helpers['RUN_TOPICS']} <= _interface_topics()
    text = ''.join([
        '[INFO] [1.0] [mcap_recorder]: recording joint_states, robot_description into out\n',
        _recorder_line('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
        _recorder_line('/primary_controller/joint_states', 'sensor_msgs/msg/JointState'),
        _recorder_line('/primary_controller/dynamics', 'trajectory_msgs/msg/JointTrajectory'),
        _recorder_line('/primary_controller/robot_description', 'std_msgs/msg/String'),
        _recorder_line('/primary_controller/planned_path', 'nav_msgs/msg/Path'),
        _recorder_line('/primary_controller/model_parameters', 'std_msgs/msg/String'),
    ])
    last = text.index('planned_path')
    for size in (1, 7, 64, len(text)):   # any split of the output into chunks
        watch = helpers['RecorderWatch']()
        opened = [end for end in range(size, len(text) + size, size)
                  if watch.feed(text[end - size:end])]
        assert len(opened) == 1
        assert opened[0] > last   # only once the planned path's line is complete
    watch = helpers['RecorderWatch']()
    assert not watch.feed(text.replace('/primary_controller/dynamics', '/other'))
    # Lines of stdout and stderr are read apart: a partial line of one does not glue to the other.
    watch = helpers['RecorderWatch']()
    line = _recorder_line('/primary_controller/joint_states', 'sensor_msgs/msg/JointState')
    assert not watch.feed(line[:30], 'stderr')
    assert not watch.feed('unrelated stdout\n', 'stdout')
    watch.feed(line[30:], 'stderr')
    assert '/primary_controller/joint_states' not in watch.missing
    # A ros2_control bring-up's /joint_states is not the controller's.
    watch = helpers['RecorderWatch']()
    assert not watch.feed(text.replace('/primary_controller/joint_states', '/joint_states'))
    # In a namespace: its topics, not the root's.
    for namespace in ('left', '/left', '/left/'):
        watch = helpers['RecorderWatch'](namespace)
        assert not watch.feed(text)
        assert watch.feed(text.replace(' /primary_controller/', ' /left/primary_controller/'))
    assert helpers['absolute_namespace']('') == helpers['absolute_namespace']('/') == ''


def test_demo_request_is_the_paper_case():
    from primary_controller.review.demo_run import REQUEST
    request = _demo_helpers()['PAPER_REQUEST']
    assert request[:request.index('--timeout')] == REQUEST


def test_launch_files_lint():
    """Lint the launch files: `make lint` covers primary_controller/, test/ and scripts/ only."""
    flake8 = subprocess.run([str(BIN / 'flake8'), str(LAUNCH_DIR)], capture_output=True,
                            text=True, cwd=REPO)
    assert flake8.returncode == 0, flake8.stdout + flake8.stderr
    pep257 = subprocess.run([str(BIN / 'ament_pep257'), str(LAUNCH_DIR)], capture_output=True,
                            text=True, cwd=REPO)
    assert pep257.returncode == 0, pep257.stdout + pep257.stderr


# -- the launch files run: ros2 launch from the Jazzy wheels of ../shared ----------------------
# `launch`, `launch_ros` and ros2cli are not on PyPI. Where the wheels built from their jazzy
# sources are at hand (../shared/ros2-jazzy-wheels, or PC_ROS2_WHEELS), a module fixture installs
# them into a directory of its own (pip --target, off the venv) and the tests below run the real
# `ros2 launch` / `ros2 run` / `ros2 pkg` on the package; elsewhere they skip, saying why.
WHEELS = Path(os.environ.get('PC_ROS2_WHEELS', REPO.parent / 'shared' / 'ros2-jazzy-wheels'))
EDITABLE_PREFIX = REPO / 'resource' / 'editable_prefix'


class Ros2:
    """The `ros2` command of the wheels installed in target, in an environment of its own."""

    def __init__(self, target, prefixes):
        self.target = target
        self.env = dict(os.environ)
        self.env['PYTHONPATH'] = os.pathsep.join(
            [str(target)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p])
        self.env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(p) for p in prefixes]
                                                        + [sys.prefix])
        # our console scripts and xacro (the venv), the wheels' ros2
        self.env['PATH'] = os.pathsep.join([str(BIN), str(target / 'bin'),
                                            os.environ.get('PATH', '')])
        self.env['PYTHONUNBUFFERED'] = '1'

    def command(self, *args):
        return [sys.executable, str(self.target / 'bin' / 'ros2'), *map(str, args)]

    def run(self, *args, timeout=120, env=None, cwd=None):
        return subprocess.run(self.command(*args), env=env or self.env, cwd=cwd,
                              capture_output=True, text=True, timeout=timeout)

    def popen(self, *args, env=None, cwd=None):
        return Launched(subprocess.Popen(
            self.command(*args), env=env or self.env, cwd=cwd, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, start_new_session=True))


class Launched:
    """A `ros2 launch` process whose output is read as it comes, stopped with SIGINT."""

    def __init__(self, process):
        self.process = process
        self.lines = []
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    @property
    def output(self):
        return ''.join(self.lines)

    def wait_for(self, pattern, timeout=120.0):
        """
        Return the match of pattern in the output, once there.

        Fail after timeout s, when launch has ended, or when one of its processes died.
        """
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                output = self.output
                match = re.search(pattern, output)
                if match:
                    return match
                left = deadline - time.monotonic()
                ended = self.process.poll() is not None and not self._reader.is_alive()
                if left <= 0 or ended or 'process has died' in output:
                    pytest.fail(f'no {pattern!r} in the launch output:\n{output}')
                self._changed.wait(min(left, 0.5))

    def stop(self, timeout=30.0):
        """SIGINT (Ctrl-C) to ros2 launch; return its exit code (SIGKILL to its group if hung)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            code = self.process.wait()
        self._reader.join(10)
        return code


def install_ros2_wheels(target):
    """Install the Jazzy launch / ros2cli wheels into target, or skip the calling test."""
    wheels = sorted(WHEELS.glob('*.whl'))
    if not wheels:
        pytest.skip(f'no ROS 2 Jazzy launch / ros2cli wheels in {WHEELS} (not on PyPI; a '
                    'ROS 2 Jazzy install has the real packages)')
    pip = [sys.executable, '-m', 'pip', 'install', '-q', '--disable-pip-version-check',
           '--target', str(target)]
    subprocess.run(pip + ['--no-deps'] + [str(w) for w in wheels], check=True,
                   capture_output=True)
    # Their PyPI dependencies the venv lacks (the wheels' README; psutil: ros2 node list).
    missing = [name for module, name in (('osrf_pycommon', 'osrf-pycommon'),
                                         ('importlib_metadata', 'importlib-metadata'),
                                         ('psutil', 'psutil'))
               if importlib.util.find_spec(module) is None]
    if missing:
        out = subprocess.run(pip + missing, capture_output=True, text=True)
        if out.returncode != 0:
            pytest.skip(f'pip could not install {missing} for the wheels: {out.stderr[-300:]}')
    return target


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
# A stand-in of {package}'s {executable} for test_launch_files.py: starts a node as the real one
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


# -- live view: RViz config and Foxglove layout ------------------------------------------------
def _strings(value):
    """Yield every str in a parsed JSON / YAML document, dict keys included."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield key
            yield from _strings(item)
    elif isinstance(value, list):
        for item in value:
            yield from _strings(item)
    elif isinstance(value, str):
        yield value


def _topic_of(path):
    """Return the topic of a Foxglove message path ('/a/b.points[1].effort[0]' -> '/a/b')."""
    return re.match(r'(/[\w/]+)', path).group(1)


def _mosaic_leaves(node):
    if isinstance(node, str):
        return [node]
    return _mosaic_leaves(node['first']) + _mosaic_leaves(node['second'])


def test_foxglove_layout():
    layout = json.loads((REPO / 'docs' / 'foxglove_layout.json').read_text(encoding='utf-8'))
    panels = layout['configById']
    for key in ('layout', 'globalVariables', 'userNodes', 'playbackConfig'):
        assert key in layout
    leaves = _mosaic_leaves(layout['layout'])
    assert sorted(leaves) == sorted(panels) and len(set(leaves)) == len(leaves)
    assert {p.split('!')[0] for p in panels} == {'Plot', '3D'}
    topics = {_topic_of(s) for s in _strings(panels) if s.startswith('/')}
    assert topics, 'the layout names no topic'
    assert topics <= _interface_topics(), sorted(topics - _interface_topics())
    # Per joint, Q and its four terms: points[0..4].effort[j] of the dynamics, by header stamp.
    for j in (0, 1):
        paths = panels[f'Plot!torque{j + 1}']['paths']
        assert [p['value'] for p in paths] == [
            f'/primary_controller/dynamics.points[{k}].effort[{j}]' for k in range(5)]
        assert {p['timestampMethod'] for p in paths} == {'headerStamp'}
    positions = [p['value'] for p in panels['Plot!positions']['paths']]
    assert positions == ['/primary_controller/joint_states.position[0]',
                         '/primary_controller/joint_states.position[1]']
    urdf = panels['3D!arm']['topics']['/primary_controller/robot_description']
    assert urdf['controlMode'] == 'jointStates'
    assert urdf['jointStatesTopic'] == '/primary_controller/joint_states'
    # Nothing a ros2_control bring-up owns (its /joint_states, /robot_description).
    assert not topics & {'/joint_states', '/robot_description'}


def _rviz_topics(value):
    """Yield the topic names of an RViz config: the Value of every '... Topic' mapping."""
    if isinstance(value, dict):
        for key, item in value.items():
            if 'Topic' in key and isinstance(item, dict) and 'Value' in item:
                yield item['Value'], item
            else:
                yield from _rviz_topics(item)
    elif isinstance(value, list):
        for item in value:
            yield from _rviz_topics(item)


def test_rviz_config():
    rviz = yaml.safe_load((REPO / 'config' / 'primary_controller.rviz').read_text())
    manager = rviz['Visualization Manager']
    base = yaml.safe_load((REPO / 'config' / 'paper_2dof.yaml').read_text())
    (parameters,) = [v['ros__parameters'] for k, v in base.items()
                     if k.rsplit('/', 1)[-1] == PACKAGE]
    assert manager['Global Options']['Fixed Frame'] == parameters['base_link']
    classes = {d['Class'] for d in manager['Displays']}
    assert {'rviz_default_plugins/RobotModel', 'rviz_default_plugins/TF',
            'rviz_default_plugins/Path'} <= classes
    topics = dict(_rviz_topics(manager['Displays']))
    assert set(topics) == {'/primary_controller/robot_description',
                           '/primary_controller/planned_path'}
    assert set(topics) <= _interface_topics()
    # view.launch.py remaps exactly these into its namespace.
    view = _tree(LAUNCH_DIR / 'view.launch.py')
    (rviz_topics,) = [n.value for n in view.body if isinstance(n, ast.Assign)
                      and n.targets[0].id == 'RVIZ_TOPICS']
    assert {'/' + e.value for e in rviz_topics.elts} == set(topics)
    for qos in topics.values():   # both are transient local: RViz may start after them
        assert qos['Durability Policy'] == 'Transient Local'
        assert qos['Reliability Policy'] == 'Reliable'


def test_live_view_doc_names_existing_files():
    text = (REPO / 'docs' / 'live_view.md').read_text(encoding='utf-8')
    named = set(re.findall(r'\b((?:config|docs|launch)/[\w./-]+\.(?:rviz|json|yaml|urdf|py))',
                           text))
    assert {'config/primary_controller.rviz', 'docs/foxglove_layout.json'} <= named
    for rel in named:
        assert (REPO / rel).is_file(), rel
