# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
package.xml declares only dependencies that `rosdep install` can resolve on ROS 2 Jazzy.

Every key must be a rosdep key of ros/rosdistro (rosdep/base.yaml, rosdep/python.yaml) or a ROS
package released in jazzy/distribution.yaml. The tests read the copies in test/data/rosdistro/
(cut by its extract.py at the rosdistro commit their headers name), so they run offline; where
rosdep is installed (requirements.txt), `rosdep install --simulate` itself resolves package.xml
against the same copies. What has no key (mcap, zstandard, lz4, example-robot-data) is in
requirements-pip-only.txt, not in package.xml.
"""
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from conftest import REPO

ROSDISTRO = REPO / 'test' / 'data' / 'rosdistro'
DEPENDS = ('depend', 'exec_depend', 'build_depend', 'build_export_depend', 'test_depend',
           'buildtool_depend', 'doc_depend')
# What package.xml declared before issue 20: `rosdep install --from-paths src` failed on them.
NO_RULE = ['python3-zstandard', 'python3-lz4', 'python3-mcap-pip', 'python3-pinocchio',
           'python3-mcap-ros2-support-pip', 'example-robot-data']
ROSDEP = Path(sys.executable).parent / 'rosdep'


def depend_keys(text):
    """Return every dependency key of a package.xml text, in order."""
    root = ET.fromstring(text)
    return [e.text.strip() for e in root.iter() if e.tag in DEPENDS]


def rosdep_keys():
    """Return the rosdep keys of the copied base.yaml and python.yaml."""
    keys = set()
    for name in ('base.yaml', 'python.yaml'):
        keys.update(yaml.safe_load((ROSDISTRO / name).read_text()))
    return keys


def jazzy_packages():
    """Return the ROS packages the copied jazzy distribution releases."""
    distribution = yaml.safe_load((ROSDISTRO / 'jazzy' / 'distribution.yaml').read_text())
    packages = set()
    for repo, entry in distribution['repositories'].items():
        release = entry.get('release') or {}
        packages.update(release.get('packages') or [repo])
    return packages


def unresolved(keys):
    """Return the keys that are neither a rosdep key nor a Jazzy ROS package."""
    known = rosdep_keys() | jazzy_packages()
    return [k for k in keys if k not in known]


def test_copies_name_their_rosdistro_commit():
    for path in ('base.yaml', 'python.yaml', 'index.yaml', 'jazzy/distribution.yaml'):
        head = (ROSDISTRO / path).read_text().splitlines()[0]
        assert re.search(r'ros/rosdistro .*at commit [0-9a-f]{40} ', head), (path, head)


def test_every_depend_key_resolves():
    keys = depend_keys((REPO / 'package.xml').read_text(encoding='utf-8'))
    assert keys and len(set(keys)) == len(keys), 'a key is declared twice'
    assert unresolved(keys) == []


def test_the_check_finds_keys_without_a_rule():
    """The keys package.xml had: none is in the copies (the copies hold their neighbours)."""
    assert unresolved(NO_RULE) == NO_RULE
    # The names that replaced two of them do resolve: pinocchio (a Jazzy ROS package) and
    # mcap-ros2-support (a pip rule of python.yaml, without the usual python3-...-pip form).
    assert unresolved(['pinocchio', 'mcap-ros2-support']) == []
    old = subprocess.run(['git', 'show', 'c53fd1c:package.xml'], cwd=REPO, capture_output=True,
                         text=True)
    if old.returncode == 0:   # the package.xml of before the fix, where the history has it
        assert set(NO_RULE) <= set(unresolved(depend_keys(old.stdout)))


def setup_py_fields():
    """Return the keyword arguments of setup.py's setup() call that are constants."""
    import ast
    tree = ast.parse((REPO / 'setup.py').read_text(encoding='utf-8'))
    call = next(node for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', '') == 'setup')
    return {k.arg: k.value.value for k in call.keywords if isinstance(k.value, ast.Constant)}


def test_the_maintainer_is_one_and_the_same_in_package_xml_and_setup_py():
    """One maintainer field, the same in both files, at an address that is not a placeholder."""
    root = ET.fromstring((REPO / 'package.xml').read_text(encoding='utf-8'))
    maintainers = root.findall('maintainer')
    assert len(maintainers) == 1, 'one <maintainer>'
    name, email = maintainers[0].text.strip(), maintainers[0].get('email')
    fields = setup_py_fields()
    assert (fields['maintainer'], fields['maintainer_email']) == (name, email)
    assert fields['license'] == root.findtext('license') and fields['version'] == root.findtext(
        'version')
    # RFC 2606 names (example.org, .invalid, .test, localhost) are placeholders
    domain = email.rpartition('@')[2]
    assert not re.search(r'(^|\.)(example|invalid|test|localhost)(\.|$)', domain), email


def test_package_xml_is_format_3():
    from catkin_pkg.package import parse_package
    package = parse_package(str(REPO / 'package.xml'))
    package.validate()
    assert package.package_format == 3 and package.name == 'primary_controller'
    assert package.get_build_type() == 'ament_python'


def _requirements(path):
    """Return the requirement names of a requirements file, following its -r includes."""
    names = []
    for line in path.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line.startswith('-r'):
            names += _requirements(path.parent / line[2:].strip())
        elif line:
            names.append(re.match(r'[A-Za-z0-9_.-]+', line).group(0).lower())
    return names


def test_pip_only_requirements_are_pip_only():
    """requirements-pip-only.txt: no rosdep key exists for them; the venv installs them too."""
    pip_only = _requirements(REPO / 'requirements-pip-only.txt')
    assert pip_only == ['mcap', 'zstandard', 'lz4', 'example-robot-data']
    forms = [[f'python3-{n}', f'python3-{n}-pip', n] for n in pip_only]
    assert all(unresolved(f) == f for f in forms)
    assert set(pip_only) <= set(_requirements(REPO / 'requirements.txt'))
    assert not set(pip_only) & set(depend_keys((REPO / 'package.xml').read_text()))


def rosdep_install(src, work):
    """
    Run `rosdep install --from-paths SRC --ignore-src -y` for Ubuntu noble, simulated, offline.

    rosdep reads the copies of test/data/rosdistro (its sources list, cache and index in work);
    the ament prefixes are left out of its environment (--ignore-src would skip the venv's
    rclpy and messages): every key goes through its rule, as on a machine without ROS.
    """
    if not ROSDEP.exists():
        pytest.skip(f'rosdep is not installed ({ROSDEP}; requirements.txt has it)')
    sources = work / 'sources.list.d'
    sources.mkdir(parents=True, exist_ok=True)
    (sources / '10-rosdistro-copy.list').write_text(
        ''.join(f'yaml {(ROSDISTRO / n).as_uri()}\n' for n in ('base.yaml', 'python.yaml')))
    env = dict(os.environ, ROSDEP_SOURCE_PATH=str(sources), ROS_HOME=str(work / 'ros_home'),
               ROSDISTRO_INDEX_URL=(ROSDISTRO / 'index.yaml').as_uri(), ROS_DISTRO='jazzy')
    env.pop('AMENT_PREFIX_PATH', None)
    env.pop('ROS_PACKAGE_PATH', None)
    update = subprocess.run([str(ROSDEP), 'update', '--rosdistro', 'jazzy'], env=env,
                            capture_output=True, text=True, timeout=120)
    assert update.returncode == 0, update.stdout + update.stderr
    return subprocess.run(
        [str(ROSDEP), 'install', '--from-paths', str(src), '--ignore-src', '-y', '--simulate',
         '--reinstall', '--rosdistro', 'jazzy', '--os', 'ubuntu:noble'],
        env=env, capture_output=True, text=True, timeout=120)


def installed_by(out):
    """Return the system packages of rosdep's simulated install (one per key)."""
    return re.findall(r'^\s+(?:apt-get install -y|pip3 install -U -I) (\S+)$', out.stdout,
                      re.MULTILINE)


def _rosdep_install(tmp_path, package_xml_text):
    """rosdep_install on a package made of package_xml_text alone."""
    src = tmp_path / 'src' / 'primary_controller'
    src.mkdir(parents=True, exist_ok=True)
    (src / 'package.xml').write_text(package_xml_text)
    return rosdep_install(tmp_path / 'src', tmp_path)


def test_rosdep_install_resolves_package_xml(tmp_path):
    """The README's `rosdep install --from-paths src -y --ignore-src`, simulated for noble."""
    text = (REPO / 'package.xml').read_text(encoding='utf-8')
    out = _rosdep_install(tmp_path, text)
    assert out.returncode == 0, out.stdout + out.stderr
    # One system package per key ('apt-get install -y NAME', 'pip3 install -U -I NAME').
    installed = installed_by(out)
    assert len(installed) == len(set(depend_keys(text))), out.stdout
    assert {'ros-jazzy-rclpy', 'ros-jazzy-launch-ros', 'ros-jazzy-rviz2', 'ros-jazzy-pinocchio',
            'python3-numpy', 'mujoco', 'mcap-ros2-support', 'rosbags'} <= set(installed)


def test_rosdep_install_fails_on_a_key_without_rule(tmp_path):
    text = (REPO / 'package.xml').read_text(encoding='utf-8')
    text = text.replace('<exec_depend>rclpy</exec_depend>',
                        '<exec_depend>rclpy</exec_depend><exec_depend>python3-mcap-pip'
                        '</exec_depend>')
    out = _rosdep_install(tmp_path, text)
    assert out.returncode != 0
    assert 'Cannot locate rosdep definition for [python3-mcap-pip]' in out.stdout + out.stderr


def test_rosdistro_copies_are_what_extract_cuts(tmp_path):
    """
    extract.py on a ros/rosdistro git directory gives the committed copies.

    The directory comes from PC_ROSDISTRO_GIT_DIR only (a clone of
    https://github.com/ros/rosdistro, or its .git); unset, the test skips.
    """
    git_dir = os.environ.get('PC_ROSDISTRO_GIT_DIR')
    commit = re.search(r'[0-9a-f]{40}', (ROSDISTRO / 'base.yaml').read_text()).group(0)
    if not git_dir:
        pytest.skip('PC_ROSDISTRO_GIT_DIR is not set (a ros/rosdistro git directory with '
                    f'commit {commit})')
    found = subprocess.run(['git', '--git-dir', git_dir, 'cat-file', '-e', commit],
                           capture_output=True, text=True)
    assert found.returncode == 0, (f'PC_ROSDISTRO_GIT_DIR={git_dir}: no commit {commit} there '
                                   f'({found.stderr.strip()})')
    copy = tmp_path / 'rosdistro'
    shutil.copytree(ROSDISTRO, copy)
    subprocess.run([sys.executable, str(copy / 'extract.py'), git_dir, commit], check=True,
                   env=dict(os.environ, PC_PACKAGE_XML=str(REPO / 'package.xml')))
    for path in ('base.yaml', 'python.yaml', 'index.yaml', 'jazzy/distribution.yaml'):
        assert (copy / path).read_text() == (ROSDISTRO / path).read_text(), path
