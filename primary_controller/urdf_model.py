"""Build a `ChainModel` from URDF (base_link -> tip_link), folding fixed joints into parents.

Parsed with the standard library's ElementTree: the PyPI `urdf-parser-py` (0.0.4) lags the ROS 2
release line by years, accepts negative masses and non-physical inertias without a word, and its
errors carry no value; here every rejection names the element and the value. The URDF elements
read are those of the ROS URDF spec (wiki.ros.org/urdf/XML): joint origin/axis/type/limit and
link inertial origin/mass/inertia. Pure numpy + stdlib.
"""
import xml.etree.ElementTree as ET

import numpy as np

from .kinematics import homogeneous, rpy_matrix
from .model import ChainModel, check_inertia, ModelError

MOVING_TYPES = {'revolute': 0.0, 'continuous': 0.0, 'prismatic': 1.0}
KNOWN_TYPES = set(MOVING_TYPES) | {'fixed', 'floating', 'planar'}


def _floats(element, attr, count, default, where):
    text = element.get(attr) if element is not None else None
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise ModelError(f'{where}: {attr}="{text}" is not {count} numbers') from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise ModelError(f'{where}: {attr}="{text}" must be {count} finite numbers')
    return values


def _origin(element, where):
    origin = element.find('origin')
    xyz = _floats(origin, 'xyz', 3, [0.0, 0.0, 0.0], f'{where} <origin>')
    rpy = _floats(origin, 'rpy', 3, [0.0, 0.0, 0.0], f'{where} <origin>')
    return homogeneous(rpy_matrix(rpy), xyz)


def _scalar(element, attr, where, required=True, default=None):
    text = element.get(attr) if element is not None else None
    if text is None:
        if required:
            raise ModelError(f'{where}: attribute {attr} is missing')
        return default
    try:
        value = float(text)
    except ValueError:
        raise ModelError(f'{where}: {attr}="{text}" is not a number') from None
    if not np.isfinite(value):
        raise ModelError(f'{where}: {attr}="{text}" is not a finite number')
    return value


class _Inertial:
    """Mass, centre of mass and inertia (about the com) of a rigid body in some link frame."""

    def __init__(self, mass=0.0, com=(0.0, 0.0, 0.0), inertia=np.zeros((3, 3))):
        self.mass = float(mass)
        self.com = np.asarray(com, dtype=float)
        self.inertia = np.asarray(inertia, dtype=float)

    def moved(self, T):
        """Return this body expressed in the frame where T (4, 4) places its frame."""
        R = T[:3, :3]
        return _Inertial(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)

    def plus(self, other):
        """Return the composite of two bodies in one frame (parallel-axis theorem)."""
        m = self.mass + other.mass
        if m == 0.0:
            # Massless bodies can still carry rotational inertia (PUMA 560 link 1: m = 0,
            # I_yy = 0.35): no centre of mass, no parallel-axis term, the tensors add.
            return _Inertial(0.0, (0.0, 0.0, 0.0), self.inertia + other.inertia)
        c = (self.mass * self.com + other.mass * other.com) / m
        inertia = np.zeros((3, 3))
        for body in (self, other):
            d = body.com - c
            inertia += body.inertia + body.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return _Inertial(m, c, inertia)


