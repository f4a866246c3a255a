# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Pinocchio's RNEA of a recorded robot: the reference of `compare_run --reference pinocchio`.

Built from what the run records, not from the controller's model: the URDF text (Pinocchio
parses it), base_link, tip_link, motor inertias, gravity and the locked positions of
~/model_parameters. The chain is Pinocchio's own path from base_link to tip_link (its moving
joints must be the run's joints, in order); every other joint is locked by
`pinocchio.buildReducedModel` (which folds what it carries into the chain, as
`core.urdf_reduction` does) at its recorded position, a mimic joint at multiplier x leader +
offset (read from the URDF here), any other at 0 or its nearest limit (joints above base_link:
they only place the base, whose gravity is turned into Pinocchio's world frame). Motor inertias
are the reduced model's armature (I_m q'' in rnea, as in eq. (20), (22)); a recorded payload is
a body appended to the joint that moves its link (`Model.appendBodyToJoint`, at the link's
frame). Pinocchio is imported when a reference is built (`pinocchio_version`: ImportError
without it).
"""
import xml.etree.ElementTree as ET

import numpy as np


def pinocchio_version():
    """Return the version of the installed Pinocchio (raises ImportError without it)."""
    import pinocchio
    return pinocchio.__version__


def _distinct_joint_names(urdf):
    """
    Return (URDF text, {joint: its name in that text}) with no joint named as a link.

    buildReducedModel cannot tell a joint from a link of the same name (SO-100's 'gripper'):
    such joints (and the mimic tags naming them) get the suffix '__joint'.
    """
    root = ET.fromstring(urdf)
    links = {link.get('name') for link in root.iter('link')}
    renamed = {j.get('name'): j.get('name') + '__joint' for j in root.iter('joint')
               if j.get('name') in links}
    if not renamed:
        return urdf, {}
    for joint in root.iter('joint'):
        joint.set('name', renamed.get(joint.get('name'), joint.get('name')))
        for mimic in joint.iter('mimic'):
            mimic.set('joint', renamed.get(mimic.get('joint'), mimic.get('joint')))
    return ET.tostring(root, encoding='unicode'), renamed


def _mimics(urdf):
    """Return {joint: (leader, multiplier, offset)} of the URDF's <mimic> tags."""
    out = {}
    for joint in ET.fromstring(urdf).iter('joint'):
        mimic = joint.find('mimic')
        if mimic is not None:
            out[joint.get('name')] = (mimic.get('joint'), float(mimic.get('multiplier', 1.0)),
                                      float(mimic.get('offset', 0.0)))
    return out


def _locked_value(name, locked, mimics, limits, depth=0):
    """Return the position of a locked joint: recorded, its leader's mimic, or 0 / limit."""
    if name in mimics and depth <= len(mimics):
        leader, multiplier, offset = mimics[name]
        return multiplier * _locked_value(leader, locked, mimics, limits, depth + 1) + offset
    if name in locked:
        return float(locked[name])
    lower, upper = limits.get(name, (-np.inf, np.inf))
    return float(min(max(0.0, lower), upper))


class PinocchioChain:
    """Pinocchio's reduced model of a recorded robot (see the module docstring)."""

    def __init__(self, urdf, base_link, tip_link, joint_names, motor_inertias, gravity,
                 locked_positions, payload=None):
        """
        Build it: joint_names (the run's, checked), gravity m/s^2 in base_link axes.

        locked_positions: {joint: rad or m} as ~/model_parameters records them; payload: its
        (link, mass kg, center_of_mass (3,) m, inertia [ixx, iyy, izz, ixy, ixz, iyz] kg m^2)
        or None. Raises ValueError naming what Pinocchio cannot build, ImportError without
        Pinocchio.
        """
        import pinocchio as pin
        self.version = pin.__version__
        text, renamed = _distinct_joint_names(urdf)
        try:
            full = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f'pinocchio cannot read the recorded URDF: {exc}') from None
        frames = {}
        for link in (base_link, tip_link):
            if not full.existBodyName(link):
                raise ValueError(f'pinocchio: no link {link!r} in the recorded URDF')
            frames[link] = full.getFrameId(link, pin.BODY)
        chain = self._chain_joints(full, frames[base_link], frames[tip_link])
        expected = [renamed.get(name, name) for name in joint_names]
        if [full.names[i] for i in chain] != expected:
            raise ValueError(f'pinocchio: the chain {base_link!r} -> {tip_link!r} has the joints '
                             f'{[full.names[i] for i in chain]}, the run {list(joint_names)}')
        q_ref = self._locked_configuration(full, text, locked_positions, renamed)
        locked = [i for i in range(1, full.njoints) if i not in chain]
        self.model = pin.buildReducedModel(full, locked, q_ref) if locked else full
        data = full.createData()
        pin.framesForwardKinematics(full, data, q_ref)
        R_world_base = np.array(data.oMf[frames[base_link]].rotation)
        self.model.gravity.linear = R_world_base @ np.asarray(gravity, dtype=float)
        self.model.armature = np.asarray(motor_inertias, dtype=float)
        if payload is not None:
            self._hold(self.model, *payload)
        self.data = self.model.createData()
        self.count_locked = len(locked)
        self.two_q = np.array([self.model.nqs[i] == 2 for i in range(1, self.model.njoints)])

    @staticmethod
    def _hold(model, link, mass, center_of_mass, inertia):
        """Append the payload's body to the joint that moves link, at link's frame."""
        import pinocchio as pin
        ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        frame = model.frames[model.getFrameId(link, pin.BODY)]
        model.appendBodyToJoint(frame.parentJoint, pin.Inertia(
            float(mass), np.asarray(center_of_mass, dtype=float), tensor), frame.placement)

    @staticmethod
    def _chain_joints(full, base_frame, tip_frame):
        """Return Pinocchio's joint ids from base_link down to tip_link (ValueError if none)."""
        top = full.frames[base_frame].parentJoint
        joint, chain = full.frames[tip_frame].parentJoint, []
        while joint != top and joint != 0:
            chain.append(joint)
            joint = full.parents[joint]
        if joint != top or not chain:
            raise ValueError(f'pinocchio: {full.frames[tip_frame].name!r} does not move below '
                             f'{full.frames[base_frame].name!r}')
        return chain[::-1]

    @staticmethod
    def _locked_configuration(full, text, locked_positions, renamed):
        """Return the full model's configuration with every joint at its locked position."""
        import pinocchio as pin
        locked = {renamed.get(k, k): v for k, v in locked_positions.items()}
        mimics = _mimics(text)
        limits = {}
        for i in range(1, full.njoints):
            if full.nqs[i] == 1:
                iq = full.idx_qs[i]
                limits[full.names[i]] = (full.lowerPositionLimit[iq],
                                         full.upperPositionLimit[iq])
        q_ref = pin.neutral(full)
        for i in range(1, full.njoints):
            name, iq, nq = full.names[i], full.idx_qs[i], full.nqs[i]
            if nq == 1:
                q_ref[iq] = _locked_value(name, locked, mimics, limits)
            elif nq == 2 and full.nvs[i] == 1:       # a continuous joint: (cos, sin)
                value = _locked_value(name, locked, mimics, {})
                q_ref[iq:iq + 2] = np.cos(value), np.sin(value)
        return q_ref

    def configurations(self, q):
        """Return the Pinocchio configuration vectors, (N, nq), of chain positions q (N, n)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        parts = [np.stack([np.cos(q[:, j]), np.sin(q[:, j])], axis=1) if two
                 else q[:, j:j + 1] for j, two in enumerate(self.two_q)]
        return np.concatenate(parts, axis=1)

    def rnea(self, q, dq, ddq):
        """Return Q (N, n) = pinocchio.rnea at each sample of q, q', q'' (N, n)."""
        import pinocchio as pin
        dq, ddq = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (dq, ddq))
        return np.array([pin.rnea(self.model, self.data, c, v, a)
                         for c, v, a in zip(self.configurations(q), dq, ddq)])


def recorded_chain(model):
    """
    Return the `PinocchioChain` of a recorded run's model (its recorded fields only).

    model: the `ChainModel` that `ModelParameters.chain` rebuilt from the run; only what the run
    recorded is taken from it: the URDF text, base and tip links, joint names, motor inertias,
    gravity, the locked positions (~/model_parameters' locked_joint_positions: mimic joints
    are not recorded, their positions come from the URDF) and the payload.
    """
    locked = {j.name: j.value for j in model.locked_joints if not j.mimic_of}
    return PinocchioChain(model.description, model.base_link, model.tip_link,
                          model.joint_names, model.motor_inertias, model.gravity, locked,
                          model.payload)
