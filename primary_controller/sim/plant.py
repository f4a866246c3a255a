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
- <visual>, <collision> and every other element are dropped: no geometry, no contact, no
  inertia from geometry; URDF joint <dynamics> (damping, friction) is kept, as MuJoCo reads it;
- options: armature = motor inertias (MuJoCo adds it to M_ii as eq. (20), (22) add I_m to
  A_ii), gravity, contacts and joint limits off (the free mechanism, no hard stops), static
  bodies not fused (the tip link stays a body), RK4 at 1/(substeps rate_hz).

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

from ..core.kinematics import homogeneous, rotation_about_axis, rpy_matrix
from ..core.trajectory import quaternion_matrix
from ..core.urdf import load_chain, parse_urdf

MOVING_TYPES = ('revolute', 'continuous', 'prismatic')
JOINT_CHILDREN = ('parent', 'child', 'origin', 'axis', 'dynamics')   # <limit>: no hard stops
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
    addresses in qpos and qvel, chain order; `tip_body`: id of the tip link's body; `max_step_s`:
    the longest integration step, s; `restored`: links whose inertial was written after
    compiling (see the module docstring).
    """

    model: object
    chain: object
    urdf: str
    qpos_index: np.ndarray
    dof_index: np.ndarray
    tip_body: int
    max_step_s: float
    restored: tuple = ()

    @property
    def n(self):
        """Return the number of chain joints n."""
        return self.chain.n

    @property
    def joint_names(self):
        """Return the chain joint names, in chain order."""
        return self.chain.joint_names


def _numbers(element, attr, default):
    text = element.get(attr) if element is not None else None
    return np.array([float(v) for v in text.split()] if text else default, dtype=float)


def _origin(element):
    """Return the (4, 4) transform of an element's <origin> (identity when absent)."""
    origin = element.find('origin')
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(_numbers(origin, 'rpy', [0.0, 0.0, 0.0]))
    T[:3, 3] = _numbers(origin, 'xyz', [0.0, 0.0, 0.0])
    return T


