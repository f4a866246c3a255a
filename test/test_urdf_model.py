# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
URDF -> ChainModel.

Rejection of invalid descriptions (message names element and value) and folding of fixed joints
(payload, fixed links on and off the path).
"""
import dataclasses
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from chains import (folded_chain, JointSpec, LinkSpec, paper_model, paper_urdf, random_inertia,
                    urdf_string)
from primary_controller.core import dynamics as dyn
from primary_controller.core.kinematics import homogeneous, rotation_about_axis, rpy_matrix
from primary_controller.core.errors import ModelError
from primary_controller.core.paper_2dof import PAPER
from primary_controller.core.urdf import load_chain

PAPER_URDF = paper_urdf()
LIMIT2 = ('<limit lower="-3.14159265358979" upper="3.14159265358979" effort="30.0" '
          'velocity="5.0"/>\n  </joint>\n\n  <link name="link2">')
ORIGIN2 = '<origin xyz="0.5 0 0" rpy="0 0 0"/>'
AXIS2 = '<axis xyz="0 0 1"/>\n    ' + LIMIT2
INERTIA2 = 'ixx="0.0001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'


def edited(old, new, text=PAPER_URDF):
    """Return the paper URDF with `old` (which must occur exactly once) replaced by `new`."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


def load(text, tip='payload', **kwargs):
    return load_chain(text, 'base_link', tip, **kwargs)


def rejected(text, *fragments, tip='payload', **kwargs):
    """Assert load_chain raises ModelError whose message contains every fragment; return it."""
    with pytest.raises(ModelError) as info:
        load(text, tip, **kwargs)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


def test_the_paper_urdf_loads():
    """The unedited description loads (so every rejection below is due to the edit)."""
    model = load(PAPER_URDF, motor_inertias=[1.8e-2, 4.7605e-2])
    assert model.joint_names == ('joint1', 'joint2') and model.n == 2
    np.testing.assert_array_equal(model.motor_inertias, [1.8e-2, 4.7605e-2])
    np.testing.assert_array_equal(model.effort, [30.0, 30.0])
    np.testing.assert_array_equal(model.velocity, [5.0, 5.0])


# ---------------------------------------------------------------------------- missing links


def test_tip_link_not_in_urdf():
    rejected(PAPER_URDF, 'tip_link', "'gripper'", 'payload', tip='gripper')


def test_base_link_not_in_urdf():
    with pytest.raises(ModelError, match=r"base_link: link 'world' is not in the URDF"):
        load_chain(PAPER_URDF, 'world', 'payload')


def test_joint_child_link_not_defined():
    text = edited('<child link="link2"/>', '<child link="link_two"/>')
    rejected(text, "joint 'joint2'", "child link 'link_two'", 'not defined')


def test_joint_parent_link_not_defined():
    text = edited('<parent link="link1"/>', '<parent link="arm"/>')
    rejected(text, "joint 'joint2'", "parent link 'arm'")


def test_tip_not_below_base():
    with pytest.raises(ModelError, match=r"'base_link' is not a descendant|not a descendant"):
        load_chain(PAPER_URDF, 'link2', 'link1')


# ---------------------------------------------------------------------------- inertial data


def test_negative_mass():
    rejected(edited('<mass value="1.15"/>', '<mass value="-1.15"/>'),
             "link 'link2'", '<mass>', '-1.15')


@pytest.mark.parametrize('inertia, value', [
    ('ixx="0.01" ixy="0.05" ixz="0" iyy="0.01" iyz="0" izz="0.01"', '0.05'),   # indefinite
    ('ixx="-0.0001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"', '-0.0001'),
    ('ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="-1e-9"', '-1e-09'),        # beyond tolerance
])
def test_inertia_with_a_negative_principal_moment_is_rejected(inertia, value):
    message = rejected(edited(INERTIA2, inertia), "link 'link2'", '<inertia>', value)
    assert 'not positive semi-definite' in message


