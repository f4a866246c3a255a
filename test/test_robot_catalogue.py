# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Real robot files as shipped (example-robot-data) against Pinocchio's model of the whole file.

Each chain of `robot_catalogue.CATALOGUE` is loaded by our URDF loader (joints off the chain
locked, their bodies folded) and compared with Pinocchio's model of the complete file in which
every joint off the chain is locked at the same position (`pin.buildReducedModel`): Q (rnea),
A (crba) and G on random states, 1e-9 relative to the largest value. The catalogue holds
grippers with mimic joints, hands and half arms beyond the tip, a second arm and a head on a
torso chain, point masses and rods, effort="0" limits, a prismatic torso, continuous joints and
a xacro file.
"""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from chains import random_states
from robot_catalogue import CATALOGUE, pinocchio_reference
from primary_controller.core import dynamics as dyn
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core.errors import ModelError
from primary_controller.core.urdf import load_chain

CHAINS = {chain.name: chain for chain in CATALOGUE}
REL = 1e-9


@pytest.fixture(scope='module')
def loaded():
    """{name: (urdf text, our model in Pinocchio's gravity, Pinocchio reference)}."""
    out = {}
    for chain in CATALOGUE:
        urdf = chain.urdf()
        model = load_chain(urdf, chain.base_link, chain.tip_link)
        ref = pinocchio_reference(urdf, model)
        out[chain.name] = (urdf, model.with_extras(gravity=ref.gravity_in_base), ref)
    return out


def _relative_error(ours, ref):
    return float(np.max(np.abs(ours - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_chain_equals_pinocchio_with_the_same_joints_locked(loaded, name):
    """Q = rnea, A = crba and G = computeGeneralizedGravity of the reduced model, 1e-9."""
    _, model, ref = loaded[name]
    q, dq, ddq = random_states(model, 12, seed=91)
    terms = fast_dyn.generalized_forces(model, q, dq, ddq)
    assert _relative_error(terms.Q, ref.rnea(q, dq, ddq)) <= REL
    assert _relative_error(dyn.inertia_matrix(model, q), ref.crba(q)) <= REL
    assert _relative_error(terms.gravity, ref.gravity(q)) <= REL


def test_the_catalogue_covers_what_users_bring(loaded):
    """
    Each case users bring is in at least one chain of the catalogue.

    Grippers with mimic joints, bodies beyond the tip, point masses, CAD limits, xacro,
    prismatic and continuous joints.
    """
    models = {name: entry[1] for name, entry in loaded.items()}
    urdfs = {name: entry[0] for name, entry in loaded.items()}
    assert len(models) >= 29 and len({c.file for c in CATALOGUE}) >= 17
    assert any(j.mimic_of for j in models['panda'].locked_joints)
    assert sum(len(m.locked_joints) for m in models.values()) > 100
    # The whole second half of the arm and the hand hang beyond panda_link4.
    assert {j.name for j in models['panda_to_link4'].locked_joints} >= {
        'panda_joint5', 'panda_joint6', 'panda_joint7', 'panda_finger_joint1'}
    # A second arm and a head fold into Talos's torso.
    assert models['talos_torso_left_arm'].folded_bodies[0].mass > 10.0
    # Point masses (zero inertia tensors with a mass) on the chains of SO-101, Baxter, Tiago.
    for name, link in (('so101', 'gripper_frame_link'), ('baxter_left_arm', 'left_gripper'),
                       ('tiago_arm', 'arm_tool_link')):
        inertial = ET.fromstring(urdfs[name]).find(f"link[@name='{link}']/inertial")
        assert float(inertial.find('mass').get('value')) > 0.0, name
        assert not any(float(v) for v in inertial.find('inertia').attrib.values()), name
    assert any('effort="0"' in note for note in models['double_pendulum'].notes)
    assert np.all(np.isinf(models['double_pendulum'].effort))
    assert 1.0 in models['pr2_torso_right_arm'].sigma
    assert 'continuous' in urdfs['double_pendulum_continuous']
    assert CHAINS['panda_xacro'].file.endswith('.xacro')


def _drop_off_chain_joints(urdf, model):
    """
    Return the URDF without its moving joints off the chain.

    What a loader that follows only fixed joints sees (their subtrees are cut off the chain).
    """
    root = ET.fromstring(urdf)
    locked = {j.name for j in model.locked_joints}
    for joint in root.findall('joint'):
        if joint.get('name') in locked:
            root.remove(joint)
    return ET.tostring(root, encoding='unicode')


@pytest.mark.parametrize('name, at_least', [('panda', 1e-3), ('z1', 0.05), ('so100', 1e-3),
                                            ('pr2_left_arm', 0.05), ('tiago_arm', 0.05)])
def test_dropping_the_bodies_off_the_chain_fails_the_comparison(loaded, name, at_least):
    """
    The defect this guards against: gripper fingers and hands silently left out.

    Without their joints the same chain misses Pinocchio by far more than the tolerance.
    """
    urdf, model, ref = loaded[name]
    chain = CHAINS[name]
    dropped = load_chain(_drop_off_chain_joints(urdf, model), chain.base_link, chain.tip_link,
                         gravity=model.gravity)
    assert dropped.locked_joints == () and dropped.joint_names == model.joint_names
    q, dq, ddq = random_states(model, 12, seed=92)
    error = _relative_error(fast_dyn.generalized_forces(dropped, q, dq, ddq).Q,
                            ref.rnea(q, dq, ddq))
    assert error > at_least
    assert _relative_error(fast_dyn.generalized_forces(model, q, dq, ddq).Q,
                           ref.rnea(q, dq, ddq)) <= REL


def test_locked_positions_and_mimic_joints_follow_the_parameter(loaded):
    """
    Panda fingers opened to 0.03 m.

    Finger 2 (mimic, multiplier 1) follows; the model still equals Pinocchio's locked at the same
    opening, and differs from the closed hand.
    """
    urdf, closed, _ = loaded['panda']
    model = load_chain(urdf, 'panda_link0', 'panda_link8', gravity=closed.gravity,
                       locked_positions={'panda_finger_joint1': 0.03})
    assert [(j.name, j.value, j.mimic_of) for j in model.locked_joints] == [
        ('panda_finger_joint1', 0.03, ''), ('panda_finger_joint2', 0.03, 'panda_finger_joint1')]
    ref = pinocchio_reference(urdf, model)
    q, dq, ddq = random_states(model, 8, seed=93)
    assert _relative_error(fast_dyn.generalized_forces(model, q, dq, ddq).Q,
                           ref.rnea(q, dq, ddq)) <= REL
    assert not np.allclose(model.inertias[-1], closed.inertias[-1], rtol=0, atol=1e-6)


def test_default_lock_is_the_nearest_limit_when_zero_is_outside(loaded):
    """Talos's arm_right_2_joint has limits [-2.88, -0.0087]: locked at its upper limit."""
    model = loaded['talos_torso_left_arm'][1]
    value = dict((j.name, j.value) for j in model.locked_joints)['arm_right_2_joint']
    assert value == pytest.approx(-0.00872664625997, abs=1e-14)


@pytest.mark.parametrize('locked, fragments', [
    ({'panda_fnger_joint1': 0.0}, ('locked_joint_positions.panda_fnger_joint1',
                                   "'panda_fnger_joint1' is not a joint of the URDF")),
    ({'panda_finger_joint1': 0.05}, ('locked_joint_positions.panda_finger_joint1', '0.05',
                                     'outside the limits [0, 0.04]')),
    ({'panda_finger_joint2': 0.01}, ("mimics 'panda_finger_joint1'",
                                     "set the locked position of 'panda_finger_joint1'")),
    ({'panda_joint3': 0.1}, ("'panda_joint3' is on the chain", 'initial_positions')),
    ({'panda_finger_joint1': 'open'}, ('expected a number', "'open'")),
])
def test_bad_locked_positions_name_the_joint_and_value(loaded, locked, fragments):
    urdf = loaded['panda'][0]
    with pytest.raises(ModelError) as info:
        load_chain(urdf, 'panda_link0', 'panda_link8', locked_positions=locked)
    assert info.value.parameter.startswith('locked_joint_positions.')
    for fragment in fragments:
        assert fragment in str(info.value), (fragment, str(info.value))


def test_a_joint_that_does_not_move_with_the_chain_is_not_locked(loaded):
    """PR2's right gripper does not move with the left arm chain: locking it is refused."""
    urdf = loaded['pr2_left_arm'][0]
    with pytest.raises(ModelError, match="'r_gripper_l_finger_joint' does not move with the "
                                         'chain'):
        load_chain(urdf, 'torso_lift_link', 'l_gripper_palm_link',
                   locked_positions={'r_gripper_l_finger_joint': 0.1})


def test_a_mimic_joint_coupled_to_the_chain_is_rejected(loaded):
    """A chain to the Panda's left finger drives finger 2 through its mimic: not serial."""
    with pytest.raises(ModelError, match="'panda_finger_joint2' mimics the chain joint "
                                         "'panda_finger_joint1'"):
        load_chain(loaded['panda'][0], 'panda_link0', 'panda_leftfinger')


def test_point_mass_on_the_last_axis_is_a_singular_row_named_at_initial_positions():
    """
    A point mass on the last joint's axis loads, and the A(q) check names that joint.

    The tensor is physical, but A(q) is singular; a motor inertia cures it.
    """
    from chains import JointSpec, LinkSpec, urdf_string
    links = [LinkSpec('base_link'), LinkSpec('arm', 2.0, (0.2, 0, 0),
                                             inertia=np.diag([1e-3, 0.02, 0.02])),
             LinkSpec('flange', 0.5, (0.0, 0, 0), inertia=np.zeros((3, 3)))]
    joints = [JointSpec('shoulder', 'revolute', 'base_link', 'arm'),
              JointSpec('wrist', 'revolute', 'arm', 'flange', xyz=(0.4, 0, 0),
                        axis=(1.0, 0.0, 0.0))]
    urdf = urdf_string('point_mass', links, joints)
    model = load_chain(urdf, 'base_link', 'flange')
    with pytest.raises(ModelError) as info:
        dyn.check_inertia_matrix(model, [0.1, 0.2])
    assert info.value.parameter == 'initial_positions'
    assert "the row of joint 'wrist'" in str(info.value) and 'motor_inertias' in str(info.value)
    dyn.check_inertia_matrix(model.with_extras(motor_inertias=[0.0, 1e-4]), [0.1, 0.2])


def test_floating_joint_above_the_base_is_ignored_and_inside_the_chain_rejected(loaded):
    """
    The Panda on a floating world joint.

    With base panda_link0 the joint is above the base (a note, same model); with base world it is
    in the chain (rejected, named).
    """
    urdf = loaded['panda'][0]
    floating = urdf.replace('<link name="panda_link0">', '<link name="world"/>\n'
                            '  <joint name="world_joint" type="floating">\n'
                            '    <parent link="world"/><child link="panda_link0"/>\n'
                            '  </joint>\n  <link name="panda_link0">', 1)
    model = load_chain(floating, 'panda_link0', 'panda_link8')
    assert any("'world_joint' (floating) above base_link" in note for note in model.notes)
    reference = load_chain(urdf, 'panda_link0', 'panda_link8')
    np.testing.assert_array_equal(model.inertias, reference.inertias)
    with pytest.raises(ModelError, match="joint 'world_joint': type 'floating' is not supported"):
        load_chain(floating, 'world', 'panda_link8')


def test_kinematic_loop_through_the_base_is_rejected_naming_the_joints(loaded):
    urdf = loaded['ur5'][0]
    looped = urdf.replace('</robot>', '<joint name="loop_joint" type="fixed"><parent '
                          'link="tool0"/><child link="world"/></joint>\n</robot>')
    with pytest.raises(ModelError, match=r"kinematic loop through joints .*'loop_joint'"):
        load_chain(looped, 'base_link', 'tool0')
