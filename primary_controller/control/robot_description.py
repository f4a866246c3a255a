# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Where a robot description comes from: URDF text or file, package:// paths, xacro, limits files.

No rclpy: `package://PKG/PATH` is resolved through the ament index (`ament_index_python`, as
ROS does), a `.xacro` file is expanded with the `xacro` package (the ROS tool, on PyPI too) and
a joint limits file is read with PyYAML. Every failure raises `ModelError` naming the parameter.
"""
import difflib
import math
import os
import re

import yaml

from ..core.errors import ModelError
from ..core.joint_limits import joint_limits_document
from ..paths import share_directory


def resolve_package_url(path, parameter='robot_description_file'):
    """Return path with a ROS 'package://pkg/rel' prefix resolved to share/pkg/rel."""
    if not path.startswith('package://'):
        return path
    package, _, rel = path[len('package://'):].partition('/')
    if package == 'primary_controller':
        return str(share_directory() / rel)
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory(package), rel)
    except Exception as exc:   # PackageNotFoundError, or no AMENT_PREFIX_PATH
        raise ModelError(f'package {package!r} not found ({exc})', parameter) from None


def xacro_mappings(arguments):
    """Return {name: value} of xacro arguments given as ['name:=value', ...]."""
    mappings = {}
    for item in arguments or []:
        name, sep, value = str(item).partition(':=')
        if not sep or not name.strip():
            raise ModelError(f'{item!r} is not NAME:=VALUE (as on the xacro command line)',
                             'xacro_arguments')
        mappings[name.strip()] = value
    return mappings


def read_description(path, xacro_arguments=()):
    """
    Return the URDF text of a file (a path or package:// URL).

    A file ending in .xacro is expanded by xacro with the mappings NAME:=VALUE of xacro_arguments.
    """
    path = resolve_package_url(path)
    if not path.endswith('.xacro'):
        if xacro_arguments:
            raise ModelError(f'given, but robot_description_file {path!r} is not a .xacro file',
                             'xacro_arguments')
        try:
            with open(path, 'rb') as f:
                data = f.read()
        except OSError as exc:
            raise ModelError(f'{path!r}: cannot read ({exc.strerror})',
                             'robot_description_file') from None
        try:
            return data.decode('utf-8')
        except UnicodeDecodeError as exc:
            raise ModelError(f'{path!r}: not UTF-8 text (byte {exc.start}: '
                             f'{data[exc.start:exc.start + 1]!r})',
                             'robot_description_file') from None
    mappings = xacro_mappings(xacro_arguments)
    try:
        import xacro
    except ImportError:
        raise ModelError(f'{path!r} needs the xacro package (pip install xacro, or '
                         'ros-jazzy-xacro)', 'robot_description_file') from None
    try:
        document = xacro.process_file(path, mappings=dict(mappings))
        text = document.toprettyxml(indent='  ')
    except Exception as exc:   # xacro.XacroException, XML parse errors, missing includes
        reason = ' '.join(str(exc).split())
        raise ModelError(f'xacro failed on {path!r}: {reason}',
                         'robot_description_file') from None
    _check_arguments(path, mappings, [path] + list(dict.fromkeys(xacro.all_includes)))
    return text


XACRO_ARG = re.compile(r'<xacro:arg\s[^>]*?\bname\s*=\s*["\']([^"\'$]+)["\']')
ARG_USE = re.compile(r'\$\(arg\s+([^)\s$]+)\s*\)')


def declared_arguments(files):
    """Return the xacro argument names the files declare (<xacro:arg>) or use ($(arg NAME))."""
    names = set()
    for name in files:
        try:
            with open(name, encoding='utf-8') as f:
                text = f.read()
        except (OSError, UnicodeDecodeError):
            continue
        names.update(XACRO_ARG.findall(text))
        names.update(ARG_USE.findall(text))
    return names


def _check_arguments(path, mappings, files):
    """
    Refuse an argument that the file and its includes neither declare nor use.

    xacro ignores it without a word: griper:=robotiq_2f_85 for gripper:= dropped the gripper
    (up to a third of the peak torques) silently.
    """
    declared = declared_arguments(files)
    for name in mappings:
        if name not in declared:
            close = difflib.get_close_matches(name, sorted(declared), 1, 0.6)
            hint = f': did you mean {close[0]}?' if close else ''
            raise ModelError(f'{name!r} is not an argument of {path!r} or its includes '
                             f'(its arguments: {", ".join(sorted(declared)) or "none"}){hint}',
                             'xacro_arguments')


class _LimitsLoader(yaml.SafeLoader):
    """
    PyYAML's safe loader with xacro's angle tags: `!degrees 180.0` (in rad), `!radians 3.14`.

    Vendors' joint_limits.yaml are often xacro inputs (ur_description's: `max_velocity:
    !degrees 180.0`), which plain YAML calls an unknown tag.
    """


_LimitsLoader.add_constructor(
    '!degrees', lambda loader, node: math.radians(float(loader.construct_scalar(node))))
_LimitsLoader.add_constructor(
    '!radians', lambda loader, node: float(loader.construct_scalar(node)))


def read_joint_limits_file(path):
    """
    Return the `joint_limits` mapping of a YAML file shaped like MoveIt's joint_limits.yaml.

    Its plain form or MoveIt 2's parameter form (`core.joint_limits.joint_limits_document`);
    xacro's !degrees and !radians tags are read as angles.
    """
    where = f'joint_limits_file={path!r}'
    resolved = resolve_package_url(path, 'joint_limits_file')
    try:
        with open(resolved, encoding='utf-8') as f:
            document = yaml.load(f, Loader=_LimitsLoader)
    except OSError as exc:
        raise ModelError(f'{resolved!r}: cannot read ({exc.strerror})',
                         'joint_limits_file') from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        reason = ' '.join(str(exc).split())
        raise ModelError(f'{resolved!r}: not YAML ({reason})', 'joint_limits_file') from None
    return joint_limits_document(document, where)