@pytest.mark.parametrize('inertia', [
    'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',                         # point mass
    'ixx="0.0001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0"',                 # rod along z
    'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="-1e-15"',              # rounding
])
def test_point_masses_and_rods_load(inertia):
    """
    Semi-definite tensors are physical bodies (Talos, Baxter, Tiago, iCub, SO-101 have them).

    The dynamics stay defined as long as A(q) is (checked on the chain).
    """
    model = load(edited(INERTIA2, inertia), motor_inertias=[1.8e-2, 4.7605e-2])
    assert model.masses[1] == pytest.approx(1.65)
    dyn.check_inertia_matrix(model, [0.0, 1.0])


def test_inertia_violating_triangle_inequality_is_noted():
    """
    Principal moments 1e-4, 1e-4, 1e-2: PD but not a physical body.

    Published data has such tensors (PUMA 560 link 3), so it is a note on the model, naming link
    and values.
    """
    urdf = edited(INERTIA2, 'ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.01"')
    model = load_chain(urdf, 'base_link', 'payload', [1.8e-2, 4.7605e-2])
    (note,) = model.notes
    for part in ("link 'link2'", 'triangle', '0.0001', '0.01'):
        assert part in note
    assert paper_model().notes == ()


def test_missing_mass_element():
    rejected(edited('<mass value="1.15"/>', ''), "link 'link2'", '<mass> is missing')


# ---------------------------------------------------------------------------- joints, limits


def test_unknown_joint_type():
    rejected(edited('name="joint2" type="revolute"', 'name="joint2" type="screw"'),
             "joint 'joint2'", "unknown type 'screw'")


def test_revolute_joint_without_limit():
    rejected(edited(LIMIT2, '</joint>\n\n  <link name="link2">'),
             "joint 'joint2'", 'revolute', '<limit>')


def test_prismatic_joint_without_limit():
    text = edited('name="joint2" type="revolute"', 'name="joint2" type="prismatic"')
    rejected(edited(LIMIT2, '</joint>\n\n  <link name="link2">', text),
             "joint 'joint2'", 'prismatic', '<limit>')


def test_limit_lower_above_upper():
    rejected(edited(LIMIT2, LIMIT2.replace('lower="-3.14159265358979"', 'lower="3.5"')),
             "joint 'joint2'", 'lower=3.5', 'upper=3.14159')


def test_zero_axis():
    rejected(edited(AXIS2, AXIS2.replace('0 0 1', '0 0 0')), "joint 'joint2'", '<axis>',
             '[0.0, 0.0, 0.0]')


@pytest.mark.parametrize('key', ['velocity', 'effort'])
def test_negative_velocity_or_effort_limit(key):
    rejected(edited(LIMIT2, re.sub(rf'{key}="[0-9.]+"', f'{key}="-2"', LIMIT2)),
             "joint 'joint2'", key, '-2', '>= 0')


@pytest.mark.parametrize('key', ['velocity', 'effort'])
def test_zero_velocity_or_effort_limit_means_not_given(key):
    """CAD exporters write effort="0" velocity="0": no limit, one note naming the joints."""
    text = re.sub(rf'{key}="[0-9.]+"', f'{key}="0"', PAPER_URDF)
    model = load(text)
    assert np.all(np.isinf(getattr(model, key)))
    (note,) = model.notes
    assert f'{key}="0" for joint(s) \'joint1\', \'joint2\'' in note and 'not checked' in note
    both = load(re.sub(r'(effort|velocity)="[0-9.]+"', r'\1="0"', PAPER_URDF))
    assert len(both.notes) == 1 and 'effort="0"' in both.notes[0] and 'velocity="0"' in \
        both.notes[0]


# ---------------------------------------------------------------------------- non-finite numbers


