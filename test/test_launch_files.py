# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The launch files (launch/*.launch.py) from their syntax tree, and the live-view files.

`launch` and `launch_ros` are not installable in the venv (no ros-jazzy-launch* wheels on PyPI):
here the files are read from their syntax tree, always: the executables and files they name
exist, the launch API names and keywords they use are those of Jazzy's launch / launch_ros,
every LaunchConfiguration is declared, and the demo's recorder-output gate works on the
recorder's own log lines; and the live-view files (RViz config, Foxglove layout) name the
controller's topics. The files run by the real `ros2 launch` of the Jazzy wheels (skipped
without them): test_ros2_launch.py.
"""
import ast
import json
import re
import subprocess
import xml.etree.ElementTree as ET

import pytest
import yaml

from conftest import REPO
from launch_support import (
    _calls, _console_scripts, _constants, _declared, _keyword, _text, _tree, BIN, LAUNCH_DIR,
    LAUNCH_FILES, PACKAGE,
)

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


def _imports(tree):
    """Return local name -> (module, name) of the `from X import Y` of launch and launch_ros."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module.split('.')[0] in LAUNCH_PACKAGES:
            for alias in node.names:
                out[alias.asname or alias.name] = (node.module, alias.name)
    return out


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
                                              'ros2_control.launch.py', 'view.launch.py']


def _exec_depends():
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter('exec_depend')}


# The packages of ros2_control.launch.py, left out of package.xml on purpose: the bring-up is
# for those who have ros2_control (a Jazzy install: ros-jazzy-ros2-control and
# ros-jazzy-ros2-controllers; here: make ros2-control), and rosdep should not install the C++
# stack for everyone else. The launch file's docstring says so.
OPTIONAL_EXEC = {'ros2_control.launch.py': {'controller_manager'}}
# Files a launch file writes at launch time (not in config/): the bring-up's generated YAML.
WRITTEN = {'ros2_control.launch.py': {'primary_controller.yaml', 'controller_manager.yaml'}}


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
                assert package in _exec_depends() | OPTIONAL_EXEC.get(path.name, set()), (
                    f'{path.name}: {package} not in package.xml')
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
        if (text and re.fullmatch(r'[\w.-]+\.(yaml|urdf|xacro|rviz)', text)
                and text not in WRITTEN.get(path.name, ())):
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
    assert _declared(tree, _constants(tree)) == {'params_file', 'namespace', 'log_level',
                                                 'autostart'}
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
