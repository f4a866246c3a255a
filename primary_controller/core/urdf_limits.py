# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The limits of a URDF joint: its <limit>, with the joint_limits overrides applied.

A <limit> gives lower, upper (rad or m), velocity (rad/s or m/s) and effort (N m or N); it is
required on revolute and prismatic joints, and a continuous joint has no position limits.
effort="0" and velocity="0" (what CAD exporters write) mean "not given": inf, and noted. An
override (`joint_limits.LimitOverride`, from MoveIt's or ros2_control's `joint_limits`) replaces
or removes each kind, and must name a moving joint; "keep the URDF's" where the URDF gives none
is rejected. The chain's joints take these limits (`urdf.load_chain`); a joint locked off the
chain is held within its position limits (`urdf_reduction`). Pure numpy.
"""
import numpy as np

from .errors import ModelError
from .joint_limits import joint_limit_overrides
from .urdf_reader import MOVING_TYPES, moving_names, read_number


def read_limits(joint, notes_zero):
    """
    Return (lower, upper, velocity, effort) from <limit>.

    effort="0" / velocity="0" (what CAD exporters write) mean "not given": inf, and the joint name
    goes to notes_zero[key].
    """
    name = joint.get('name')
    jtype = joint.get('type')
    limit = joint.find('limit')
    where = f'joint {name!r} <limit>'
    if limit is None and jtype in ('revolute', 'prismatic'):
        raise ModelError(f'joint {name!r} ({jtype}): <limit> is required by URDF')
    effort = read_number(limit, 'effort', where, required=limit is not None, default=np.inf)
    velocity = read_number(limit, 'velocity', where, required=limit is not None, default=np.inf)
    if jtype == 'continuous':
        lower, upper = -np.inf, np.inf
    else:
        lower = read_number(limit, 'lower', where, required=False, default=0.0)
        upper = read_number(limit, 'upper', where, required=False, default=0.0)
    values = {'effort': effort, 'velocity': velocity}
    for key, value in values.items():
        if value < 0.0:
            raise ModelError(f'{key} must be >= 0 (0: not given), got {value}', element=where)
        if value == 0.0:
            notes_zero[key].append(name)
            values[key] = np.inf
    if lower > upper:
        raise ModelError(f'lower={lower} > upper={upper}', element=where)
    return lower, upper, values['velocity'], values['effort']


def off_chain_limits(joint):
    """Return the URDF limits of an off-chain joint (none when it has no <limit>)."""
    if joint.find('limit') is None:
        if joint.get('type') == 'prismatic' or joint.get('type') == 'revolute':
            return -np.inf, np.inf, np.inf, np.inf
    return read_limits(joint, {'effort': [], 'velocity': []})


def apply_override(limits, override):
    """Return (lower, upper, velocity, effort) with a `LimitOverride` (or None) applied."""
    lower, upper, velocity, effort = limits
    if override is None:
        return limits
    if override.position is not None:
        lower, upper = override.position
    if override.velocity is not None:
        velocity = override.velocity
    if override.effort is not None:
        effort = override.effort
    return lower, upper, velocity, effort


def limits_with_override(joint, urdf_limits, override):
    """
    Return the chain joint's limits with its joint_limits override applied.

    Rejects a "keep the URDF's" flag where the URDF gives no limit.
    """
    name = joint.get('name')
    if override is not None:
        for key, index in (('velocity', 2), ('effort', 3)):
            if getattr(override, f'keep_{key}') and not np.isfinite(urdf_limits[index]):
                raise ModelError(f'has_{key}_limits is true but max_{key} is not given and the '
                                 f'URDF gives none', f'joint_limits.{name}')
    return apply_override(urdf_limits, override)


def limit_overrides(tree, joint_limits):
    """Return {joint name: `LimitOverride`} of joint_limits; each must name a moving joint."""
    overrides = joint_limit_overrides(joint_limits)
    for name in overrides:
        if name not in tree.joints or tree.joints[name].get('type') not in MOVING_TYPES:
            raise ModelError(f'{name!r} is not a moving joint of the URDF (moving joints: '
                             f'{", ".join(moving_names(tree))})', f'joint_limits.{name}')
    return overrides