@pytest.mark.parametrize('old, new, fragments', [
    (ORIGIN2, '<origin xyz="0.5 nan 0" rpy="0 0 0"/>',
     ("joint 'joint2'", '<origin>', 'xyz="0.5 nan 0"')),
    (ORIGIN2, '<origin xyz="0.5 0 0" rpy="0 inf 0"/>',
     ("joint 'joint2'", '<origin>', 'rpy="0 inf 0"')),
    (AXIS2, AXIS2.replace('0 0 1', '0 0 inf'), ("joint 'joint2'", '<axis>', '0 0 inf')),
    ('<mass value="1.15"/>', '<mass value="inf"/>', ("link 'link2'", '<mass>', 'inf')),
    ('<mass value="1.15"/>', '<mass value="nan"/>', ("link 'link2'", '<mass>', 'nan')),
    (INERTIA2, INERTIA2.replace('ixx="0.0001"', 'ixx="nan"'),
     ("link 'link2'", '<inertia>', 'ixx="nan"')),
    (INERTIA2, INERTIA2.replace('izz="0.01"', 'izz="inf"'),
     ("link 'link2'", '<inertia>', 'izz="inf"')),
    (LIMIT2, LIMIT2.replace('effort="30.0"', 'effort="nan"'),
     ("joint 'joint2'", '<limit>', 'effort="nan"')),
    (LIMIT2, LIMIT2.replace('velocity="5.0"', 'velocity="inf"'),
     ("joint 'joint2'", '<limit>', 'velocity="inf"')),
    (LIMIT2, LIMIT2.replace('upper="3.14159265358979"', 'upper="-inf"'),
     ("joint 'joint2'", '<limit>', 'upper="-inf"')),
    ('<mass value="1.15"/>', '<mass value="1,15"/>', ("link 'link2'", '<mass>', '1,15')),
])
def test_non_finite_numbers(old, new, fragments):
    message = rejected(edited(old, new), *fragments)
    assert 'finite' in message or 'not a number' in message


def test_non_finite_gravity_and_motor_inertia():
    message = rejected(PAPER_URDF, 'gravity', 'nan', gravity=[0.0, float('nan'), 0.0])
    assert 'np.float64' not in message
    rejected(PAPER_URDF, 'motor_inertias[1]', "'joint2'", 'nan',
             motor_inertias=[0.1, float('nan')])


# ---------------------------------------------------------------------------- motor inertias


@pytest.mark.parametrize('values', [[1.8e-2], [1.8e-2, 4.7605e-2, 0.1]])
def test_wrong_length_motor_inertias(values):
    message = rejected(PAPER_URDF, 'motor_inertias', 'expected 2 values', 'joint1', 'joint2',
                       f'got {len(values)}', str(values[0]), motor_inertias=values)
    assert str(values) in message


def test_wrong_length_motor_inertias_with_extras_and_negative_values():
    model = paper_model()
    with pytest.raises(ModelError, match=r'expected 2 values.*got 3: \[1\.0, 2\.0, 3\.0\]'):
        model.with_extras(motor_inertias=[1.0, 2.0, 3.0])
    rejected(PAPER_URDF, 'motor_inertias[0]', "'joint1'", '-0.5', motor_inertias=[-0.5, 0.0])


def test_xml_errors():
    with pytest.raises(ModelError, match='not well-formed XML'):
        load(PAPER_URDF[:-20])
    with pytest.raises(ModelError, match=r'root element must be <robot>, got <robot_x>'):
        load(PAPER_URDF.replace('<robot ', '<robot_x ').replace('</robot>', '</robot_x>'))
    with pytest.raises(ModelError, match=r"link 'link2': defined twice"):
        load(edited('<link name="payload">', '<link name="link2"/>\n  <link name="payload">'))


def test_chain_model_validation_names_the_value():
    """The ChainModel itself rejects bad values (e.g. through dataclasses.replace)."""
    model = paper_model()
    with pytest.raises(ModelError, match=r"link 'link2': mass must be >= 0, got -1.0"):
        dataclasses.replace(model, masses=np.array([2.8, -1.0]))
    with pytest.raises(ModelError, match=r"joint 'joint1': limit effort must be > 0, got 0.0"):
        dataclasses.replace(model, effort=np.array([0.0, 1.0]))
    with pytest.raises(ModelError, match=r"joint 'joint2': axis must be a unit vector"):
        dataclasses.replace(model, axes=np.array([[0, 0, 1.0], [0, 0, 2.0]]))


# ---------------------------------------------------------------------------- folding


