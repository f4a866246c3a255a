# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Test chains as URDF strings: the paper's arm and random (seeded) chains with physical inertias.

Every random chain is reproducible from its seed. Inertia tensors are built from principal
moments that satisfy the triangle inequality (I_c < I_a + I_b, strictly) turned by a random
rotation, so they are full tensors (products of inertia) of a physical body. Numbers are written
with repr() so that our loader and Pinocchio's parser read the same doubles.
"""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from primary_controller.core.urdf import load_chain
from primary_controller.control.controller_config import config_from_file

REPO = Path(__file__).resolve().parents[1]
PAPER_URDF_PATH = REPO / 'config' / 'paper_2dof.urdf'
G_EARTH = (0.0, 0.0, -9.81)


def paper_urdf():
    """Return the text of config/paper_2dof.urdf."""
    return PAPER_URDF_PATH.read_text()


def paper_model(motors=True):
    """
    Return the paper's ChainModel (base_link -> payload), as the node builds it.

    config/paper_2dof.yaml (`controller_config.config_from_file`): the paper's motor inertias;
    motors=False: the URDF alone.
    """
    if motors:
        return config_from_file().model
    return load_chain(paper_urdf(), 'base_link', 'payload')


# ---------------------------------------------------------------------------- random numbers


def random_rotation(rng):
    """Return a uniformly random rotation matrix (from a normalised Gaussian quaternion)."""
    w, x, y, z = rng.normal(size=4)
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def random_inertia(rng, scale=0.01):
    """
    Return a physical inertia tensor (3, 3), kg m^2.

    Principal moments a, b, c with |a - b| < c < a + b, turned by a random rotation (so it has
    products of inertia).
    """
    a, b = scale * rng.uniform(0.5, 1.5, size=2)
    c = abs(a - b) + (a + b - abs(a - b)) * rng.uniform(0.1, 0.9)
    R = random_rotation(rng)
    inertia = R @ np.diag([a, b, c]) @ R.T
    return 0.5 * (inertia + inertia.T)


def random_unit(rng):
    """Return a random unit vector (3,)."""
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_rpy(rng, amplitude=np.pi):
    """Return random roll, pitch, yaw (rad)."""
    return rng.uniform(-amplitude, amplitude, size=3)


# ---------------------------------------------------------------------------- URDF builder


@dataclass
class LinkSpec:
    """A URDF link; mass None means no <inertial> element."""

    name: str
    mass: float = None
    com: tuple = (0.0, 0.0, 0.0)
    com_rpy: tuple = (0.0, 0.0, 0.0)
    inertia: np.ndarray = None


@dataclass
class JointSpec:
    """A URDF joint; limit None means no <limit> element."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    limit: dict = field(default_factory=lambda: {'lower': -3.0, 'upper': 3.0,
                                                 'effort': 100.0, 'velocity': 10.0})


_INERTIA_KEYS = (('ixx', (0, 0)), ('ixy', (0, 1)), ('ixz', (0, 2)), ('iyy', (1, 1)),
                 ('iyz', (1, 2)), ('izz', (2, 2)))


def _num(values):
    return ' '.join(repr(float(v)) for v in np.ravel(values))


def urdf_string(name, links, joints):
    """Return the URDF text of a robot made of LinkSpec and JointSpec objects."""
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">']
    for link in links:
        if link.mass is None:
            out.append(f'  <link name="{link.name}"/>')
            continue
        inertia = np.zeros((3, 3)) if link.inertia is None else np.asarray(link.inertia)
        out += [
            f'  <link name="{link.name}">',
            '    <inertial>',
            f'      <origin xyz="{_num(link.com)}" rpy="{_num(link.com_rpy)}"/>',
            f'      <mass value="{float(link.mass)!r}"/>',
            '      <inertia ' + ' '.join(
                f'{key}="{float(inertia[i, j])!r}"' for key, (i, j) in _INERTIA_KEYS) + '/>',
            '    </inertial>',
            '  </link>',
        ]
    for joint in joints:
        out += [
            f'  <joint name="{joint.name}" type="{joint.type}">',
            f'    <parent link="{joint.parent}"/>',
            f'    <child link="{joint.child}"/>',
            f'    <origin xyz="{_num(joint.xyz)}" rpy="{_num(joint.rpy)}"/>',
        ]
        if joint.type != 'fixed':
            out.append(f'    <axis xyz="{_num(joint.axis)}"/>')
            if joint.limit is not None:
                attrs = ' '.join(f'{k}="{float(v)!r}"' for k, v in joint.limit.items())
                out.append(f'    <limit {attrs}/>')
        out.append('  </joint>')
    out.append('</robot>')
    return '\n'.join(out) + '\n'


