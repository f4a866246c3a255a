"""
Build a `ChainModel` from URDF: the chain base_link -> tip_link and every body moving with it.

What moves with the chain counts. Links on fixed joints fold into their parent (parallel-axis
theorem). A moving joint that is not on the chain (a gripper finger, a hand beyond the tip link,
a sibling subtree of a chain link) is locked at `locked_positions[name]` (default 0, or the
nearest limit when 0 lies outside its limits; a mimic joint follows its leader's locked value,
multiplier * leader + offset), and its subtree folds rigidly into the chain link it hangs from,
as Pinocchio's `buildReducedModel` does; bodies beyond the tip fold into the tip's link. Links
fixed to the base, and joints above it, do not move with the chain and are left out (floating
or planar joints above the base are ignored with a note: the base is fixed).

The URDF is read by `urdf_reader` (one reader per element, also used by `sim.plant`). Pure numpy
+ stdlib.
"""
import numpy as np

from .errors import ModelError
from .inertial import Inertial
from .model import ChainModel, FoldedBody, LockedJoint
from .urdf_limits import (apply_override, limit_overrides, limits_with_override,
                          off_chain_limits, read_limits)
from .urdf_reader import (chain_path, child_link, joint_axis, joint_mimic, joint_motion,
                          link_inertial, MOVING_TYPES, moving_names, origin_transform, parent_link,
                          read_tree)


class _Locks:
    """Locked positions of the off-chain joints, resolved on demand (mimic joints included)."""

    def __init__(self, tree, chain_joints, given, overrides):
        self.tree = tree
        self.chain_joints = chain_joints
        self.given = given        # locked_joint_positions {name: rad or m}
        self.overrides = overrides
        self.values = {}          # name -> value, in order of first use
        self.mimic_of = {}        # name -> leader

    def limits(self, joint):
        """Return (lower, upper) of an off-chain joint, rad or m, overrides applied."""
        lower, upper, _, _ = apply_override(off_chain_limits(joint),
                                            self.overrides.get(joint.get('name')))
        return lower, upper

    def value(self, name, depth=0):
        """Return the locked position (rad or m) of the off-chain joint `name`."""
        if name in self.values:
            return self.values[name]
        joint = self.tree.joints[name]
        mimic = joint_mimic(joint, self.tree)
        if mimic is not None:
            leader, multiplier, offset = mimic
            if leader in self.chain_joints:
                raise ModelError(f'joint {name!r} mimics the chain joint {leader!r}: a joint '
                                 'coupled to the chain is not a serial chain (choose another '
                                 'tip_link, or remove the <mimic>)')
            if depth > len(self.tree.joints):
                raise ModelError(f'joint {name!r} <mimic>: the mimic joints form a cycle')
            value = multiplier * self.value(leader, depth + 1) + offset
            self.mimic_of[name] = leader
        elif name in self.given:
            value = self.given[name]
            lower, upper = self.limits(joint)
            if not (np.isfinite(value) and lower - 1e-12 <= value <= upper + 1e-12):
                raise ModelError(f'{value!r} is outside the limits [{lower:.6g}, {upper:.6g}] '
                                 f'of joint {name!r}', f'locked_joint_positions.{name}')
        else:
            lower, upper = self.limits(joint)
            value = float(min(max(0.0, lower), upper))
        self.values[name] = float(value)
        return float(value)

    def check_given(self, base_link, tip_link):
        """Raise ModelError for a locked_joint_positions name that locks nothing."""
        tree = self.tree
        for name in self.given:
            where = f'locked_joint_positions.{name}'
            if name not in tree.joints:
                raise ModelError(f'{name!r} is not a joint of the URDF (moving joints: '
                                 f'{", ".join(moving_names(tree))})', where)
            if name in self.chain_joints:
                raise ModelError(f'joint {name!r} is on the chain {base_link!r} -> {tip_link!r}: '
                                 'it moves with the plan and is not locked (see '
                                 'initial_positions)', where)
            if tree.joints[name].get('type') not in MOVING_TYPES:
                raise ModelError(f'joint {name!r} is a {tree.joints[name].get("type")} joint: '
                                 'only revolute, continuous and prismatic joints are locked',
                                 where)
            if name in self.mimic_of:
                raise ModelError(f'joint {name!r} mimics {self.mimic_of[name]!r}: set the '
                                 f'locked position of {self.mimic_of[name]!r}', where)
            if name not in self.values:
                raise ModelError(f'joint {name!r} does not move with the chain {base_link!r} -> '
                                 f'{tip_link!r}: locking it has no effect', where)


