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

Parsed with the standard library's ElementTree: the PyPI `urdf-parser-py` (0.0.4) lags the ROS 2
release line by years, accepts negative masses and non-physical inertias without a word, and its
errors carry no value; here every rejection names the element and the value. The URDF elements
read are those of the ROS URDF spec (wiki.ros.org/urdf/XML): joint origin/axis/type/limit/mimic
and link inertial origin/mass/inertia. Pure numpy + stdlib.

The readers of those elements (`read_tree`, `chain_path`, `origin_transform`, `joint_motion`,
`link_inertial`) are public: `sim.plant` rewrites the same URDF with them.
"""
from dataclasses import dataclass, field
import xml.etree.ElementTree as ET

import numpy as np

from .errors import ModelError
from .joint_limits import joint_limit_overrides
from .kinematics import homogeneous, rotation_about_axis, rpy_matrix
from .model import ChainModel, check_inertia, FoldedBody, LockedJoint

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


def _scalar(element, attr, where, required=True, default=None):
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


@dataclass(frozen=True, eq=False)
class Inertial:
    """A rigid body in some frame: mass kg, com (3,) m, inertia (3, 3) kg m^2 about the com."""

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        object.__setattr__(self, 'mass', float(self.mass))
        object.__setattr__(self, 'com', np.asarray(self.com, dtype=float))
        object.__setattr__(self, 'inertia', np.asarray(self.inertia, dtype=float))

    def moved(self, T):
        """Return this body expressed in the frame where T (4, 4) places its frame."""
        R = T[:3, :3]
        return Inertial(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)

    def plus(self, other):
        """Return the composite of two bodies in one frame (parallel-axis theorem)."""
        m = self.mass + other.mass
        if m == 0.0:
            # Massless bodies can still carry rotational inertia (PUMA 560 link 1: m = 0,
            # I_yy = 0.35): no centre of mass, no parallel-axis term, the tensors add.
            return Inertial(0.0, (0.0, 0.0, 0.0), self.inertia + other.inertia)
        c = (self.mass * self.com + other.mass * other.com) / m
        inertia = np.zeros((3, 3))
        for body in (self, other):
            d = body.com - c
            inertia += body.inertia + body.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return Inertial(m, c, inertia)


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
    mass = _scalar(mass_el, 'value', f'{where} <mass>')
    if not np.isfinite(mass) or mass < 0.0:
        raise ModelError(f'value must be >= 0, got {mass}', element=f'{where} <mass>')
    inertia_el = inertial.find('inertia')
    if inertia_el is None:
        raise ModelError('<inertia> is missing', element=where)
    v = {k: _scalar(inertia_el, k, f'{where} <inertia>')
         for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
    inertia = np.array([[v['ixx'], v['ixy'], v['ixz']],
                        [v['ixy'], v['iyy'], v['iyz']],
                        [v['ixz'], v['iyz'], v['izz']]])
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


def _axis(joint):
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
        T[:3, 3] = value * _axis(joint)
    else:
        T[:3, :3] = rotation_about_axis(_axis(joint), np.array([value]))[0]
    return T


def _urdf_limits(joint, notes_zero):
    """
    Return (lower, upper, velocity, effort) from <limit>.

    effort="0" / velocity="0" (what CAD exporters write) mean "not given": inf, and the joint name
    goes to notes_zero[key].
    """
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
    values = {'effort': effort, 'velocity': velocity}
    for key, value in values.items():
        if value < 0.0:
            raise ModelError(f'{key} must be >= 0 (0: not given), got {value}', element=where)
        if value == 0.0:
            notes_zero[key].append(name)
            values[key] = np.inf
    if lower > upper:
        raise ModelError(f'lower={lower} > upper={upper}', element=where)
    return lower, upper, values['velocity'], values['effort']


def _urdf_limits_quiet(joint):
    """Return the URDF limits of an off-chain joint (none when it has no <limit>)."""
    if joint.find('limit') is None:
        if joint.get('type') == 'prismatic' or joint.get('type') == 'revolute':
            return -np.inf, np.inf, np.inf, np.inf
    return _urdf_limits(joint, {'effort': [], 'velocity': []})


def _apply_override(limits, override):
    """Return (lower, upper, velocity, effort) with a `LimitOverride` (or None) applied."""
    lower, upper, velocity, effort = limits
    if override is None:
        return limits
    if override.position is not None:
        lower, upper = override.position
    if override.velocity is not None:
        velocity = override.velocity
    if override.effort is not None:
        effort = override.effort
    return lower, upper, velocity, effort


def _limits_with_override(joint, urdf_limits, override):
    """
    Return the chain joint's limits with its joint_limits override applied.

    Rejects a "keep the URDF's" flag where the URDF gives no limit.
    """
    name = joint.get('name')
    if override is not None:
        for key, index in (('velocity', 2), ('effort', 3)):
            if getattr(override, f'keep_{key}') and not np.isfinite(urdf_limits[index]):
                raise ModelError(f'has_{key}_limits is true but max_{key} is not given and the '
                                 f'URDF gives none', f'joint_limits.{name}')
    return _apply_override(urdf_limits, override)


def _mimic(joint, tree):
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
    return (leader, _scalar(mimic, 'multiplier', where, False, 1.0),
            _scalar(mimic, 'offset', where, False, 0.0))


def _moving_names(tree):
    """Return the names of the URDF's moving joints, document order."""
    return [j for j in tree.joints if tree.joints[j].get('type') in MOVING_TYPES]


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
        lower, upper, _, _ = _apply_override(_urdf_limits_quiet(joint),
                                             self.overrides.get(joint.get('name')))
        return lower, upper

    def value(self, name, depth=0):
        """Return the locked position (rad or m) of the off-chain joint `name`."""
        if name in self.values:
            return self.values[name]
        joint = self.tree.joints[name]
        mimic = _mimic(joint, self.tree)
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
                                 f'{", ".join(_moving_names(tree))})', where)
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


# ------------------------------------------------------------------ the steps of load_chain
def _limit_overrides(tree, joint_limits):
    """Return {joint name: `LimitOverride`} of joint_limits; each must name a moving joint."""
    overrides = joint_limit_overrides(joint_limits)
    for name in overrides:
        if name not in tree.joints or tree.joints[name].get('type') not in MOVING_TYPES:
            raise ModelError(f'{name!r} is not a moving joint of the URDF (moving joints: '
                             f'{", ".join(_moving_names(tree))})', f'joint_limits.{name}')
    return overrides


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
        axes.append(_axis(joint))
        sigma.append(MOVING_TYPES[joint.get('type')])
        urdf_limits = _urdf_limits(joint, zero_limits)
        limits.append(_limits_with_override(joint, urdf_limits, overrides.get(name)))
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
    overrides = _limit_overrides(tree, joint_limits)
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
