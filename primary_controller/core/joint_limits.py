# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Joint limits that override the URDF's, in the shape of MoveIt's and ros2_control's YAML.

Pure Python (no ROS import). The accepted shape is the `joint_limits:` mapping of a MoveIt
`config/joint_limits.yaml` (the same keys ros2_control's `joint_limits` package reads from
`joint_limits.NAME.*` parameters):

    joint_limits:
      panda_joint1:
        has_position_limits: true     # false: no position limits
        min_position: -2.8973         # with max_position; rad or m
        max_position: 2.8973
        has_velocity_limits: true     # false: velocity not checked
        max_velocity: 2.175           # rad/s or m/s
        has_effort_limits: true       # false: effort not checked
        max_effort: 87.0              # N m or N

Rules (per kind position, velocity, effort): `has_*_limits: false` removes that limit; a value
(`max_velocity`, `max_effort`, or both `min_position` and `max_position`) replaces the URDF's;
`has_*_limits: true` without a value keeps the URDF's. The keys this package does not check
(acceleration, deceleration, jerk, soft limits, angle_wraparound) are accepted and ignored.
Unknown keys, wrong types and out-of-range values raise `ModelError` naming the key and value.
"""
from dataclasses import dataclass
import math

from .errors import ModelError

CHECKED_KEYS = ('has_position_limits', 'min_position', 'max_position', 'has_velocity_limits',
                'max_velocity', 'has_effort_limits', 'max_effort')
IGNORED_KEYS = ('has_acceleration_limits', 'max_acceleration', 'has_deceleration_limits',
                'max_deceleration', 'has_jerk_limits', 'max_jerk', 'angle_wraparound',
                'has_soft_limits', 'k_position', 'k_velocity', 'soft_lower_limit',
                'soft_upper_limit')
# Top-level keys of MoveIt's joint_limits.yaml besides `joint_limits` (not ours to apply).
IGNORED_TOP_LEVEL = ('default_velocity_scaling_factor', 'default_acceleration_scaling_factor')


@dataclass(frozen=True)
class LimitOverride:
    """
    What a joint_limits entry says about one joint; None = keep the URDF's value.

    position: (lower, upper), or (-inf, inf) for has_position_limits: false; velocity and
    effort: the limit, or inf for has_*_limits: false.
    """

    position: tuple = None
    velocity: float = None
    effort: float = None
    keep_position: bool = False     # has_position_limits: true without values
    keep_velocity: bool = False
    keep_effort: bool = False


def _number(where, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f'must be a number, got {value!r}', where)
    if not math.isfinite(value):
        raise ModelError(f'must be a finite number, got {value!r}', where)
    return float(value)


def _flag(where, value):
    if not isinstance(value, bool):
        raise ModelError(f'must be true or false, got {value!r}', where)
    return value


def joint_limit_overrides(data, parameter='joint_limits'):
    """
    Return {joint name: LimitOverride} of a `joint_limits` mapping (see the module docstring).

    data: {joint name: {key: value}} as read from YAML or from `joint_limits.NAME.KEY`
    parameters; parameter: the prefix used in error messages.
    """
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ModelError(f'must be a mapping of joint names to limits, got {data!r}', parameter)
    out = {}
    for name, entry in data.items():
        where = f'{parameter}.{name}'
        if not isinstance(entry, dict):
            raise ModelError(f'must be a mapping of limit keys ({", ".join(CHECKED_KEYS)}), '
                             f'got {entry!r}', where)
        unknown = sorted(str(k) for k in entry if k not in CHECKED_KEYS + IGNORED_KEYS)
        if unknown:
            raise ModelError(f'unknown key(s) {", ".join(unknown)} (known: '
                             f'{", ".join(CHECKED_KEYS + IGNORED_KEYS)})', where)
        for key in IGNORED_KEYS:
            if key in entry and key.startswith(('has_', 'angle_')):
                _flag(f'{where}.{key}', entry[key])
            elif key in entry:
                _number(f'{where}.{key}', entry[key])
        fields = {}
        has = {kind: _flag(f'{where}.has_{kind}_limits', entry[f'has_{kind}_limits'])
               for kind in ('position', 'velocity', 'effort') if f'has_{kind}_limits' in entry}
        lo, hi = entry.get('min_position'), entry.get('max_position')
        if (lo is None) != (hi is None):
            missing = 'max_position' if hi is None else 'min_position'
            raise ModelError(f'min_position and max_position go together: {missing} is missing',
                             where)
        if has.get('position') is False:
            fields['position'] = (-math.inf, math.inf)
        elif lo is not None:
            lo, hi = _number(f'{where}.min_position', lo), _number(f'{where}.max_position', hi)
            if lo > hi:
                raise ModelError(f'min_position={lo:g} > max_position={hi:g}', where)
            fields['position'] = (lo, hi)
        elif has.get('position'):
            fields['keep_position'] = True
        for kind in ('velocity', 'effort'):
            key = f'max_{kind}'
            if has.get(kind) is False:
                fields[kind] = math.inf
            elif key in entry:
                value = _number(f'{where}.{key}', entry[key])
                if not value > 0.0:
                    raise ModelError(f'must be > 0, got {value:g}', f'{where}.{key}')
                fields[kind] = value
            elif has.get(kind):
                fields[f'keep_{kind}'] = True
        out[str(name)] = LimitOverride(**fields)
    return out


def _planning_parameters(document):
    """
    Return the joint_limits document inside a params file of MoveIt 2's parameter form, or None.

    `NODE or /**: ros__parameters: robot_description_planning: joint_limits: ...` (a MoveIt
    config's joint_limits.yaml loaded as node parameters, e.g. ICube's KUKA configs), with the
    same keys as the plain form; None when the document is not of that form.
    """
    if not isinstance(document, dict) or len(document) != 1:
        return None
    (section,) = document.values()
    planning = (section.get('ros__parameters') or {}).get('robot_description_planning') \
        if isinstance(section, dict) else None
    return planning if isinstance(planning, dict) and 'joint_limits' in planning else None


def joint_limits_document(document, source):
    """
    Return the `joint_limits` mapping of a parsed joint_limits.yaml document.

    source names the document in messages; MoveIt's top-level scaling factors are ignored. The
    plain form (joint_limits: at the top) and MoveIt 2's parameter form (NODE or /**:
    ros__parameters: robot_description_planning: joint_limits:) are read alike.
    """
    document = _planning_parameters(document) or document
    if not isinstance(document, dict) or 'joint_limits' not in document:
        raise ModelError('expected a YAML mapping with a top-level key joint_limits (the shape '
                         "of MoveIt's config/joint_limits.yaml), or its parameter form NODE: "
                         'ros__parameters: robot_description_planning: joint_limits:', source)
    unknown = sorted(str(k) for k in document if k not in ('joint_limits',) + IGNORED_TOP_LEVEL)
    if unknown:
        raise ModelError(f'unknown top-level key(s) {", ".join(unknown)} (expected joint_limits'
                         f', optionally {", ".join(IGNORED_TOP_LEVEL)})', source)
    return document['joint_limits'] or {}


def merge_limits(base, extra):
    """Return the joint_limits mapping `base` with the keys of `extra` (per joint) on top."""
    out = {name: dict(entry) if isinstance(entry, dict) else entry
           for name, entry in (base or {}).items()}
    for name, entry in (extra or {}).items():
        if isinstance(out.get(name), dict) and isinstance(entry, dict):
            out[name].update(entry)
        else:
            out[name] = entry
    return out