def test_paper_payload_folded_into_link2():
    """
    Link 2 = link2 + payload.

    1.65 kg, com (m2 x_C2 + m_s l2) / (m2 + m_s) on x, and the composite I_zz by the parallel-axis
    theorem; tip = payload origin 0.3 m along x.
    """
    model = paper_model()
    assert model.link_names == ('link1', 'link2')
    m2, ms, l2, x2 = PAPER.m2, PAPER.m_s, PAPER.l2, PAPER.x_C2
    c = (m2 * x2 + ms * l2) / (m2 + ms)
    assert model.masses[1] == pytest.approx(1.65, abs=1e-15)
    np.testing.assert_allclose(model.coms[1], [c, 0.0, 0.0], atol=1e-15)
    assert c == pytest.approx(0.19545454545454545, abs=1e-15)
    izz = PAPER.I_z2 + PAPER.I_zs + m2 * (x2 - c) ** 2 + ms * (l2 - c) ** 2
    assert model.inertias[1, 2, 2] == pytest.approx(izz, abs=1e-15)
    # The composite reproduces A22 - I_m2 of eq. (22): I_zz + m c^2 about the joint axis.
    assert izz + 1.65 * c ** 2 == pytest.approx(
        PAPER.I_z2 + PAPER.I_zs + m2 * x2 ** 2 + ms * l2 ** 2, abs=1e-15)
    np.testing.assert_allclose(model.tip_offset, homogeneous(np.eye(3), [0.3, 0.0, 0.0]),
                               atol=0)
    assert model.masses[0] == 2.8
    np.testing.assert_allclose(model.coms[0], [0.25, 0.0, 0.0], atol=0)


def _body(link, T):
    """(mass, com, inertia about com) of a LinkSpec expressed in the frame where T places it."""
    Ri = rpy_matrix(link.com_rpy)
    R, p = T[:3, :3], T[:3, 3]
    return link.mass, R @ np.asarray(link.com) + p, R @ Ri @ link.inertia @ Ri.T @ R.T


def _composite(bodies):
    m = sum(b[0] for b in bodies)
    c = sum(b[0] * b[1] for b in bodies) / m
    inertia = np.zeros((3, 3))
    for mass, com, inertia_c in bodies:
        d = com - c
        inertia += inertia_c + mass * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def test_fixed_links_on_and_off_the_path_are_folded():
    """
    folded_chain.

    Moving link 1 = link1 + link1b (on-path fixed) + sensor + sensor_cap (off the path, nested);
    moving link 3 = link3 + tool; stand (fixed to the base) is not moving.
    """
    chain = folded_chain()
    model = chain.model()
    specs, joints = _specs(chain.urdf)
    assert set(specs) >= {'link1', 'link1b', 'sensor', 'sensor_cap', 'stand', 'tool'}
    T = {name: homogeneous(rpy_matrix(j['rpy']), j['xyz']) for name, j in joints.items()}
    body1 = _composite([
        _body(specs['link1'], np.eye(4)),
        _body(specs['link1b'], T['fix_a']),
        _body(specs['sensor'], T['sensor_joint']),
        _body(specs['sensor_cap'], T['sensor_joint'] @ T['cap_joint']),
    ])
    body3 = _composite([_body(specs['link3'], np.eye(4)), _body(specs['tool'], T['tool_joint'])])
    assert model.link_names == ('link1', 'link2', 'link3')
    for k, body in ((0, body1), (2, body3)):
        assert model.masses[k] == pytest.approx(body[0], rel=1e-15)
        np.testing.assert_allclose(model.coms[k], body[1], atol=1e-15)
        np.testing.assert_allclose(model.inertias[k], body[2], atol=1e-15)
    assert model.masses[1] == specs['link2'].mass
    # Joint 2 is placed in link1 through the on-path fixed joint fix_a.
    np.testing.assert_allclose(model.joint_origins[1], T['fix_a'] @ T['j2'], atol=1e-15)
    np.testing.assert_allclose(model.tip_offset, T['tool_joint'], atol=1e-15)
    total = sum(s.mass for s in specs.values() if s.mass is not None)
    assert sum(model.masses) == pytest.approx(total - specs['stand'].mass, rel=1e-14)


def test_off_path_fixed_link_changes_the_dynamics():
    """Dropping the off-path sensor subtree changes A(q): the folded masses are really used."""
    chain = folded_chain()
    text = re.sub(r'  <joint name="sensor_joint".*?</joint>\n', '', chain.urdf, flags=re.S)
    assert text != chain.urdf
    q = np.array([[0.3, -0.7, 0.1]])
    A_full = dyn.inertia_matrix(chain.model(), q)
    A_drop = dyn.inertia_matrix(load_chain(text, 'base_link', 'tool'), q)
    assert np.max(np.abs(A_full - A_drop)) > 1e-3


