# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What moves with a chain: the joints off it locked, and the bodies they carry folded into it.

A moving joint that is not on the chain (a gripper finger, a hand beyond the tip link, a sibling
subtree of a chain link) is locked at `locked_positions[name]` (default 0, or the nearest limit
when 0 lies outside its limits; a mimic joint follows its leader's locked value,
multiplier * leader + offset), and its subtree folds rigidly into the chain link it hangs from,
as Pinocchio's `buildReducedModel` does; bodies beyond the tip fold into the tip's link. The
body of chain link k is its own inertial, the fixed links after it on the path and every link
off the path attached to it once the joints are locked, composed in its frame by the
parallel-axis theorem (`inertial.Inertial`). Links fixed to the base move with no chain link
and are left out. `describe_reduction` says in one line what was locked and folded. Pure numpy.
"""
import numpy as np

from .errors import ModelError
from .inertial import Inertial
from .model import FoldedBody
from .urdf_limits import apply_override, off_chain_limits
from .urdf_reader import (child_link, joint_mimic, joint_motion, link_inertial, MOVING_TYPES,
                          moving_names, origin_transform)


class Locks:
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


def locked_values(locked_positions):
    """Return locked_joint_positions as a dict {name: rad or m}; each value a number."""
    given = dict(locked_positions or {})
    for name, value in given.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise ModelError(f'expected a number (rad or m), got {value!r}',
                             f'locked_joint_positions.{name}')
    return given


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


def chain_bodies(tree, path, moving, locks, base_link, notes):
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