def _fold(tree, start, stop_joint, locks, on_path, notes):
    """
    Return (body, folded links) of start and all rigidly attached to it, in start's frame.

    Attached once the off-chain joints are locked; stop_joint (the next chain joint) and what
    follows it belong to the next link. Iterative (no recursion limit on deep trees).
    """
    body = Inertial()
    folded = []
    stack = [(start, np.eye(4))]
    while stack:
        link, T = stack.pop()
        part = link_inertial(tree.links[link], notes)
        body = body.plus(part.moved(T))
        if link not in on_path and (part.mass > 0.0 or np.any(part.inertia)):
            folded.append((link, part.mass))
        for joint in reversed(tree.children.get(link, [])):
            if joint is stop_joint:
                continue
            name = joint.get('name')
            T_child = T @ origin_transform(joint)
            jtype = joint.get('type')
            if jtype in MOVING_TYPES:
                T_child = T_child @ joint_motion(joint, locks.value(name))
            elif jtype in ('floating', 'planar'):
                notes.append(f'joint {name!r} ({jtype}) off the chain is held at its zero '
                             'configuration')
            stack.append((child_link(joint), T_child))
    return body, folded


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


def _locked_values(locked_positions):
    """Return locked_joint_positions as a dict {name: rad or m}; each value a number."""
    given = dict(locked_positions or {})
    for name, value in given.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise ModelError(f'expected a number (rad or m), got {value!r}',
                             f'locked_joint_positions.{name}')
    return given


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


def _chain_bodies(tree, path, moving, locks, base_link, notes):
    """
    Return the `ChainModel` fields of the chain's moving links.

    The inertia of moving link k: its own link, the fixed links after it on the path and every
    link off the path that moves with it (fixed or locked joints), in the frame of link k:
    link_names, masses (n,), coms (n, 3), inertias (n, 3, 3) and folded_bodies.
    """
    on_path = {child_link(j) for j in path} | {base_link}
    bodies, folded, link_names = [], [], []
    for k, joint in enumerate(moving):
        stop = moving[k + 1] if k + 1 < len(moving) else None
        body, parts = _fold(tree, child_link(joint), stop, locks, on_path, notes)
        link_names.append(child_link(joint))
        bodies.append(body)
        folded.append(parts)
    return dict(
        link_names=tuple(link_names), masses=np.array([b.mass for b in bodies]),
        coms=np.array([b.com for b in bodies]), inertias=np.array([b.inertia for b in bodies]),
        folded_bodies=tuple(FoldedBody(link_names[k], float(sum(m for _, m in parts)),
                                       tuple(name for name, _ in parts))
                            for k, parts in enumerate(folded) if parts))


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
    locked_positions: {joint name: rad or m} for joints off the chain (see the module
    docstring); joint_limits: {joint name: {key: value}} overriding the URDF limits
    (`joint_limits.joint_limit_overrides`).
    """
    robot, tree = read_tree(urdf_text)
    overrides = limit_overrides(tree, joint_limits)
    path = chain_path(tree, base_link, tip_link)
    notes = []
    moving = _moving_joints(tree, path, base_link, tip_link, notes)
    locks = _Locks(tree, {j.get('name') for j in moving}, _locked_values(locked_positions),
                   overrides)
    joints = _chain_joints(path, overrides, notes)
    bodies = _chain_bodies(tree, path, moving, locks, base_link, notes)
    locks.check_given(base_link, tip_link)
    motor_inertias, gravity = _chain_arguments(moving, motor_inertias, gravity)
    return ChainModel(
        name=robot, base_link=base_link, tip_link=tip_link,
        joint_names=tuple(j.get('name') for j in moving), **joints, **bodies,
        motor_inertias=motor_inertias, gravity=gravity, description=urdf_text,
        notes=tuple(dict.fromkeys(notes)),
        locked_joints=tuple(LockedJoint(name, value, locks.mimic_of.get(name, ''))
                            for name, value in locks.values.items()))


def describe_reduction(model, max_names=6):
    """
    Return one line saying what was locked at what value and folded into which link.

    '' when the chain carries every body itself.
    """
    parts = []
    if model.locked_joints:
        by_value = {}
        for joint in model.locked_joints:
            by_value.setdefault(f'{joint.value:.6g}', []).append(joint.name)
        mimics = sum(1 for j in model.locked_joints if j.mimic_of)
        parts.append(f'locked {len(model.locked_joints)} joint(s) off the chain '
                     + '; '.join(f'at {value}: {", ".join(names)}'
                                 for value, names in by_value.items())
                     + (f' ({mimics} mimic joint(s) follow their leaders)' if mimics else ''))
    folded = []
    for body in model.folded_bodies:
        names = list(body.links[:max_names])
        if len(body.links) > max_names:
            names.append(f'{len(body.links) - max_names} more')
        folded.append(f'{body.mass:.6g} kg into {body.link} ({", ".join(names)})')
    if folded:
        parts.append('folded ' + ', '.join(folded))
    return '; '.join(parts)
