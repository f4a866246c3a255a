# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A payload at run time (core.payload): the paper's load made a parameter, on every route.

The paper's arm carries m_s = 0.5 kg at O_s (the URDF link `payload` on a fixed joint, folded
into link2): 1 kg more at the tip point must be exactly eq. (20)-(24) with m_s = 1.5 kg, and a
payload off O_s exactly eq. (20)-(24) with link 2's m2, x_C2, I_z2 combined by hand. On the UR5
of example-robot-data (tip tool0: a fixed child of wrist_3_link, turned by -pi/2 about x, its
link carrying ee_link's inertial) a payload with a COM offset and a full tensor must be
Pinocchio's RNEA/CRBA with the same body appended to tool0's parent joint at tool0's placement.
Each reference is shown to catch the defects (the payload in the wrong frame, its inertia about
the wrong point). The fast kernels of the new model equal the matrix route, the recording
rebuilds the same model (and the MuJoCo plant the same mass matrix), and bad values are one line.
"""
import dataclasses

import numpy as np
import pytest

from chains import JointSpec, LinkSpec, paper_model, random_inertia, random_states, urdf_string
from robot_catalogue import CATALOGUE, pinocchio_reference
from primary_controller.core import dynamics as dyn
from primary_controller.core import paper_2dof as paper
from primary_controller.core.errors import ModelError
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core.inertial import Inertial
from primary_controller.core.model import ChainModel
from primary_controller.core.payload import (checked_payload, inertia_tensor, Payload,
                                             payload_urdf, with_payload)
from primary_controller.core.urdf import load_chain
from primary_controller.recording.model_parameters import (model_parameters_yaml,
                                                           read_model_parameters)

TERMS = ('Q', 'inertial', 'coriolis', 'centrifugal', 'gravity')


def _relative(ours, ref):
    return float(np.max(np.abs(ours - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


def _six(tensor):
    """Return [ixx, iyy, izz, ixy, ixz, iyz] of a tensor (3, 3)."""
    return (tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2])


def _last_link_plus(model, body):
    """Return model with body (an Inertial in the last link's frame) added: for the defects."""
    fields = {k: getattr(model, k) for k, f in model.__dataclass_fields__.items() if f.init}
    link = Inertial(model.masses[-1], model.coms[-1], model.inertias[-1]).plus(body)
    masses, coms, inertias = (np.array(fields[k]) for k in ('masses', 'coms', 'inertias'))
    masses[-1], coms[-1], inertias[-1] = link.mass, link.com, link.inertia
    return ChainModel(**{**fields, 'masses': masses, 'coms': coms, 'inertias': inertias})


@pytest.fixture(scope='module')
def ur5():
    """(urdf, our UR5 base_link -> tool0 in Pinocchio's gravity, a payload's numbers)."""
    chain = next(c for c in CATALOGUE if c.name == 'ur5')
    urdf = chain.urdf()
    model = load_chain(urdf, chain.base_link, chain.tip_link)
    ref = pinocchio_reference(urdf, model)
    inertia = random_inertia(np.random.default_rng(21), 0.02)      # products of inertia too
    return urdf, model.with_extras(gravity=ref.gravity_in_base), (2.3, (0.03, -0.02, 0.11),
                                                                  _six(inertia))


def _pinocchio(urdf, model, mass, com, inertia, placement=None):
    """Return Pinocchio's reference of model with the body appended to tool0 (its placement)."""
    import pinocchio as pin
    ref = pinocchio_reference(urdf, model)
    frame = ref.model.frames[ref.model.getFrameId(model.tip_link, pin.BODY)]
    ref.model.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, np.array(com), inertia),
                                frame.placement if placement is None else placement)
    ref.data = ref.model.createData()
    return ref


# ------------------------------------------------------------------ the paper's closed forms


def test_one_kg_at_the_tip_point_is_the_paper_arm_with_m_s_1_5():
    """eq. (20)-(24) with m_s = 0.5 + 1.0 kg: Q on the paper's motion and A(q), 1e-12."""
    model = with_payload(paper_model(), 1.0)
    heavier = dataclasses.replace(paper.PAPER, m_s=1.5)
    _, q, dq, ddq, Q = paper.paper_case(arm=heavier)
    for route in (dyn.generalized_forces(model, q, dq, ddq).Q,
                  fast_dyn.generalized_forces(model, q, dq, ddq).Q,
                  fast_dyn.generalized_forces_Q(model, q, dq, ddq)):
        assert _relative(route, Q) <= 1e-12
    assert _relative(dyn.inertia_matrix(model, q), paper.inertia_matrix(q, heavier)) <= 1e-12
    # The reference tells: the URDF's 0.5 kg alone, or the kilogram at O_2 instead of O_s
    # (the last link's frame taken for the tip link's), miss it.
    assert _relative(fast_dyn.generalized_forces(paper_model(), q, dq, ddq).Q, Q) > 0.1
    at_o2 = _last_link_plus(paper_model(), Inertial(1.0))
    assert _relative(fast_dyn.generalized_forces(at_o2, q, dq, ddq).Q, Q) > 1e-2