def test_off_path_moving_branch_is_locked_and_folded():
    """
    A revolute branch hanging off link a is locked (at 0) and its 5 kg fold into a.

    At another locked position its centre of mass turns with it.
    """
    rng = np.random.default_rng(9)
    links = [LinkSpec('base_link'), LinkSpec('a', 1.0, (0.1, 0, 0), inertia=random_inertia(rng)),
             LinkSpec('b', 1.0, (0.1, 0, 0), inertia=random_inertia(rng)),
             LinkSpec('branch', 5.0, (0.1, 0, 0), inertia=random_inertia(rng))]
    joints = [JointSpec('ja', 'revolute', 'base_link', 'a'),
              JointSpec('jb', 'revolute', 'a', 'b', xyz=(0.3, 0, 0)),
              JointSpec('jx', 'revolute', 'a', 'branch', xyz=(0.0, 0.2, 0))]
    urdf = urdf_string('branchy', links, joints)
    model = load_chain(urdf, 'base_link', 'b')
    assert model.joint_names == ('ja', 'jb')
    np.testing.assert_allclose(model.masses, [6.0, 1.0])
    assert [tuple(j) for j in model.locked_joints] == [('jx', 0.0, '')]
    assert model.folded_bodies[0].link == 'a' and model.folded_bodies[0].links == ('branch',)
    turned = load_chain(urdf, 'base_link', 'b', locked_positions={'jx': 1.0})
    branch_com = (6.0 * model.coms[0] - 1.0 * np.array([0.1, 0, 0])) / 5.0
    rotated = np.array([0.0, 0.2, 0.0]) + rotation_about_axis(
        [0, 0, 1.0], np.array([1.0]))[0] @ (branch_com - [0.0, 0.2, 0.0])
    np.testing.assert_allclose(turned.coms[0], (rotated * 5.0 + [0.1, 0, 0]) / 6.0, atol=1e-15)


def _specs(text):
    """Parse back the LinkSpec data and joint origins of a chains.py URDF (folding test)."""
    root = ET.fromstring(text)
    specs = {}
    for link in root.findall('link'):
        inertial = link.find('inertial')
        if inertial is None:
            specs[link.get('name')] = LinkSpec(link.get('name'))
            continue
        o = inertial.find('origin')
        i = {k: float(v) for k, v in inertial.find('inertia').attrib.items()}
        inertia = np.array([[i['ixx'], i['ixy'], i['ixz']], [i['ixy'], i['iyy'], i['iyz']],
                            [i['ixz'], i['iyz'], i['izz']]])
        specs[link.get('name')] = LinkSpec(
            link.get('name'), float(inertial.find('mass').get('value')),
            [float(v) for v in o.get('xyz').split()], [float(v) for v in o.get('rpy').split()],
            inertia)
    joints = {}
    for joint in root.findall('joint'):
        o = joint.find('origin')
        joints[joint.get('name')] = {'xyz': [float(v) for v in o.get('xyz').split()],
                                     'rpy': [float(v) for v in o.get('rpy').split()]}
    return specs, joints


def test_errors_carry_the_element_or_parameter_they_are_about():
    """
    ModelError.element / .parameter say what the error is about; str() says it for people.

    The node reads .parameter to name the parameter and its value.
    """
    with pytest.raises(ModelError) as info:
        load(edited('<mass value="1.15"/>', '<mass value="-1.15"/>'))
    assert info.value.element == "link 'link2' <inertial> <mass>"
    assert info.value.parameter is None and info.value.reason == 'value must be >= 0, got -1.15'
    assert str(info.value) == f'{info.value.element}: {info.value.reason}'
    with pytest.raises(ModelError) as info:
        load(PAPER_URDF, tip='tool0')
    assert info.value.parameter == 'tip_link' and info.value.element is None
    assert str(info.value).startswith("tip_link: link 'tool0' is not in the URDF")