def _random_link(rng, name, scale=0.3):
    return LinkSpec(name, mass=float(rng.uniform(0.5, 3.0)),
                    com=tuple(rng.uniform(-scale, scale, size=3)),
                    com_rpy=tuple(random_rpy(rng)), inertia=random_inertia(rng))


@dataclass(frozen=True)
class Chain:
    """A test chain: URDF text, base and tip links, and the gravity (m/s^2, base frame)."""

    name: str
    urdf: str
    base_link: str
    tip_link: str
    gravity: tuple = (0.0, 0.0, 0.0)

    def model(self, motor_inertias=None):
        """Return the ChainModel of this chain."""
        return load_chain(self.urdf, self.base_link, self.tip_link,
                          motor_inertias=motor_inertias, gravity=self.gravity)


def planar_chain(lengths=(0.4, 0.3, 0.2), name='planar'):
    """Return a planar nR arm (z axes, links along x, coms mid-link, no gravity)."""
    links = [LinkSpec('base_link')]
    joints = []
    parent, x = 'base_link', 0.0
    for i, length in enumerate(lengths):
        child = f'link{i + 1}'
        links.append(LinkSpec(child, mass=1.0 + 0.5 * i, com=(length / 2.0, 0.0, 0.0),
                              inertia=np.diag([1e-4, 0.01, 0.01])))
        joints.append(JointSpec(f'joint{i + 1}', 'revolute', parent, child, xyz=(x, 0.0, 0.0),
                                limit={'lower': -10.0, 'upper': 10.0, 'effort': 100.0,
                                       'velocity': 50.0}))
        parent, x = child, length
    links.append(LinkSpec('tool'))
    joints.append(JointSpec('tool_joint', 'fixed', parent, 'tool', xyz=(x, 0.0, 0.0)))
    return Chain(name, urdf_string(name, links, joints), 'base_link', 'tool')


def prismatic_chain(seed=1):
    """Return a 3-joint chain revolute - prismatic (random axis) - revolute, rpy origins."""
    rng = np.random.default_rng(seed)
    links = [LinkSpec('base_link')] + [_random_link(rng, f'link{i}') for i in (1, 2, 3)]
    joints = [
        JointSpec('j1', 'revolute', 'base_link', 'link1', xyz=(0.0, 0.0, 0.1)),
        JointSpec('j2', 'prismatic', 'link1', 'link2', xyz=tuple(rng.uniform(-0.3, 0.3, 3)),
                  rpy=tuple(random_rpy(rng)), axis=tuple(random_unit(rng)),
                  limit={'lower': -0.5, 'upper': 0.5, 'effort': 200.0, 'velocity': 1.0}),
        JointSpec('j3', 'revolute', 'link2', 'link3', xyz=tuple(rng.uniform(-0.3, 0.3, 3)),
                  rpy=tuple(random_rpy(rng)), axis=(1.0, 0.0, 0.0)),
    ]
    return Chain('prismatic', urdf_string('prismatic', links, joints), 'base_link', 'link3')