def test_a_payload_off_o_s_is_link_2_combined_by_the_parallel_axis_theorem():
    """A body 0.05 m beyond O_s along x_2 with I_z: eq. (20)-(24) with m2, x_C2, I_z2 combined."""
    mass, d, izz = 0.8, 0.05, 2e-3
    model = with_payload(paper_model(), mass, (d, 0.0, 0.0), (1e-3, 1.5e-3, izz, 0.0, 0.0, 0.0))
    a = paper.PAPER
    m2 = a.m2 + mass
    x_c2 = (a.m2 * a.x_C2 + mass * (a.l2 + d)) / m2
    I_z2 = a.I_z2 + a.m2 * (a.x_C2 - x_c2) ** 2 + izz + mass * (a.l2 + d - x_c2) ** 2
    combined = dataclasses.replace(a, m2=m2, x_C2=x_c2, I_z2=I_z2)
    q, dq, ddq = random_states(model, 50, seed=4)
    Q = paper.motor_torques(q, dq, ddq, combined)
    assert _relative(fast_dyn.generalized_forces(model, q, dq, ddq).Q, Q) <= 1e-12
    assert _relative(dyn.generalized_forces(model, q, dq, ddq).Q, Q) <= 1e-12
    # The reference tells: its inertia about the tip point O_s taken for the one about its
    # centre of mass, or the body left at O_s, miss it.
    about_o_s = inertia_tensor(model.payload.inertia) + mass * d * d * np.diag([0.0, 1.0, 1.0])
    wrong = _last_link_plus(paper_model(), Inertial(mass, (a.l2 + d, 0.0, 0.0), about_o_s))
    assert _relative(fast_dyn.generalized_forces(wrong, q, dq, ddq).Q, Q) > 1e-3
    at_o_s = with_payload(paper_model(), mass, (0.0, 0.0, 0.0), model.payload.inertia)
    assert _relative(fast_dyn.generalized_forces(at_o_s, q, dq, ddq).Q, Q) > 1e-3


# --------------------------------------------------------------------------- Pinocchio, UR5


def test_ur5_payload_with_a_com_offset_and_a_full_tensor_is_pinocchios(ur5):
    """RNEA (gravity on) and CRBA of Pinocchio's UR5 with the body appended at tool0, 1e-12."""
    import pinocchio as pin
    urdf, model, (mass, com, six) = ur5
    loaded = with_payload(model, mass, com, six)
    ref = _pinocchio(urdf, model, mass, com, inertia_tensor(six))
    q, dq, ddq = random_states(loaded, 20, seed=8)
    Q = ref.rnea(q, dq, ddq)
    assert _relative(fast_dyn.generalized_forces(loaded, q, dq, ddq).Q, Q) <= 1e-12
    assert _relative(fast_dyn.generalized_forces_Q(loaded, q, dq, ddq), Q) <= 1e-12
    assert _relative(dyn.generalized_forces(loaded, q, dq, ddq).Q, Q) <= 1e-12
    assert _relative(dyn.inertia_matrix(loaded, q), ref.crba(q)) <= 1e-12
    # The reference tells: the body placed at wrist_3_link's frame (tool0's turn and offset
    # ignored), or its inertia about tool0's origin taken for the one about its centre of
    # mass, differ from it.
    at_joint = _pinocchio(urdf, model, mass, com, inertia_tensor(six), pin.SE3.Identity())
    assert _relative(at_joint.rnea(q, dq, ddq), Q) > 1e-3
    c = np.array(com)
    about_origin = inertia_tensor(six) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    wrong_point = _pinocchio(urdf, model, mass, com, about_origin)
    assert _relative(wrong_point.rnea(q, dq, ddq), Q) > 1e-3


