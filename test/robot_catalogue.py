# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Real robot descriptions (the PyPI package example-robot-data) and Pinocchio's model of them.

`CATALOGUE` lists base -> tip chains of the URDFs as shipped: arms with grippers and hands
(mimic joints), chains whose tip leaves a hand or half an arm beyond it, torso chains with a
second arm and a head hanging off them, point masses and rods, CAD limits (effort="0"), a
prismatic torso, continuous joints, and a xacro file (test/data) that includes the real Panda.
`pinocchio_reference` builds Pinocchio's model of the whole file and locks every joint that is
not on the chain at the position our model locked it at (`pin.buildReducedModel`), so the two
are compared on the same mechanism.
"""
from dataclasses import dataclass
from pathlib import Path
import re

import numpy as np

DATA = Path(__file__).resolve().parent / 'data'
G_WORLD = np.array([0.0, 0.0, -9.81])


def robots_directory():
    """
    Return example-robot-data's robots/ directory (a test dependency).

    Its PyPI wheel holds the files under cmeel.prefix/share, without a Python module.
    """
    from importlib.metadata import distribution
    return Path(distribution('example-robot-data').locate_file(
        'cmeel.prefix/share/example-robot-data/robots'))


@dataclass(frozen=True)
class CatalogueChain:
    """One chain of a real robot file: path under robots/ (or test/data), base and tip."""

    name: str
    file: str
    base_link: str
    tip_link: str
    xacro_arguments: tuple = ()

    def path(self):
        if self.file.startswith('data/'):
            return DATA / self.file[len('data/'):]
        return robots_directory() / self.file

    def urdf(self):
        """Return the URDF text (a .xacro file expanded with its arguments)."""
        from primary_controller.control.robot_description import read_description
        arguments = [a.replace('ROBOTS/', f'{robots_directory()}/') for a in self.xacro_arguments]
        return read_description(str(self.path()), arguments)


CATALOGUE = [
    CatalogueChain('ur3', 'ur_description/urdf/ur3_robot.urdf', 'base_link', 'tool0'),
    CatalogueChain('ur3_gripper', 'ur_description/urdf/ur3_gripper.urdf', 'base_link', 'tool0'),
    CatalogueChain('ur5', 'ur_description/urdf/ur5_robot.urdf', 'base_link', 'tool0'),
    CatalogueChain('ur5_gripper', 'ur_description/urdf/ur5_gripper.urdf', 'world', 'ee_link'),
    CatalogueChain('ur10', 'ur_description/urdf/ur10_robot.urdf', 'base_link', 'tool0'),
    CatalogueChain('panda', 'panda_description/urdf/panda.urdf', 'panda_link0', 'panda_link8'),
    CatalogueChain('panda_tcp', 'panda_description/urdf/panda.urdf', 'panda_link0',
                   'panda_hand_tcp'),
    CatalogueChain('panda_to_link4', 'panda_description/urdf/panda.urdf', 'panda_link0',
                   'panda_link4'),
    CatalogueChain('panda_xacro', 'data/panda_with_tool.urdf.xacro', 'panda_link0',
                   'tool_tip', ('panda_urdf:=' + 'ROBOTS/panda_description/urdf/panda.urdf',
                                'tool_mass:=1.5')),
    CatalogueChain('kinova_jaco2', 'kinova_description/robots/kinova.urdf', 'base',
                   'j2s6s200_end_effector'),
    CatalogueChain('xarm7', 'xarm_description/urdf/xarm7.urdf', 'world', 'link_eef'),
    CatalogueChain('z1', 'z1_description/urdf/z1.urdf', 'link00', 'link06'),
    CatalogueChain('g1_left_arm', 'g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf',
                   'torso_link', 'left_wrist_yaw_link'),
    CatalogueChain('g1_waist_right_arm', 'g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf',
                   'pelvis', 'right_wrist_yaw_link'),
    CatalogueChain('g1_left_leg', 'g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf',
                   'pelvis', 'left_ankle_roll_link'),
    CatalogueChain('so100', 'so_arm_description/urdf/so100.urdf', 'base', 'gripper'),
    CatalogueChain('so101', 'so_arm_description/urdf/so101.urdf', 'base_link', 'gripper_link'),
    CatalogueChain('pr2_left_arm', 'pr2_description/urdf/pr2.urdf', 'torso_lift_link',
                   'l_gripper_palm_link'),
    CatalogueChain('pr2_torso_right_arm', 'pr2_description/urdf/pr2.urdf', 'base_link',
                   'r_gripper_palm_link'),
    CatalogueChain('talos_torso_left_arm', 'talos_data/robots/talos_full_v2.urdf', 'base_link',
                   'arm_left_7_link'),
    CatalogueChain('talos_left_leg', 'talos_data/robots/talos_full_v2.urdf', 'base_link',
                   'leg_left_6_link'),
    CatalogueChain('talos_left_arm', 'talos_data/robots/talos_left_arm.urdf', 'arm_left_1_link',
                   'arm_left_7_link'),
    CatalogueChain('baxter_left_arm', 'baxter_description/urdf/baxter.urdf', 'base',
                   'left_gripper'),
    CatalogueChain('baxter_right_arm', 'baxter_description/urdf/baxter.urdf', 'base',
                   'right_gripper'),
    CatalogueChain('tiago_arm', 'tiago_description/robots/tiago.urdf', 'torso_lift_link',
                   'arm_tool_link'),
    CatalogueChain('icub_torso_left_arm', 'icub_description/robots/icub.urdf', 'root_link',
                   'l_hand'),
    CatalogueChain('icub_right_leg', 'icub_description/robots/icub.urdf', 'root_link', 'r_foot'),
    CatalogueChain('double_pendulum', 'double_pendulum_description/urdf/double_pendulum.urdf',
                   'base_link', 'link2'),
    CatalogueChain('double_pendulum_continuous',
                   'double_pendulum_description/urdf/double_pendulum_continuous.urdf',
                   'base_link', 'link2'),
    CatalogueChain('two_dof', 'asr_twodof_description/urdf/TwoDofs.urdf', 'world', 'Tip'),
]


@dataclass
class PinocchioReference:
    """Pinocchio's model of the whole file with every joint off the chain locked."""

    model: object
    data: object
    gravity_in_base: np.ndarray     # the world's gravity in base_link axes, for our model
    continuous: np.ndarray          # per chain joint: True where Pinocchio uses (cos, sin)

    def configuration(self, q):
        """Return Pinocchio's q vector of the chain joint values q (n,)."""
        parts = []
        for value, rubx in zip(q, self.continuous):
            parts += [np.cos(value), np.sin(value)] if rubx else [value]
        return np.array(parts)

    def rnea(self, q, dq, ddq):
        import pinocchio as pin
        return np.array([pin.rnea(self.model, self.data, self.configuration(q[k]), dq[k], ddq[k])
                         for k in range(len(q))])

    def crba(self, q):
        import pinocchio as pin
        out = []
        for k in range(len(q)):
            M = np.array(pin.crba(self.model, self.data, self.configuration(q[k])))
            out.append(np.triu(M) + np.triu(M, 1).T)
        return np.array(out)

    def gravity(self, q):
        import pinocchio as pin
        return np.array([pin.computeGeneralizedGravity(self.model, self.data,
                                                       self.configuration(q[k]))
                         for k in range(len(q))])


