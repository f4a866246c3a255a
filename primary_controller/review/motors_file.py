# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
motors.yaml of `size_motors`: each joint's drive read, checked and matched to the runs' joints.

The file maps each joint name to its drive (`core.drives.Drive`): gear_ratio N, efficiency
(0, 1], rotor_inertia J (optional, kg m^2, >= 0), rated_torque <= peak_torque (N m), max_speed
(rad/s), all motor side, and an optional torque_speed curve [[w, tau], ...] with speeds
increasing. Whatever is wrong is `BadMotors`: one line naming the file and the field (an
unknown key with the closest known one).
"""
import difflib
import math
from pathlib import Path

import yaml

from ..core.drives import Drive

REQUIRED = ('gear_ratio', 'efficiency', 'rated_torque', 'peak_torque', 'max_speed')
KEYS = REQUIRED + ('rotor_inertia', 'torque_speed')


class BadMotors(ValueError):
    """The motors file is unusable; the message is the one line to print."""


def _number(path, field, value, low=None, low_open=True, high=None):
    """Return value as a float, or raise BadMotors naming field unless low < value <= high."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise BadMotors(f'{path}: {field}={value!r}: expected a number')
    too_low = low is not None and (value <= low if low_open else value < low)
    if too_low or high is not None and value > high:
        bounds = ' and '.join(b for b in (
            low is not None and f'{">" if low_open else ">="} {low:g}',
            high is not None and f'<= {high:g}') if b)
        raise BadMotors(f'{path}: {field}={value!r}: expected a number {bounds}')
    return float(value)


def _curve(path, field, value):
    """Return the torque_speed curve ((w, tau), ...) or raise BadMotors naming field."""
    if not isinstance(value, list) or not value or not all(
            isinstance(p, list) and len(p) == 2 for p in value):
        raise BadMotors(f'{path}: {field}={value!r}: expected a list of [speed, torque] points')
    points = tuple((_number(path, f'{field}[{k}] speed', w, 0.0, False),
                    _number(path, f'{field}[{k}] torque', tau, 0.0, False))
                   for k, (w, tau) in enumerate(value))
    for k in range(1, len(points)):
        if points[k][0] <= points[k - 1][0]:
            raise BadMotors(f'{path}: {field}[{k}] speed={points[k][0]:g}: expected speeds '
                            f'increasing (after {points[k - 1][0]:g})')
    return points


def _drive(path, joint, entry):
    """Return the `Drive` of a joint's entry of motors.yaml, or raise BadMotors."""
    if not isinstance(entry, dict):
        raise BadMotors(f'{path}: {joint}={entry!r}: expected a mapping of {", ".join(KEYS)}')
    for key in entry:
        if key not in KEYS:
            near = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f'did you mean {near[0]}?' if near else f'known keys: {", ".join(KEYS)}'
            raise BadMotors(f'{path}: {joint}.{key}: unknown key ({hint})')
    for key in REQUIRED:
        if key not in entry:
            raise BadMotors(f'{path}: {joint}.{key}: missing')
    f = f'{joint}.'
    drive = Drive(gear_ratio=_number(path, f + 'gear_ratio', entry['gear_ratio'], 0.0),
                  efficiency=_number(path, f + 'efficiency', entry['efficiency'], 0.0,
                                     high=1.0),
                  rated_torque=_number(path, f + 'rated_torque', entry['rated_torque'], 0.0),
                  peak_torque=_number(path, f + 'peak_torque', entry['peak_torque'], 0.0),
                  max_speed=_number(path, f + 'max_speed', entry['max_speed'], 0.0),
                  rotor_inertia=_number(path, f + 'rotor_inertia',
                                        entry.get('rotor_inertia', 0.0), 0.0, False),
                  torque_speed=(_curve(path, f + 'torque_speed', entry['torque_speed'])
                                if 'torque_speed' in entry else ()))
    if drive.rated_torque > drive.peak_torque:
        raise BadMotors(f'{path}: {joint}.rated_torque={drive.rated_torque:g}: expected at most '
                        f'peak_torque={drive.peak_torque:g}')
    return drive


def read_motors(path):
    """Return {joint: Drive} of a motors.yaml, or raise BadMotors (one line naming the field)."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise BadMotors(f'{path}: cannot read the motors file: {exc.strerror or exc}') from None
    except UnicodeDecodeError:
        raise BadMotors(f'{path}: not a text file (a motors.yaml is UTF-8 YAML)') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BadMotors(f'{path}: not YAML ({exc})'.replace('\n', ' ')) from None
    if not isinstance(data, dict) or not data:
        raise BadMotors(f'{path}: expected a mapping of joint names to drives, got '
                        f'{type(data).__name__}')
    return {str(joint): _drive(path, joint, entry) for joint, entry in data.items()}


def match_joints(path, drives, joint_names):
    """Return the drives in joint_names order; BadMotors for a joint missing or unknown."""
    for joint in drives:
        if joint not in joint_names:
            near = difflib.get_close_matches(joint, joint_names, n=1)
            hint = f'did you mean {near[0]}? ' if near else ''
            raise BadMotors(f"{path}: {joint}: not a joint of the runs ({hint}the runs' joints: "
                            f'{", ".join(joint_names)})')
    for joint in joint_names:
        if joint not in drives:
            raise BadMotors(f"{path}: {joint}: missing (the runs' joints: "
                            f'{", ".join(joint_names)})')
    return [drives[joint] for joint in joint_names]