def test_the_new_models_fast_kernels_carry_the_payload(ur5):
    """Kernels compiled for the URDF model first; the payload model's equal the matrix route."""
    _, model, (mass, com, six) = ur5
    q, dq, ddq = random_states(model, 30, seed=9)
    bare = fast_dyn.generalized_forces(model, q, dq, ddq)
    loaded = with_payload(model, mass, com, six)
    fast = fast_dyn.generalized_forces(loaded, q, dq, ddq)
    matrix = dyn.generalized_forces(loaded, q, dq, ddq)
    for term in TERMS:
        assert _relative(getattr(fast, term), getattr(matrix, term)) <= 1e-12, term
    assert _relative(fast_dyn.generalized_forces_Q(loaded, q, dq, ddq), matrix.Q) <= 1e-12
    assert _relative(bare.Q, matrix.Q) > 1e-3          # not the URDF model's kernels


# -------------------------------------------------------- the model, against the URDF route


def _bare_tip_chain():
    """Return a 2-link arm whose tip link (the last moving link) has no <inertial>."""
    links = [LinkSpec('base'), LinkSpec('l1', 1.2, (0.2, 0.0, 0.0),
                                        inertia=np.diag([1e-3, 2e-3, 2e-3])), LinkSpec('l2')]
    joints = [JointSpec('j1', 'revolute', 'base', 'l1'),
              JointSpec('j2', 'revolute', 'l1', 'l2', xyz=(0.4, 0.0, 0.1), rpy=(0.3, -0.2, 0.5),
                        axis=(0.0, 1.0, 0.0))]
    return urdf_string('bare_tip', links, joints), 'base', 'l2'


@pytest.mark.parametrize('which', ['paper', 'ur5', 'bare_tip'])
def test_with_payload_is_the_payload_as_a_link_fixed_to_the_tip(ur5, which):
    """The same body as a URDF link on the tip (folded by load_chain) gives the same model."""
    if which == 'paper':
        urdf, base, tip = paper_model().description, 'base_link', 'payload'
    elif which == 'ur5':
        urdf, base, tip = ur5[0], 'base_link', 'tool0'
    else:
        urdf, base, tip = _bare_tip_chain()
    model = load_chain(urdf, base, tip)
    mass, com, six = ur5[2]
    loaded = with_payload(model, mass, com, six)
    as_link = load_chain(payload_urdf(urdf, loaded.payload), base, tip)
    for key in ('masses', 'coms', 'inertias'):
        np.testing.assert_allclose(getattr(loaded, key), getattr(as_link, key), rtol=1e-14,
                                   atol=1e-15, err_msg=key)
    assert loaded.payload == Payload(tip, mass, com, six)
    assert not np.allclose(loaded.inertias[-1], model.inertias[-1])


def test_mass_zero_is_the_urdf_model_and_payloads_do_not_stack():
    model = paper_model()
    assert with_payload(model, 0.0) is model
    assert with_payload(model, 0, (0.1, 0.2, 0.3)) is model       # no body: its COM is moot
    assert checked_payload('payload', 0.0) is None
    loaded = with_payload(model, 1.0)
    with pytest.raises(ModelError) as info:
        with_payload(loaded, 2.0)
    assert 'already carries a payload (1 kg' in str(info.value) and '\n' not in str(info.value)
    # The model it came from is untouched (frozen, no hidden state).
    assert model.masses[-1] == 1.65 and loaded.masses[-1] == 2.65 and model.payload is None


@pytest.mark.parametrize('kwargs, parameter, value', [
    ({'mass': -1.0}, 'payload.mass', '-1.0'),
    ({'mass': float('nan')}, 'payload.mass', 'nan'),
    ({'mass': float('inf')}, 'payload.mass', 'inf'),
    ({'mass': 'heavy'}, 'payload.mass', "'heavy'"),
    ({'mass': True}, 'payload.mass', 'True'),
    ({'center_of_mass': [0.1, 0.2]}, 'payload.center_of_mass', '[0.1, 0.2]'),
    ({'center_of_mass': [0.0, float('nan'), 0.0]}, 'payload.center_of_mass', 'nan'),
    ({'center_of_mass': 'tip'}, 'payload.center_of_mass', "'tip'"),
    ({'inertia': [1e-3] * 5}, 'payload.inertia', '[0.001, 0.001, 0.001, 0.001, 0.001]'),
    ({'inertia': [-1e-3, 1e-3, 1e-3, 0, 0, 0]}, 'payload.inertia', 'not positive semi-definite'),
    ({'inertia': [1e-3, 1e-3, 1e-3, 2e-3, 0, 0]}, 'payload.inertia',
     'not positive semi-definite'),
    ({'inertia': [1e-3, 1e-3, 3e-3, 0, 0, 0]}, 'payload.inertia', 'triangle inequality'),
    ({'mass': 0.0, 'inertia': [1e-3, 1e-3, 1e-3, 0, 0, 0]}, 'payload.inertia',
     'with payload.mass = 0'),
])
def test_a_bad_payload_is_one_line_naming_the_parameter_and_the_value(kwargs, parameter, value):
    arguments = {'mass': 1.0, 'center_of_mass': (0.0, 0.0, 0.0), 'inertia': (0.0,) * 6,
                 **kwargs}
    with pytest.raises(ModelError) as info:
        with_payload(paper_model(), **arguments)
    text = str(info.value)
    assert text.startswith(f'{parameter}: ') and value in text and '\n' not in text, text
    assert info.value.parameter == parameter


