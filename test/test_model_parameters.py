# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""~/model_parameters: the controller's writer and the one reader give back the same model."""
import numpy as np
import pytest

from chains import paper_model
from robot_catalogue import CATALOGUE

from primary_controller.core.urdf import load_chain
from primary_controller.recording import model_parameters
from primary_controller.recording.model_parameters import ModelParameters, read_model_parameters


def assert_same_model(a, b):
    for field in ('joint_names', 'masses', 'coms', 'inertias', 'motor_inertias', 'gravity',
                  'joint_origins', 'axes', 'tip_offset'):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_the_paper_arm_round_trips():
    model = paper_model()
    params = read_model_parameters(model_parameters.model_parameters_yaml(model, 500.0))
    assert params.rate_hz == 500.0 and params.joint_names == ('joint1', 'joint2')
    assert_same_model(params.chain(model.description), model)


def test_a_robot_with_locked_joints_and_gravity_round_trips():
    """The Panda with its fingers locked off the chain at 0.03 m, gravity on."""
    chain = next(c for c in CATALOGUE if c.name == 'panda')
    urdf = chain.urdf()
    model = load_chain(urdf, chain.base_link, chain.tip_link, np.full(7, 0.1),
                       (0.0, 0.0, -9.81), {'panda_finger_joint1': 0.03})
    params = read_model_parameters(model_parameters.model_parameters_yaml(model, 1000.0))
    assert params.locked_joint_positions == {'panda_finger_joint1': 0.03}   # not its mimic
    assert_same_model(params.chain(urdf), model)
    moved = params.replace(locked_joint_positions={'panda_finger_joint1': 0.0})
    assert not np.array_equal(moved.chain(urdf).inertias, model.inertias)   # fingers closed


@pytest.mark.parametrize('text, says', [
    ('[1, 2]', 'expected a mapping'),
    ('base_link: b', 'tip_link=None: expected a link name'),
    ('base_link: b\ntip_link: t\nrate_hz: fast', "rate_hz='fast'"),
    ('base_link: b\ntip_link: t\ngravity: [0, 9.81]', 'gravity=[0, 9.81]: expected 3 numbers'),
    ('base_link: b\ntip_link: t\nmotor_inertias: [a]', "motor_inertias=['a']"),
    ('base_link: b\ntip_link: t\nlocked_joint_positions: [1]', 'locked_joint_positions=[1]'),
    ('base_link: [b', 'not YAML'),
])
def test_a_bad_mapping_names_the_key_and_the_value(text, says):
    with pytest.raises(ValueError) as info:
        read_model_parameters(text)
    assert says in str(info.value) and '\n' not in str(info.value)


def test_defaults_are_what_the_controller_writes_for_none():
    params = read_model_parameters('base_link: b\ntip_link: t')
    assert params == ModelParameters('b', 't')
    assert params.gravity == (0.0, 0.0, 0.0) and params.rate_hz == 1000.0
