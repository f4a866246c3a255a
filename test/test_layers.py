# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The folders are the layers: what each may import, checked on the source and by importing.

core/ is numpy (and the standard library) only; recording/ has no rclpy either, nor has sim/
(numpy and MuJoCo), nor control/ (the controller's decisions: numpy, PyYAML, xacro); nothing
imports a layer above it (core < recording < sim < control < ros < review). Read from the source
with `ast`, and confirmed by importing every core, recording, sim and control module in a
process where rclpy and every ROS message package cannot load.
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'primary_controller'
LAYERS = ('core', 'recording', 'sim', 'control', 'ros', 'review')       # low to high
THIRD_PARTY = {
    'core': {'numpy'},
    'recording': {'numpy', 'yaml', 'mcap', 'ament_index_python'},
    'sim': {'numpy', 'mujoco'},
    'control': {'numpy', 'yaml', 'mcap', 'ament_index_python', 'xacro'},
}
STDLIB = set(sys.stdlib_module_names)


def imports(source, module):
    """
    Return the absolute names of the modules a source imports, lazy imports too.

    Relative imports are resolved against the dotted module name.
    """
    out = set()
    package = module.split('.')[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            name = '.'.join(base + ([node.module] if node.module else []))
            out.add(name)
            if node.module is None:
                out.update(f'{name}.{alias.name}' for alias in node.names)
    return out


def modules():
    for path in sorted(PACKAGE.rglob('*.py')):
        rel = path.relative_to(PACKAGE.parent).with_suffix('')
        yield '.'.join(rel.parts).removesuffix('.__init__'), path


def layer_of(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def violations(module, names):
    """Return what module may not import, by its layer's rules."""
    layer = layer_of(module)
    bad = []
    for name in sorted(names):
        top = name.split('.')[0]
        if top == 'primary_controller':
            other = layer_of(name)
            if layer and other and LAYERS.index(other) > LAYERS.index(layer):
                bad.append(f'{name} (layer {other} is above {layer})')
        elif layer in THIRD_PARTY and top not in STDLIB and top not in THIRD_PARTY[layer]:
            bad.append(name)
    return bad


def test_the_checker_finds_what_it_guards_against():
    """
    A core module importing rclpy, a ROS message package or the ros layer is caught.

    Its numpy and its relative imports of core are not.
    """
    source = ('import numpy as np\nfrom .errors import ModelError\nfrom ..ros import stream\n'
              'def f():\n    import rclpy\n    from std_msgs.msg import String\n')
    names = imports(source, 'primary_controller.core.planner')
    assert 'primary_controller.core.errors' in names and 'rclpy' in names
    assert violations('primary_controller.core.planner', names) == [
        'primary_controller.ros (layer ros is above core)', 'rclpy', 'std_msgs.msg']


@pytest.mark.parametrize('module, path', list(modules()), ids=lambda v: str(v))
def test_each_module_imports_only_what_its_layer_may(module, path):
    assert violations(module, imports(path.read_text(), module)) == []


def test_core_recording_sim_and_control_import_without_rclpy():
    """
    Every module of core/, recording/, sim/ and control/ imports in a process where rclpy cannot.

    Nor can any ROS message package.
    """
    names = [m for m, _ in modules() if layer_of(m) in ('core', 'recording', 'sim', 'control')]
    assert len(names) > 12 and any(layer_of(m) == 'control' for m in names)
    program = (
        'import sys, importlib\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] in ("rclpy", "rcl_interfaces", "builtin_interfaces") or '
        'name.split(".")[0].endswith("_msgs"):\n'
        '            raise ImportError("blocked: " + name)\n'
        'sys.meta_path.insert(0, Block())\n'
        f'for name in {names!r}:\n'
        '    importlib.import_module(name)\n'
        'print("ok")\n')
    result = subprocess.run([sys.executable, '-c', program], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == 'ok', result.stderr