# ----------------------------------------------------------------------- the recording


def test_a_recording_without_a_payload_reads_as_before():
    model = paper_model()
    text = model_parameters_yaml(model, 1000.0)
    assert 'payload:' not in text
    params = read_model_parameters(text)
    assert params.payload is None
    rebuilt = params.chain(model.description)
    assert rebuilt.payload is None
    for key in ('masses', 'coms', 'inertias'):
        np.testing.assert_array_equal(getattr(rebuilt, key), getattr(model, key))
    assert read_model_parameters(text + 'payload: {mass: 0}\n').payload is None


def test_a_recording_with_a_payload_rebuilds_the_same_model(ur5):
    urdf, model, (mass, com, six) = ur5
    loaded = with_payload(model, mass, com, six)
    params = read_model_parameters(model_parameters_yaml(loaded, 500.0))
    assert params.payload == loaded.payload == Payload('tool0', mass, com, six)
    rebuilt = params.chain(urdf)
    assert rebuilt.payload == loaded.payload
    for key in ('masses', 'coms', 'inertias', 'motor_inertias', 'tip_offset'):
        np.testing.assert_array_equal(getattr(rebuilt, key), getattr(loaded, key), err_msg=key)
    with pytest.raises(ModelError) as info:      # on another tip it would be another body
        params.replace(tip_link='wrist_3_link').chain(urdf)
    assert str(info.value) == ("payload: held by link 'tool0', but the chain ends at "
                               "'wrist_3_link'")


@pytest.mark.parametrize('payload, says', [
    ('[1]', 'payload=[1]: expected {link, mass, center_of_mass, inertia}'),
    ('{mas: 1}', 'payload.mas: unknown key'),
    ('{link: 7, mass: 1}', 'payload.link=7'),
    ('{mass: -1}', 'payload.mass: expected a finite number >= 0 (kg), got -1'),
    ('{mass: 1, center_of_mass: [0, 0]}', 'payload.center_of_mass'),
    ('{mass: 1, inertia: [1, 1, 3, 0, 0, 0]}', 'payload.inertia'),
])
def test_a_bad_recorded_payload_is_one_line(payload, says):
    with pytest.raises(ValueError) as info:
        read_model_parameters(f'base_link: b\ntip_link: t\npayload: {payload}\n')
    assert says in str(info.value) and '\n' not in str(info.value), str(info.value)


def test_the_plant_simulates_the_recorded_payload(ur5):
    """The plant rebuilt from the recording: MuJoCo's M(q) and bias forces are our model's."""
    pytest.importorskip('mujoco')
    from primary_controller.sim.plant import bias_forces, mass_matrix, plant_from_parameters
    urdf, model, (mass, com, six) = ur5
    for numbers in ((mass, com, six), (1.0, (0.0, 0.0, 0.05), (0.0,) * 6)):   # a point mass too
        loaded = with_payload(model.with_extras(motor_inertias=np.full(6, 0.01)), *numbers)
        plant = plant_from_parameters(urdf, read_model_parameters(
            model_parameters_yaml(loaded, 1000.0)))
        q, dq, _ = random_states(loaded, 4, seed=12)
        zero = np.zeros_like(dq)
        for k in range(len(q)):
            A = dyn.inertia_matrix(loaded, q[k:k + 1])[0]
            assert _relative(mass_matrix(plant, q[k]), A) <= 1e-12
            assert _relative(mass_matrix(plant, q[k]), dyn.inertia_matrix(
                model.with_extras(motor_inertias=np.full(6, 0.01)), q[k:k + 1])[0]) > 1e-3
            bias = fast_dyn.generalized_forces(loaded, q[k:k + 1], dq[k:k + 1], zero[:1]).Q[0]
            assert _relative(bias_forces(plant, q[k], dq[k]), bias) <= 1e-12
