# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Read a URDF: the XML, the link tree, the chain's path and one reader per element.

Parsed with the standard library's ElementTree: the PyPI `urdf-parser-py` (0.0.4) lags the ROS 2
release line by years, accepts negative masses and non-physical inertias without a word, and its
errors carry no value; here every rejection names the element and the value. The URDF elements
read are those of the ROS URDF spec (wiki.ros.org/urdf/XML): joint origin/axis/type/limit/mimic
and link inertial origin/mass/inertia. Pure numpy + stdlib.

`parse_urdf` checks names, types and the links a joint names; `read_tree` the tree (no link
with two parents, no kinematic loop); `chain_path` is the path base_link -> tip_link. One reader
per element: `origin_transform` (<origin> xyz, rpy), `joint_axis` (<axis>), `joint_motion` (the
transform of a moving joint at a value), `joint_mimic` (<mimic>), `link_inertial` (<inertial>,
checked, as an `Inertial`); <limit> is `urdf_limits`'s. Public: `urdf.load_chain` builds the model
with them, and `sim.plant` rewrites the same URDF with them.
"""
from dataclasses import dataclass
import xml.etree.ElementTree as ET

import numpy as np

from .errors import ModelError
from .inertial import Inertial, INERTIA_KEYS, inertia_tensor
from .kinematics import homogeneous, rotation_about_axis, rpy_matrix
from .model import check_inertia

MOVING_TYPES = {'revolute': 0.0, 'continuous': 0.0, 'prismatic': 1.0}    # type -> sigma
KNOWN_TYPES = set(MOVING_TYPES) | {'fixed', 'floating', 'planar'}


def _floats(element, attr, count, default, where):
    """Return the `count` numbers (count,) of a space-separated attribute, default if absent."""
    text = element.get(attr) if element is not None else None
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise ModelError(f'{attr}="{text}" is not {count} numbers', element=where) from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise ModelError(f'{attr}="{text}" must be {count} finite numbers', element=where)
    return values


def origin_transform(element, where=None):
    """
    Return the transform (4, 4) of an element's <origin> xyz (m), rpy (rad); identity if absent.

    where: the element in error messages (default "joint 'NAME'", from its tag and name).
    """
    if where is None:
        where = f'{element.tag} {element.get("name")!r}'
    origin = element.find('origin')
    xyz = _floats(origin, 'xyz', 3, [0.0, 0.0, 0.0], f'{where} <origin>')
    rpy = _floats(origin, 'rpy', 3, [0.0, 0.0, 0.0], f'{where} <origin>')
    return homogeneous(rpy_matrix(rpy), xyz)


def read_number(element, attr, where, required=True, default=None):
    """Return the finite number of an attribute, default (or an error if required) if absent."""
    text = element.get(attr) if element is not None else None
    if text is None:
        if required:
            raise ModelError(f'attribute {attr} is missing', element=where)
        return default
    try:
        value = float(text)
    except ValueError:
        raise ModelError(f'{attr}="{text}" is not a number', element=where) from None
    if not np.isfinite(value):
        raise ModelError(f'{attr}="{text}" is not a finite number', element=where)
    return value


def link_inertial(link, notes=None):
    """
    Return the `Inertial` of a URDF <link> in the link frame (mass 0 when it has none).

    Checked (mass >= 0, inertia positive semi-definite); notes (a list) receives the remarks
    of `model.check_inertia`, or they are dropped when it is None.
    """
    name = link.get('name')
    inertial = link.find('inertial')
    if inertial is None:
        return Inertial()
    where = f'link {name!r} <inertial>'
    mass_el = inertial.find('mass')
    if mass_el is None:
        raise ModelError('<mass> is missing', element=where)
    mass = read_number(mass_el, 'value', f'{where} <mass>')
    if not np.isfinite(mass) or mass < 0.0:
        raise ModelError(f'value must be >= 0, got {mass}', element=f'{where} <mass>')
    inertia_el = inertial.find('inertia')
    if inertia_el is None:
        raise ModelError('<inertia> is missing', element=where)
    v = {k: read_number(inertia_el, k, f'{where} <inertia>')
         for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
    inertia = inertia_tensor([v[k] for k in INERTIA_KEYS])
    # Positive semi-definite is enough: a point mass (zero tensor) or a thin rod (one zero
    # principal moment) is physical; whether A(q) is definite is checked on the whole chain.
    remarks = check_inertia(f'{where} <inertia>', inertia)
    if notes is not None:
        notes.extend(remarks)
    T = origin_transform(inertial, where)
    return Inertial(mass, T[:3, 3], T[:3, :3] @ inertia @ T[:3, :3].T)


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


def parent_link(joint):
    """Return the name of a <joint>'s parent link."""
    return joint.find('parent').get('link')


