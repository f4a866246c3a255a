# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's URDF as a MuJoCo plant: the same mechanism, another engine's dynamics.

No rclpy. `build_plant` reads the URDF as the controller does (`core.urdf.load_chain`: the
chain base_link -> tip_link, the locked positions of the joints off it, every check and its
one-line reason), rewrites it for MuJoCo and compiles it:

- kept: base_link, the chain and every link that moves with it (branches off chain links,
  links beyond the tip), as bodies of their own with their URDF inertials; the links fixed to
  the base and everything above it do not move with the chain and are dropped (the base is
  MuJoCo's world frame, so gravity and the tip pose are in the base frame);
- joints off the chain become fixed joints at their locked position (origin times the joint
  motion), floating and planar ones at their zero configuration, as the controller folds them;
- a payload (`core.payload`, from ~/model_parameters) is a body of its own fixed to the link
  that holds it (`payload_urdf`), as the controller's model combines it into its last link;
- <visual>, <collision> and every other element are dropped: no geometry, no contact, no
  inertia from geometry; URDF joint <dynamics> (damping, friction) is kept, as MuJoCo reads it;
- options: armature = motor inertias (MuJoCo adds it to M_ii as eq. (20), (22) add I_m to
  A_ii), gravity, contacts off and no joint limits (no <limit> is copied: the free mechanism,
  no hard stops), static bodies not fused (the tip link stays a body), RK4 at
  1/(substeps rate_hz).

MuJoCo's compiler refuses inertials that are physical and that its dynamics handle: a moving
body without mass (PUMA 560 link 1: m = 0, I_yy = 0.35), a singular tensor (point masses, thin
rods), principal moments violating the triangle inequality (PUMA 560 link 3, which
`balanceinertia` would replace by their mean). Those links are compiled with a placeholder at
the same centre of mass and principal axes, and their exact mass and principal moments are
written into the compiled model (`body_mass`, `body_inertia`, then `mj_setConst`), so that
the plant carries the inertias as given. Anything else MuJoCo refuses is a `PlantError` with
its message on one line.
"""
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from ..core.kinematics import homogeneous, matrix_rpy
from ..core.payload import payload_urdf
from ..core.trajectory import quaternion_matrix
from ..core.urdf import load_chain
from ..core.urdf_reader import (chain_path, child_link, joint_motion, link_inertial, MOVING_TYPES,
                                origin_transform, read_tree)

CHAIN_JOINT_CHILDREN = ('parent', 'child', 'origin', 'axis', 'dynamics')   # no <limit>
INTEGRATORS = {'RK4': mujoco.mjtIntegrator.mjINT_RK4,
               'implicit': mujoco.mjtIntegrator.mjINT_IMPLICIT,
               'implicitfast': mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
               'Euler': mujoco.mjtIntegrator.mjINT_EULER}
DEFAULT_SUBSTEPS = 10
# An inertial at or below these is compiled as a placeholder and written exactly afterwards.
MIN_MASS = 1e-9                 # kg
MIN_RELATIVE_MOMENT = 1e-9      # smallest / largest principal moment
TRIANGLE_MARGIN = 1e-6          # I_a + I_b >= (1 + margin) I_c, else a placeholder


class PlantError(ValueError):
    """The plant cannot be built or run; str() is one line naming the problem."""


@dataclass(frozen=True, eq=False)
class Plant:
    """
    A compiled MuJoCo plant of a URDF chain.

    `model`: the mujoco.MjModel (read-only by convention: simulations copy it); `chain`: the
    controller's reading of the same URDF (`ChainModel`: joint names, limits, locked joints);
    `urdf`: the URDF text MuJoCo compiled; `qpos_index`, `dof_index` (n,): the chain joints'
    addresses in qpos and qvel, chain order; `tip_body`: id of the tip link's body; `restored`:
    links whose inertial was written after compiling (see the module docstring).
    """

    model: object
    chain: object
    urdf: str
    qpos_index: np.ndarray
    dof_index: np.ndarray
    tip_body: int
    restored: tuple = ()

    @property
    def n(self):
        """Return the number of chain joints n."""
        return self.chain.n

    @property
    def joint_names(self):
        """Return the chain joint names, in chain order."""
        return self.chain.joint_names

    @property
    def max_step_s(self):
        """Return the longest integration step, s: the model's timestep."""
        return float(self.model.opt.timestep)


def _set_origin(element, T):
    """Write T (4, 4) as the element's only <origin> (its first child)."""
    for old in element.findall('origin'):
        element.remove(old)
    xyz = ' '.join(repr(float(v)) for v in T[:3, 3])
    rpy = ' '.join(repr(float(v)) for v in matrix_rpy(T[:3, :3]))
    element.insert(0, ET.Element('origin', xyz=xyz, rpy=rpy))


def _principal(inertia):
    """Return (moments (3,) ascending, axes (3, 3) right-handed) of a symmetric tensor."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] = -axes[:, 0]
    return moments, axes


def needs_placeholder(inertial):
    """Return True when MuJoCo's compiler would refuse this inertial (see the module doc)."""
    d, _ = _principal(inertial.inertia)
    scale = max(abs(d[2]), 1e-300)
    return bool(inertial.mass <= MIN_MASS or d[0] <= MIN_RELATIVE_MOMENT * scale
                or d[0] + d[1] < (1.0 + TRIANGLE_MARGIN) * d[2])


def _placeholder(inertial):
    """Return an <inertial> MuJoCo accepts: same com and principal axes, regular moments."""
    d, axes = _principal(inertial.inertia)
    c = max(abs(d[2]), 1e-9)
    element = ET.Element('inertial')
    _set_origin(element, homogeneous(axes, inertial.com))
    ET.SubElement(element, 'mass', value=repr(float(max(inertial.mass, 1e-6))))
    ET.SubElement(element, 'inertia', ixx=repr(float(c)), iyy=repr(float(1.25 * c)),
                  izz=repr(float(1.5 * c)),
                  ixy='0', ixz='0', iyz='0')
    return element


def _kept_links(tree, chain):
    """Return the names of base_link, the chain's links and every link that moves with them."""
    path = chain_path(tree, chain.base_link, chain.tip_link)
    first = next(i for i, j in enumerate(path) if j.get('type') in MOVING_TYPES)
    keep = {chain.base_link} | {child_link(j) for j in path}
    stack = [child_link(j) for j in path[first:]]
    while stack:
        for joint in tree.children.get(stack.pop(), []):
            child = child_link(joint)
            if child not in keep:
                keep.add(child)
                stack.append(child)
    return keep


def _plant_link(link, exact):
    """Return the <link> for MuJoCo: the URDF inertial, or a placeholder noted in exact."""
    name = link.get('name')
    element = ET.Element('link', name=name)
    inertial = link_inertial(link)
    if needs_placeholder(inertial):     # also every link without <inertial> (mass 0)
        exact[name] = inertial
        element.append(_placeholder(inertial))
    else:
        element.append(link.find('inertial'))
    return element


def _joint_element(joint, jtype, tags):
    """Return a <joint> of the same name and type jtype holding joint's children of tags."""
    element = ET.Element('joint', name=joint.get('name'), type=jtype)
    for tag in tags:
        if joint.find(tag) is not None:
            element.append(joint.find(tag))
    return element


def _plant_joint(joint, chain, locked):
    """
    Return the <joint> for MuJoCo: a chain joint as given (no <limit>), else a fixed joint.

    Off the chain: at its locked position (locked: {name: rad or m}), floating and planar
    joints at their zero configuration.
    """
    name, jtype = joint.get('name'), joint.get('type')
    if name in chain.joint_names:
        return _joint_element(joint, jtype, CHAIN_JOINT_CHILDREN)
    if jtype == 'fixed':
        return _joint_element(joint, 'fixed', ('parent', 'child', 'origin'))
    T = origin_transform(joint)
    if jtype in MOVING_TYPES:
        if name not in locked:
            raise PlantError(f'joint {name!r} moves with the chain but has no locked '
                             'position in the controller model')
        T = T @ joint_motion(joint, locked[name])
    element = _joint_element(joint, 'fixed', ('parent', 'child'))
    _set_origin(element, T)
    return element


def plant_urdf(urdf_text, chain):
    """
    Return (URDF text for MuJoCo, {link: exact `Inertial`} of the placeholder links).

    chain: the `ChainModel` of the same text (`load_chain`), whose locked joints give the
    positions of the joints off the chain. See the module docstring for what is kept.
    """
    robot, tree = read_tree(urdf_text)
    keep = _kept_links(tree, chain)
    out = ET.Element('robot', name=robot or 'robot')
    exact = {}
    for name, link in tree.links.items():
        if name == chain.base_link:
            ET.SubElement(out, 'link', name=name)
        elif name in keep:
            out.append(_plant_link(link, exact))
    locked = {j.name: j.value for j in chain.locked_joints}
    for joint in tree.joints.values():
        child = child_link(joint)
        if child in keep and child != chain.base_link:
            out.append(_plant_joint(joint, chain, locked))
    ET.indent(out)
    return ET.tostring(out, encoding='unicode') + '\n', exact


def _mujoco_reason(exc):
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = '; '.join(lines).removeprefix('Error: ')
    return text.replace("Element name '", "element '")


def _restore(model, exact):
    """Write the exact inertials of the placeholder links into the compiled model."""
    for name, inertial in exact.items():
        body = model.body(name).id
        R = quaternion_matrix(np.roll(model.body_iquat[body], -1))[0]   # MuJoCo: w, x, y, z
        D = R.T @ inertial.inertia @ R
        scale = max(float(np.max(np.abs(inertial.inertia))), 1e-300)
        off = D - np.diag(np.diag(D))
        if np.max(np.abs(off)) > 1e-9 * scale + 1e-15 or not np.allclose(
                model.body_ipos[body], inertial.com, atol=1e-12):
            raise PlantError(f'link {name!r}: the compiled inertial frame is not the URDF '
                             'principal frame (cannot restore its inertia)')
        model.body_mass[body] = inertial.mass
        model.body_inertia[body] = np.diag(D)


def route_warnings(callback):
    """
    Send MuJoCo's warnings (e.g. 'Nan, Inf or huge value in QACC') to callback(text).

    Without it MuJoCo prints them and appends them to MUJOCO_LOG.TXT in the working directory.
    Process-wide (MuJoCo has one warning handler); callback=None restores MuJoCo's own.
    """
    mujoco.set_mju_user_warning(callback)


def build_plant(urdf_text, base_link, tip_link, motor_inertias=None, gravity=(0.0, 0.0, 0.0),
                locked_positions=None, rate_hz=1000.0, substeps=DEFAULT_SUBSTEPS,
                integrator='RK4', require_definite=True, payload=None):
    """
    Return the `Plant` of the URDF chain base_link -> tip_link.

    Arguments as `core.urdf.load_chain` (motor inertias kg m^2 -> armature, gravity m/s^2 in
    the base frame, locked positions rad or m) plus rate_hz (Hz, of the torque samples) and
    substeps (integration steps per sample period at most: max step 1 / (substeps rate_hz));
    integrator: a key of INTEGRATORS. Raises `ModelError` (as the controller would) or
    `PlantError` (MuJoCo refuses the model, or, with require_definite, the mass matrix is
    singular at q = 0 within the limits; False only checks that MuJoCo compiles the URDF,
    e.g. before the motor inertias that make it definite are known: a singular plant is then
    returned as compiled, not fit to simulate). payload: a `core.payload.Payload` held by its
    link, or None.
    """
    if integrator not in INTEGRATORS:
        raise PlantError(f'integrator {integrator!r}: expected one of {", ".join(INTEGRATORS)}')
    if not (math.isfinite(rate_hz) and rate_hz > 0.0) or int(substeps) < 1:
        raise PlantError(f'rate_hz={rate_hz!r}, substeps={substeps!r}: expected > 0 and >= 1')
    urdf_text = payload_urdf(urdf_text, payload)
    chain = load_chain(urdf_text, base_link, tip_link, motor_inertias, gravity,
                       locked_positions)
    text, exact = plant_urdf(urdf_text, chain)
    model = _compile(text, chain, INTEGRATORS[integrator], 1.0 / (float(rate_hz) * int(substeps)))
    _restore(model, exact)
    joints = [model.joint(name) for name in chain.joint_names]
    plant = Plant(model=model, chain=chain, urdf=text,
                  qpos_index=np.array([int(j.qposadr[0]) for j in joints]),
                  dof_index=np.array([int(j.dofadr[0]) for j in joints]),
                  tip_body=model.body(tip_link).id, restored=tuple(exact))
    if model.nq != chain.n or model.nv != chain.n:
        raise PlantError(f'the compiled plant has {model.nv} degrees of freedom, the chain '
                         f'{chain.n}')
    # Checked before mj_setConst, which factorizes M (a singular M: a MuJoCo warning).
    q = np.clip(np.zeros(chain.n), chain.lower, chain.upper)
    moments = np.linalg.eigvalsh(mass_matrix(plant, q))
    if not moments[0] > 1e-12 * max(moments[-1], 1e-300):
        if not require_definite:
            return plant        # compiled; not for simulation
        raise PlantError(f'the plant mass matrix is singular at q = {q.tolist()} (smallest '
                         f'eigenvalue {moments[0]:.3g}): a joint moves no inertia')
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return plant


def _compile(text, chain, integrator, timestep):
    """
    Return the MjModel of the plant URDF text, options set (module docstring).

    integrator: an mjtIntegrator; timestep: s. Joint limits need no option: no <limit> is
    copied, so no joint is limited.
    """
    try:
        spec = mujoco.MjSpec.from_string(text)
        spec.compiler.fusestatic = False
        spec.compiler.balanceinertia = False
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        for name, armature in zip(chain.joint_names, chain.motor_inertias):
            spec.joint(name).armature = float(armature)
        spec.option.gravity = [float(v) for v in chain.gravity]
        spec.option.integrator = integrator
        spec.option.timestep = timestep
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        return spec.compile()
    except Exception as exc:    # ValueError of the parser and the compiler
        raise PlantError(f'MuJoCo cannot compile the robot description: '
                         f'{_mujoco_reason(exc)}') from None


def plant_from_parameters(urdf_text, params, substeps=DEFAULT_SUBSTEPS, integrator='RK4',
                          require_definite=True):
    """
    Return the `Plant` of a URDF and the controller's ~/model_parameters.

    params: a `recording.model_parameters.ModelParameters` (chain, motor inertias kg m^2,
    gravity m/s^2, rate_hz, locked joint positions, payload); require_definite as
    `build_plant`.
    """
    return build_plant(urdf_text, params.base_link, params.tip_link,
                       list(params.motor_inertias) or None, list(params.gravity),
                       dict(params.locked_joint_positions) or None, params.rate_hz, substeps,
                       integrator, require_definite, params.payload)


def _state_data(plant, q, dq=None):
    data = mujoco.MjData(plant.model)
    data.qpos[plant.qpos_index] = q
    if dq is not None:
        data.qvel[plant.dof_index] = dq
    return data


def mass_matrix(plant, q):
    """Return MuJoCo's joint-space mass matrix (n, n) at q (n,), armature included."""
    data = _state_data(plant, q)
    # M alone (composite rigid bodies), not mj_forward: its factorization of a singular M
    # writes a warning to MUJOCO_LOG.TXT in the working directory.
    mujoco.mj_kinematics(plant.model, data)
    mujoco.mj_comPos(plant.model, data)
    mujoco.mj_crb(plant.model, data)
    M = np.zeros((plant.model.nv, plant.model.nv))
    if hasattr(data, 'qM'):     # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(plant.model, M, data.qM)
    else:                       # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(plant.model, data, M)
    return M[np.ix_(plant.dof_index, plant.dof_index)]


def bias_forces(plant, q, dq):
    """Return MuJoCo's C(q, q') q' + G(q) (n,), N m or N, at q, dq (n,) (qfrc_bias)."""
    data = _state_data(plant, q, dq)
    mujoco.mj_forward(plant.model, data)
    return data.qfrc_bias[plant.dof_index].copy()


def tip_pose(plant, q):
    """Return the tip positions (N, 3) m and rotations (N, 3, 3) in the base frame, q (N, n)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    data = mujoco.MjData(plant.model)
    x = np.empty((len(q), 3))
    R = np.empty((len(q), 3, 3))
    for k, row in enumerate(q):
        data.qpos[plant.qpos_index] = row
        mujoco.mj_kinematics(plant.model, data)
        x[k] = data.xpos[plant.tip_body]
        R[k] = data.xmat[plant.tip_body].reshape(3, 3)
    return x, R