def pinocchio_reference(urdf, model):
    """
    Return the `PinocchioReference` of `model` (our ChainModel of the same URDF).

    The joints we locked at our values (mimic joints included), the others at 0 or the nearest
    limit.
    """
    import pinocchio as pin
    # Pinocchio's buildReducedModel cannot tell a joint from a link of the same name (SO-100's
    # joint and link 'gripper'): such joints get another name in Pinocchio's copy.
    links = set(re.findall(r'<link\s+name="([^"]+)"', urdf))
    renamed = {name: name + '__joint' for name in re.findall(r'<joint\s+name="([^"]+)"', urdf)
               if name in links}
    for name, new in renamed.items():
        urdf = re.sub(rf'(<joint\s+name=")({re.escape(name)})(")', rf'\g<1>{new}\3', urdf)
        urdf = re.sub(rf'(<mimic\s+joint=")({re.escape(name)})(")', rf'\g<1>{new}\3', urdf)
    full = pin.buildModelFromXML(urdf)
    locked = {renamed.get(j.name, j.name): j.value for j in model.locked_joints}
    q_ref = pin.neutral(full)
    for i in range(1, full.njoints):
        name, iq, nq = full.names[i], full.idx_qs[i], full.nqs[i]
        if nq == 1:
            lo, hi = full.lowerPositionLimit[iq], full.upperPositionLimit[iq]
            q_ref[iq] = locked.get(name, min(max(0.0, lo), hi))
        elif nq == 2:
            value = locked.get(name, 0.0)
            q_ref[iq:iq + 2] = np.cos(value), np.sin(value)
    chain = [renamed.get(name, name) for name in model.joint_names]
    lock_ids = [i for i in range(1, full.njoints) if full.names[i] not in chain]
    reduced = pin.buildReducedModel(full, lock_ids, q_ref)
    assert list(reduced.names)[1:] == chain, list(reduced.names)
    data = full.createData()
    pin.framesForwardKinematics(full, data, q_ref)
    R_base = data.oMf[full.getFrameId(model.base_link, pin.BODY)].rotation
    reduced.gravity.linear = G_WORLD
    continuous = np.array([reduced.nqs[i] == 2 for i in range(1, reduced.njoints)])
    return PinocchioReference(reduced, reduced.createData(), R_base.T @ G_WORLD, continuous)