def matrix_rpy(R):
    """Return URDF (roll, pitch, yaw) of a rotation R (3, 3) = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = np.asarray(R, dtype=float)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:      # pitch = +-pi/2: roll and yaw share an axis
        return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _set_origin(element, T):
    for old in element.findall('origin'):
        element.remove(old)
    xyz = ' '.join(repr(float(v)) for v in T[:3, 3])
    rpy = ' '.join(repr(float(v)) for v in matrix_rpy(T[:3, :3]))
    element.insert(0, ET.Element('origin', xyz=xyz, rpy=rpy))


def _locked_motion(joint, value):
    """Return the (4, 4) motion of a moving joint held at value (rad or m)."""
    axis = _numbers(joint.find('axis'), 'xyz', [1.0, 0.0, 0.0])
    axis = axis / np.linalg.norm(axis)
    T = np.eye(4)
    if joint.get('type') == 'prismatic':
        T[:3, 3] = value * axis
    else:
        T[:3, :3] = rotation_about_axis(axis, np.array([value]))[0]
    return T


@dataclass(frozen=True)
class Inertial:
    """A link's inertial in its own frame: mass (kg), com (3,) m, inertia (3, 3) about it."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def link_inertial(link):
    """Return the `Inertial` of a URDF <link> (zeros when it has no <inertial>)."""
    inertial = link.find('inertial')
    if inertial is None:
        return Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    v = {k: float(inertial.find('inertia').get(k))
         for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
    inertia = np.array([[v['ixx'], v['ixy'], v['ixz']], [v['ixy'], v['iyy'], v['iyz']],
                        [v['ixz'], v['iyz'], v['izz']]])
    T = _origin(inertial)
    R = T[:3, :3]
    return Inertial(float(inertial.find('mass').get('value')), T[:3, 3], R @ inertia @ R.T)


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


def plant_urdf(urdf_text, chain):
    """
    Return (URDF text for MuJoCo, {link: exact Inertial} of the placeholder links).

    chain: the `ChainModel` of the same text (`load_chain`), whose locked joints give the
    positions of the joints off the chain. See the module docstring for what is kept.
    """
    robot, links, joints = parse_urdf(urdf_text)
    parent_joint = {j.find('child').get('link'): j for j in joints}
    children = {}
    for j in joints:
        children.setdefault(j.find('parent').get('link'), []).append(j)
    path, link = [], chain.tip_link
    while link != chain.base_link:
        path.append(parent_joint[link])
        link = path[-1].find('parent').get('link')
    path.reverse()
    first = next(i for i, j in enumerate(path) if j.get('type') in MOVING_TYPES)
    keep = {chain.base_link} | {j.find('child').get('link') for j in path}
    stack = [j.find('child').get('link') for j in path[first:]]
    while stack:
        for j in children.get(stack.pop(), []):
            child = j.find('child').get('link')
            if child not in keep:
                keep.add(child)
                stack.append(child)
    locked = {j.name: j.value for j in chain.locked_joints}
    out = ET.Element('robot', name=robot or 'robot')
    exact = {}
    for name, link in links.items():
        if name not in keep:
            continue
        element = ET.SubElement(out, 'link', name=name)
        if name == chain.base_link:
            continue
        inertial = link_inertial(link)
        if needs_placeholder(inertial):     # also every link without <inertial> (mass 0)
            exact[name] = inertial
            element.append(_placeholder(inertial))
        else:
            element.append(link.find('inertial'))
    for joint in joints:
        child = joint.find('child').get('link')
        if child not in keep or child == chain.base_link:
            continue
        name, jtype = joint.get('name'), joint.get('type')
        element = ET.SubElement(out, 'joint', name=name, type=jtype)
        for tag in JOINT_CHILDREN:
            if joint.find(tag) is not None:
                element.append(joint.find(tag))
        if name in chain.joint_names:
            continue
        element.set('type', 'fixed')
        for tag in ('axis', 'limit', 'dynamics'):
            for old in element.findall(tag):
                element.remove(old)
        T = _origin(joint)
        if jtype in MOVING_TYPES:
            if name not in locked:
                raise PlantError(f'joint {name!r} moves with the chain but has no locked '
                                 'position in the controller model')
            T = T @ _locked_motion(joint, locked[name])
        if jtype != 'fixed':
            _set_origin(element, T)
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
                integrator='RK4', require_definite=True):
    """
    Return the `Plant` of the URDF chain base_link -> tip_link.

    Arguments as `core.urdf.load_chain` (motor inertias kg m^2 -> armature, gravity m/s^2 in
    the base frame, locked positions rad or m) plus rate_hz (Hz, of the torque samples) and
    substeps (integration steps per sample period at most: max step 1 / (substeps rate_hz));
    integrator: a key of INTEGRATORS. Raises `ModelError` (as the controller would) or
    `PlantError` (MuJoCo refuses the model, or, with require_definite, the mass matrix is
    singular at q = 0 within the limits; False only checks that MuJoCo compiles the URDF,
    e.g. before the motor inertias that make it definite are known: a singular plant is then
    returned as compiled, not fit to simulate).
    """
    if integrator not in INTEGRATORS:
        raise PlantError(f'integrator {integrator!r}: expected one of {", ".join(INTEGRATORS)}')
    if not (math.isfinite(rate_hz) and rate_hz > 0.0) or int(substeps) < 1:
        raise PlantError(f'rate_hz={rate_hz!r}, substeps={substeps!r}: expected > 0 and >= 1')
    chain = load_chain(urdf_text, base_link, tip_link, motor_inertias, gravity,
                       locked_positions)
    text, exact = plant_urdf(urdf_text, chain)
    try:
        spec = mujoco.MjSpec.from_string(text)
        spec.compiler.fusestatic = False
        spec.compiler.balanceinertia = False
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        for name, armature in zip(chain.joint_names, chain.motor_inertias):
            spec.joint(name).armature = float(armature)
        spec.option.gravity = [float(v) for v in chain.gravity]
        spec.option.integrator = INTEGRATORS[integrator]
        spec.option.timestep = 1.0 / (float(rate_hz) * int(substeps))
        spec.option.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                                     | mujoco.mjtDisableBit.mjDSBL_LIMIT)
        model = spec.compile()
    except Exception as exc:    # ValueError of the parser and the compiler
        raise PlantError(f'MuJoCo cannot compile the robot description: '
                         f'{_mujoco_reason(exc)}') from None
    _restore(model, exact)
    joints = [model.joint(name) for name in chain.joint_names]
    plant = Plant(model=model, chain=chain, urdf=text,
                  qpos_index=np.array([int(j.qposadr[0]) for j in joints]),
                  dof_index=np.array([int(j.dofadr[0]) for j in joints]),
                  tip_body=model.body(tip_link).id, max_step_s=float(model.opt.timestep),
                  restored=tuple(exact))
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


def plant_from_parameters(urdf_text, params, substeps=DEFAULT_SUBSTEPS, integrator='RK4',
                          require_definite=True):
    """
    Return the `Plant` of a URDF and the controller's ~/model_parameters.

    params: a `recording.model_parameters.ModelParameters` (chain, motor inertias kg m^2,
    gravity m/s^2, rate_hz, locked joint positions); require_definite as `build_plant`.
    """
    return build_plant(urdf_text, params.base_link, params.tip_link,
                       list(params.motor_inertias) or None, list(params.gravity),
                       dict(params.locked_joint_positions) or None, params.rate_hz, substeps,
                       integrator, require_definite)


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