def _link_inertial(link, notes):
    name = link.get('name')
    inertial = link.find('inertial')
    if inertial is None:
        return _Inertial()
    where = f'link {name!r} <inertial>'
    mass_el = inertial.find('mass')
    if mass_el is None:
        raise ModelError(f'{where}: <mass> is missing')
    mass = _scalar(mass_el, 'value', f'{where} <mass>')
    if not np.isfinite(mass) or mass < 0.0:
        raise ModelError(f'{where} <mass>: value must be >= 0, got {mass}')
    inertia_el = inertial.find('inertia')
    if inertia_el is None:
        raise ModelError(f'{where}: <inertia> is missing')
    v = {k: _scalar(inertia_el, k, f'{where} <inertia>')
         for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
    inertia = np.array([[v['ixx'], v['ixy'], v['ixz']],
                        [v['ixy'], v['iyy'], v['iyz']],
                        [v['ixz'], v['iyz'], v['izz']]])
    notes.extend(check_inertia(f'{where} <inertia>', inertia, definite=mass > 0.0))
    T = _origin(inertial, where)
    return _Inertial(mass, T[:3, 3], T[:3, :3] @ inertia @ T[:3, :3].T)


def parse_urdf(text):
    """Return (robot name, links {name: element}, joints [(element)]) of a URDF string."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f'robot_description: not well-formed XML ({exc})') from None
    if root.tag != 'robot':
        raise ModelError(f'robot_description: root element must be <robot>, got <{root.tag}>')
    links = {}
    for link in root.findall('link'):
        name = link.get('name')
        if not name:
            raise ModelError('<link> without a name attribute')
        if name in links:
            raise ModelError(f'link {name!r}: defined twice')
        links[name] = link
    joints = root.findall('joint')
    names = set()
    for joint in joints:
        name = joint.get('name')
        if not name:
            raise ModelError('<joint> without a name attribute')
        if name in names:
            raise ModelError(f'joint {name!r}: defined twice')
        names.add(name)
        jtype = joint.get('type')
        if jtype not in KNOWN_TYPES:
            raise ModelError(f'joint {name!r}: unknown type {jtype!r} (URDF types: '
                             f'{", ".join(sorted(KNOWN_TYPES))})')
        for tag in ('parent', 'child'):
            el = joint.find(tag)
            if el is None or not el.get('link'):
                raise ModelError(f'joint {name!r}: <{tag} link="..."/> is missing')
            if el.get('link') not in links:
                raise ModelError(f'joint {name!r}: {tag} link {el.get("link")!r} is not defined')
    return root.get('name', ''), links, joints


def _chain_path(links, joints, base_link, tip_link):
    if base_link not in links:
        raise ModelError(f'base_link: link {base_link!r} is not in the URDF '
                         f'(links: {", ".join(sorted(links))})')
    if tip_link not in links:
        raise ModelError(f'tip_link: link {tip_link!r} is not in the URDF '
                         f'(links: {", ".join(sorted(links))})')
    parent_joint = {}
    for joint in joints:
        child = joint.find('child').get('link')
        if child in parent_joint:
            raise ModelError(f'link {child!r}: child of two joints '
                             f'({parent_joint[child].get("name")!r}, {joint.get("name")!r})')
        parent_joint[child] = joint
    path = []
    link = tip_link
    seen = {link}
    while link != base_link:
        joint = parent_joint.get(link)
        if joint is None:
            raise ModelError(f'tip_link: link {tip_link!r} is not a descendant of base_link '
                             f'{base_link!r}')
        path.append(joint)
        link = joint.find('parent').get('link')
        if link in seen:
            raise ModelError(f'joint {joint.get("name")!r}: the URDF has a kinematic loop')
        seen.add(link)
    return path[::-1]


def _fixed_subtree(link_name, links, children, exclude, notes):
    """Return the inertial of link_name plus every link hanging from it on fixed joints."""
    body = _link_inertial(links[link_name], notes)
    for joint in children.get(link_name, []):
        child = joint.find('child').get('link')
        if joint.get('type') != 'fixed' or child in exclude:
            continue
        sub = _fixed_subtree(child, links, children, exclude, notes)
        body = body.plus(sub.moved(_origin(joint, f'joint {joint.get("name")!r}')))
    return body


def _limits(joint, sigma):
    name = joint.get('name')
    jtype = joint.get('type')
    limit = joint.find('limit')
    where = f'joint {name!r} <limit>'
    if limit is None and jtype in ('revolute', 'prismatic'):
        raise ModelError(f'joint {name!r} ({jtype}): <limit> is required by URDF')
    effort = _scalar(limit, 'effort', where, required=limit is not None, default=np.inf)
    velocity = _scalar(limit, 'velocity', where, required=limit is not None, default=np.inf)
    if jtype == 'continuous':
        lower, upper = -np.inf, np.inf
    else:
        lower = _scalar(limit, 'lower', where, required=False, default=0.0)
        upper = _scalar(limit, 'upper', where, required=False, default=0.0)
    for key, value in (('effort', effort), ('velocity', velocity)):
        if not value > 0.0:
            raise ModelError(f'{where}: {key} must be > 0, got {value}')
    if lower > upper:
        raise ModelError(f'{where}: lower={lower} > upper={upper}')
    return lower, upper, velocity, effort


def load_chain(urdf_text, base_link, tip_link, motor_inertias=None, gravity=(0.0, 0.0, 0.0)):
    """Return the `ChainModel` of the URDF chain base_link -> tip_link.

    motor_inertias: kg m^2, one per moving joint (default zeros); gravity: m/s^2 in base_link.
    """
    robot, links, joints = parse_urdf(urdf_text)
    path = _chain_path(links, joints, base_link, tip_link)
    for joint in path:
        if joint.get('type') in ('floating', 'planar'):
            raise ModelError(f'joint {joint.get("name")!r}: type {joint.get("type")!r} is not '
                             'supported in a serial chain (revolute, continuous, prismatic, '
                             'fixed)')
    moving = [j for j in path if j.get('type') in MOVING_TYPES]
    if not moving:
        raise ModelError(f'chain {base_link!r} -> {tip_link!r}: no moving joint')
    children = {}
    for joint in joints:
        children.setdefault(joint.find('parent').get('link'), []).append(joint)
    on_path = {j.find('child').get('link') for j in path} | {base_link}

    n = len(moving)
    origins, axes, sigma, limits = [], [], [], []
    bodies = []
    pending = np.eye(4)        # fixed transforms accumulated since the last moving link
    for joint in path:
        name = joint.get('name')
        T = _origin(joint, f'joint {name!r}')
        if joint.get('type') == 'fixed':
            pending = pending @ T
            continue
        axis = _floats(joint.find('axis'), 'xyz', 3, [1.0, 0.0, 0.0], f'joint {name!r} <axis>')
        norm = np.linalg.norm(axis)
        if not norm > 1e-12:
            raise ModelError(f'joint {name!r} <axis>: xyz must be non-zero, got {axis.tolist()}')
        s = MOVING_TYPES[joint.get('type')]
        origins.append(pending @ T)
        axes.append(axis / norm)
        sigma.append(s)
        limits.append(_limits(joint, s))
        pending = np.eye(4)
        bodies.append(None)
    # Inertia of moving link i: its own link and every link rigidly attached to it (fixed joints
    # on and off the path, the payload included), in the frame of link i.
    link_names = []
    notes = []
    k = -1
    for joint in path:
        child = joint.find('child').get('link')
        if joint.get('type') in MOVING_TYPES:
            k += 1
            link_names.append(child)
            frame_from_link = np.eye(4)
            bodies[k] = _Inertial()
        elif k < 0:
            continue   # links fixed to the base do not move
        else:
            frame_from_link = frame_from_link @ _origin(joint, f'joint {joint.get("name")!r}')
        body = _fixed_subtree(child, links, children, on_path, notes)
        bodies[k] = bodies[k].plus(body.moved(frame_from_link))
    masses = [b.mass for b in bodies]
    coms = [b.com for b in bodies]
    inertias = [b.inertia for b in bodies]
    lower, upper, velocity, effort = (np.array(v) for v in zip(*limits))
    if motor_inertias is None:
        motor_inertias = np.zeros(n)
    motor_inertias = np.asarray(motor_inertias, dtype=float).ravel()
    if motor_inertias.shape != (n,):
        raise ModelError(f'motor_inertias: expected {n} values (one per joint '
                         f'{[j.get("name") for j in moving]}), got {motor_inertias.size}: '
                         f'{motor_inertias.tolist()}')
    gravity = np.asarray(gravity, dtype=float).ravel()
    if gravity.shape != (3,):
        raise ModelError(f'gravity: expected 3 values (m/s^2), got {gravity.size}: '
                         f'{gravity.tolist()}')
    return ChainModel(
        name=robot, base_link=base_link, tip_link=tip_link,
        joint_names=tuple(j.get('name') for j in moving), link_names=tuple(link_names),
        joint_origins=np.array(origins), axes=np.array(axes), sigma=np.array(sigma),
        masses=np.array(masses), coms=np.array(coms), inertias=np.array(inertias),
        tip_offset=pending, motor_inertias=motor_inertias, gravity=gravity,
        lower=lower, upper=upper, velocity=velocity, effort=effort, description=urdf_text,
        notes=tuple(notes))