def gravity_chain(seed=2):
    """
    Return a 4-joint chain on a tilted base (fixed world -> base_link with rpy), in gravity.

    Gravity [0, 0, -9.81] acts in `world`, the chain's base; the tilt makes it act along every
    axis of base_link. Joint types: revolute about x, y, z and a prismatic one.
    """
    rng = np.random.default_rng(seed)
    links = [LinkSpec('world'), _random_link(rng, 'base_link')]
    links += [_random_link(rng, f'link{i}') for i in (1, 2, 3, 4)]
    joints = [JointSpec('tilt', 'fixed', 'world', 'base_link', xyz=(0.1, -0.2, 0.3),
                        rpy=(0.3, -0.5, 0.7))]
    axes = [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    types = ['revolute', 'revolute', 'prismatic', 'revolute']
    parent = 'base_link'
    for i in range(4):
        child = f'link{i + 1}'
        joints.append(JointSpec(f'j{i + 1}', types[i], parent, child,
                                xyz=tuple(rng.uniform(-0.3, 0.3, 3)),
                                rpy=tuple(random_rpy(rng, 0.5)), axis=axes[i]))
        parent = child
    return Chain('gravity', urdf_string('gravity', links, joints), 'world', 'link4', G_EARTH)


def _revolute_joints(rng, count, unaligned, reach):
    """
    Return revolute joints j1..jcount base_link -> link1 ->.

    Random origins within +-reach m and rpy, random unit axes on the joints of index in
    `unaligned`, z otherwise.
    """
    joints, parent = [], 'base_link'
    for i in range(count):
        child = f'link{i + 1}'
        axis = tuple(random_unit(rng)) if i in unaligned else (0.0, 0.0, 1.0)
        joints.append(JointSpec(f'j{i + 1}', 'revolute', parent, child,
                                xyz=tuple(rng.uniform(-reach, reach, 3)),
                                rpy=tuple(random_rpy(rng)), axis=axis,
                                limit={'lower': -6.0, 'upper': 6.0, 'effort': 100.0,
                                       'velocity': 10.0}))
        parent = child
    return joints


def six_r_chain(seed=3, gravity=G_EARTH):
    """
    Return a 6R chain: random rpy origins, unaligned axes on joints 2 and 5, a tool frame.

    Full inertia tensors with rotated inertial frames.
    """
    rng = np.random.default_rng(seed)
    links = [LinkSpec('base_link')] + [_random_link(rng, f'link{i}', 0.15) for i in range(1, 7)]
    links.append(LinkSpec('tool', mass=0.2, com=(0.0, 0.0, 0.02), inertia=random_inertia(
        rng, 1e-4)))
    joints = _revolute_joints(rng, 6, (1, 4), 0.25)
    joints.append(JointSpec('tool_joint', 'fixed', 'link6', 'tool', xyz=(0.05, 0.02, 0.1),
                            rpy=(0.1, 0.2, 0.3)))
    return Chain('six_r', urdf_string('six_r', links, joints), 'base_link', 'tool', gravity)


def seven_r_chain(seed=7, gravity=G_EARTH):
    """
    Return a redundant 7R chain (pose task, one degree of redundancy).

    Random rpy origins, unaligned axes on joints 2, 4 and 6, full inertia tensors.
    """
    rng = np.random.default_rng(seed)
    links = [LinkSpec('base_link')] + [_random_link(rng, f'link{i}', 0.12) for i in range(1, 8)]
    joints = _revolute_joints(rng, 7, (1, 3, 5), 0.2)
    return Chain('seven_r', urdf_string('seven_r', links, joints), 'base_link', 'link7',
                 gravity)


def folded_chain(seed=4):
    """
    Return a 3-joint chain with fixed joints to fold, on and off the path, in gravity.

    base_link -j1 (rev)- link1 -fix_a (fixed)- link1b -j2 (rev)- link2 -j3 (prismatic)- link3
    -tool_joint (fixed)- tool; off the path: sensor (fixed to link1), sensor_cap (fixed to
    sensor, nested), and stand (fixed to base_link, never moves). All carry mass.
    """
    rng = np.random.default_rng(seed)
    names = ['link1', 'link1b', 'link2', 'link3', 'tool', 'sensor', 'sensor_cap', 'stand']
    links = [LinkSpec('base_link')] + [_random_link(rng, name, 0.2) for name in names]

    def origin():
        return {'xyz': tuple(rng.uniform(-0.3, 0.3, 3)), 'rpy': tuple(random_rpy(rng))}

    joints = [
        JointSpec('j1', 'revolute', 'base_link', 'link1', axis=(0.0, 0.0, 1.0), **origin()),
        JointSpec('fix_a', 'fixed', 'link1', 'link1b', **origin()),
        JointSpec('j2', 'revolute', 'link1b', 'link2', axis=(0.0, 1.0, 0.0), **origin()),
        JointSpec('j3', 'prismatic', 'link2', 'link3', axis=tuple(random_unit(rng)),
                  limit={'lower': -0.4, 'upper': 0.4, 'effort': 100.0, 'velocity': 1.0},
                  **origin()),
        JointSpec('tool_joint', 'fixed', 'link3', 'tool', **origin()),
        JointSpec('sensor_joint', 'fixed', 'link1', 'sensor', **origin()),
        JointSpec('cap_joint', 'fixed', 'sensor', 'sensor_cap', **origin()),
        JointSpec('stand_joint', 'fixed', 'base_link', 'stand', **origin()),
    ]
    return Chain('folded', urdf_string('folded', links, joints), 'base_link', 'tool',
                 (0.0, -3.0, -9.0))


def random_states(model, count, seed=0, speed=2.0):
    """Return random q, dq, ddq (count, n) inside the position limits (finite ones)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lower), model.lower, -np.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, np.pi)
    q = lo + (hi - lo) * rng.uniform(0.05, 0.95, size=(count, model.n))
    dq = rng.uniform(-speed, speed, size=(count, model.n))
    ddq = rng.uniform(-2 * speed, 2 * speed, size=(count, model.n))
    return q, dq, ddq


def pin_chains():
    """Return the chains compared with Pinocchio (all with a fixed base, no continuous joint)."""
    return [prismatic_chain(), gravity_chain(), six_r_chain(), seven_r_chain(), folded_chain(),
            Chain('paper', paper_urdf(), 'base_link', 'payload')]


def all_models():
    """Return {name: ChainModel} of every test chain (paper with its motor inertias)."""
    models = {chain.name: chain.model() for chain in pin_chains()}
    models['paper'] = paper_model()
    models['planar3'] = planar_chain().model()
    return models
