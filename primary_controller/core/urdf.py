# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Build a `ChainModel` from URDF: the chain base_link -> tip_link and every body moving with it.

`load_chain` is its steps: the URDF read (`urdf_reader`), the joint_limits overrides checked
against it, the path base_link -> tip_link and its moving joints (a serial chain: no floating,
planar or mimic joint on it), their origins (the fixed joints before each folded in), axes and
limits (`urdf_limits`), the joints off the chain locked and the bodies moving with each chain
link folded into it (`urdf_reduction`), and the motor inertias and gravity checked. Links fixed
to the base, and joints above it, do not move with the chain and are left out (floating or
planar joints above the base are ignored with a note: the base is fixed). Every rejection is a
`ModelError` naming the element or parameter and the value. Pure numpy + stdlib.
"""
import numpy as np

from .errors import ModelError
from .model import ChainModel, LockedJoint
from .urdf_limits import limit_overrides, limits_with_override, read_limits
from .urdf_reader import (chain_path, joint_axis, MOVING_TYPES, origin_transform, parent_link,
                          read_tree)
from .urdf_reduction import chain_bodies, Locks, locked_values


def _moving_joints(tree, path, base_link, tip_link, notes):
    """Return the moving joints of the chain path; the path must be a serial chain."""
    for joint in path:
        if joint.get('type') in ('floating', 'planar'):
            raise ModelError(f'joint {joint.get("name")!r}: type {joint.get("type")!r} is not '
                             'supported in a serial chain (revolute, continuous, prismatic, '
                             'fixed); a floating or planar joint may only be above base_link')
    link = base_link
    while link in tree.parent_joint:
        joint = tree.parent_joint[link]
        if joint.get('type') in ('floating', 'planar'):
            notes.append(f'joint {joint.get("name")!r} ({joint.get("type")}) above base_link '
                         f'{base_link!r} is ignored: the base is fixed')
        link = parent_link(joint)
    moving = [j for j in path if j.get('type') in MOVING_TYPES]
    if not moving:
        raise ModelError(f'chain {base_link!r} -> {tip_link!r}: no moving joint')
    for joint in moving:
        mimic = joint.find('mimic')
        if mimic is not None:
            raise ModelError(f'joint {joint.get("name")!r} on the chain mimics '
                             f'{mimic.get("joint")!r}: coupled joints are not a serial chain')
    return moving


def _chain_joints(path, overrides, notes):
    """
    Return the `ChainModel` fields of the chain's moving joints, from its path.

    joint_origins (n, 4, 4) (the fixed joints before each folded in), axes (n, 3), sigma (n,),
    lower, upper, velocity, effort (n,) (URDF limits, overrides applied) and tip_offset (4, 4).
    """
    origins, axes, sigma, limits = [], [], [], []
    zero_limits = {'effort': [], 'velocity': []}
    pending = np.eye(4)        # fixed transforms accumulated since the last moving link
    for joint in path:
        name = joint.get('name')
        T = origin_transform(joint)
        if joint.get('type') == 'fixed':
            pending = pending @ T
            continue
        origins.append(pending @ T)
        axes.append(joint_axis(joint))
        sigma.append(MOVING_TYPES[joint.get('type')])
        urdf_limits = read_limits(joint, zero_limits)
        limits.append(limits_with_override(joint, urdf_limits, overrides.get(name)))
        pending = np.eye(4)
    unset = []
    for key, names in zero_limits.items():
        names = [j for j in names if overrides.get(j) is None
                 or getattr(overrides[j], key) is None]
        if names:
            unset.append(f'{key}="0" for joint(s) {", ".join(map(repr, names))}')
    if unset:
        notes.append(' and '.join(unset) + ' in <limit> mean "not given": those limits are not '
                     'checked (give them with joint_limits)')
    lower, upper, velocity, effort = (np.array(v) for v in zip(*limits))
    return dict(joint_origins=np.array(origins), axes=np.array(axes), sigma=np.array(sigma),
                lower=lower, upper=upper, velocity=velocity, effort=effort, tip_offset=pending)


def _chain_arguments(moving, motor_inertias, gravity):
    """Return motor_inertias (n,) kg m^2 (default zeros) and gravity (3,) m/s^2, checked."""
    n = len(moving)
    if motor_inertias is None:
        motor_inertias = np.zeros(n)
    motor_inertias = np.asarray(motor_inertias, dtype=float).ravel()
    if motor_inertias.shape != (n,):
        raise ModelError(f'expected {n} values (one per joint '
                         f'{[j.get("name") for j in moving]}), got {motor_inertias.size}: '
                         f'{motor_inertias.tolist()}', 'motor_inertias')
    gravity = np.asarray(gravity, dtype=float).ravel()
    if gravity.shape != (3,):
        raise ModelError(f'expected 3 values (m/s^2), got {gravity.size}: '
                         f'{gravity.tolist()}', 'gravity')
    return motor_inertias, gravity


def load_chain(urdf_text, base_link, tip_link, motor_inertias=None, gravity=(0.0, 0.0, 0.0),
               locked_positions=None, joint_limits=None):
    """
    Return the `ChainModel` of the URDF chain base_link -> tip_link.

    motor_inertias: kg m^2, one per moving joint (default zeros); gravity: m/s^2 in base_link;
    locked_positions: {joint name: rad or m} for joints off the chain (see `urdf_reduction`);
    joint_limits: {joint name: {key: value}} overriding the URDF limits
    (`joint_limits.joint_limit_overrides`).
    """
    robot, tree = read_tree(urdf_text)
    overrides = limit_overrides(tree, joint_limits)
    path = chain_path(tree, base_link, tip_link)
    notes = []
    moving = _moving_joints(tree, path, base_link, tip_link, notes)
    locks = Locks(tree, {j.get('name') for j in moving}, locked_values(locked_positions),
                  overrides)
    joints = _chain_joints(path, overrides, notes)
    bodies = chain_bodies(tree, path, moving, locks, base_link, notes)
    if not np.any(bodies['masses'] > 0.0):
        notes.append(f'no link that moves with the chain {base_link!r} -> {tip_link!r} carries '
                     "mass (no <inertial> with a mass > 0): Q is the motor inertias' I_m q'' "
                     'and nothing else')
    locks.check_given(base_link, tip_link)
    motor_inertias, gravity = _chain_arguments(moving, motor_inertias, gravity)
    return ChainModel(
        name=robot, base_link=base_link, tip_link=tip_link,
        joint_names=tuple(j.get('name') for j in moving), **joints, **bodies,
        motor_inertias=motor_inertias, gravity=gravity, description=urdf_text,
        notes=tuple(dict.fromkeys(notes)),
        locked_joints=tuple(LockedJoint(name, value, locks.mimic_of.get(name, ''))
                            for name, value in locks.values.items()))