def child_link(joint):
    """Return the name of a <joint>'s child link."""
    return joint.find('child').get('link')


@dataclass(frozen=True)
class LinkTree:
    """The link tree of a URDF: parent joint of each link, child joints of each link."""

    links: dict           # name -> element, document order
    joints: dict          # name -> element, document order
    parent_joint: dict    # link -> joint element
    children: dict        # link -> [joint elements]


def read_tree(urdf_text):
    """Return (robot name, `LinkTree`) of a URDF string; no link has two parents, no loops."""
    robot, links, joints = parse_urdf(urdf_text)
    parent_joint = {}
    children = {}
    for joint in joints:
        child = child_link(joint)
        if child in parent_joint:
            raise ModelError(f'link {child!r}: child of two joints '
                             f'({parent_joint[child].get("name")!r}, {joint.get("name")!r})')
        parent_joint[child] = joint
        children.setdefault(parent_link(joint), []).append(joint)
    _check_loops(links, parent_joint)
    return robot, LinkTree(links, {j.get('name'): j for j in joints}, parent_joint, children)


def _check_loops(links, parent_joint):
    """Raise ModelError naming the joints of a kinematic loop, if any."""
    # Following parents from any link must end at a root.
    done = set()
    for start in links:
        path, link = [], start
        while link not in done:
            joint = parent_joint.get(link)
            if joint is None:
                break
            if joint in path:
                loop = path[path.index(joint):]
                raise ModelError('the URDF has a kinematic loop through joints '
                                 + ' -> '.join(repr(j.get('name')) for j in reversed(loop)))
            path.append(joint)
            link = parent_link(joint)
        done.update(child_link(j) for j in path)
        done.add(start)


def chain_path(tree, base_link, tip_link):
    """Return the joint elements from base_link to tip_link, in order (fixed ones included)."""
    links = tree.links
    if base_link not in links:
        raise ModelError(f'link {base_link!r} is not in the URDF (links: '
                         f'{", ".join(sorted(links))})', 'base_link')
    if tip_link not in links:
        raise ModelError(f'link {tip_link!r} is not in the URDF (links: '
                         f'{", ".join(sorted(links))})', 'tip_link')
    path = []
    link = tip_link
    while link != base_link:
        joint = tree.parent_joint.get(link)
        if joint is None:
            raise ModelError(f'link {tip_link!r} is not a descendant of base_link '
                             f'{base_link!r}', 'tip_link')
        path.append(joint)
        link = parent_link(joint)
    return path[::-1]


def joint_axis(joint):
    """Return the unit axis (3,) of a joint's <axis> (default x)."""
    name = joint.get('name')
    axis = _floats(joint.find('axis'), 'xyz', 3, [1.0, 0.0, 0.0], f'joint {name!r} <axis>')
    norm = np.linalg.norm(axis)
    if not norm > 1e-12:
        raise ModelError(f'joint {name!r} <axis>: xyz must be non-zero, got {axis.tolist()}')
    return axis / norm


def joint_motion(joint, value):
    """Return the transform (4, 4) of a moving joint at value, rad or m (after its origin)."""
    T = np.eye(4)
    if joint.get('type') == 'prismatic':
        T[:3, 3] = value * joint_axis(joint)
    else:
        T[:3, :3] = rotation_about_axis(joint_axis(joint), np.array([value]))[0]
    return T


def joint_mimic(joint, tree):
    """Return (leader name, multiplier, offset) of a <mimic> joint, or None."""
    mimic = joint.find('mimic')
    if mimic is None:
        return None
    name = joint.get('name')
    where = f'joint {name!r} <mimic>'
    leader = mimic.get('joint')
    if not leader or leader not in tree.joints:
        raise ModelError(f'joint={leader!r} is not a joint of the URDF', element=where)
    if tree.joints[leader].get('type') not in MOVING_TYPES:
        raise ModelError(f'joint={leader!r} is a {tree.joints[leader].get("type")} joint, not a '
                         'moving one', element=where)
    return (leader, read_number(mimic, 'multiplier', where, False, 1.0),
            read_number(mimic, 'offset', where, False, 0.0))


def moving_names(tree):
    """Return the names of the URDF's moving joints, document order."""
    return [j for j in tree.joints if tree.joints[j].get('type') in MOVING_TYPES]
