# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Helpers of the launch-file tests: the files' syntax trees, and `ros2` from the Jazzy wheels.

test_launch_files.py reads the launch files (launch/*.launch.py) from their syntax tree;
test_ros2_launch.py and test_colcon_build.py run the real `ros2 launch` / `ros2 run` /
`ros2 pkg` of the Jazzy launch / ros2cli wheels (`Ros2`, `install_ros2_wheels`).
"""
import ast
import importlib.util
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import REPO

PACKAGE = 'primary_controller'
LAUNCH_DIR = REPO / 'launch'
LAUNCH_FILES = sorted(LAUNCH_DIR.glob('*.launch.py'))
BIN = Path(sys.executable).parent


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


def _declared(tree, constants):
    return {_text(c.args[0], constants) for c in _calls(tree, 'DeclareLaunchArgument')}


# -- ros2 launch from the Jazzy wheels of ../shared --------------------------------------------
# `launch`, `launch_ros` and ros2cli are not on PyPI. Where the wheels built from their jazzy
# sources are at hand (../shared/ros2-jazzy-wheels, or PC_ROS2_WHEELS), a module fixture installs
# them into a directory of its own (pip --target, off the venv) and the tests run the real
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
        """
        Ctrl-C: SIGINT to ros2 launch's process group; its exit code (SIGKILL to it if hung).

        To the group, as a terminal's Ctrl-C: launch waits for processes that got the signal
        too; SIGINT to launch alone could leave its Shutdown event unprocessed until a child
        printed something (ros2/launch#473): a quiet demo then hung for the whole timeout.
        """
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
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
