# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
joint_limits overrides of the URDF limits: what each key does, every bad input named.

MoveIt's joint_limits.yaml and ros2_control's joint_limits.NAME.KEY.
"""
import math

import numpy as np
import pytest

from chains import paper_urdf
from robot_catalogue import DATA
from primary_controller.core.joint_limits import joint_limit_overrides, merge_limits
from primary_controller.core.errors import ModelError
from primary_controller.control.robot_description import read_joint_limits_file
from primary_controller.core.urdf import load_chain


def load(limits):
    return load_chain(paper_urdf(), 'base_link', 'payload', joint_limits=limits)


def test_each_key_overrides_or_removes_one_limit():
    model = load({'joint1': {'has_position_limits': True, 'min_position': -1.0,
                             'max_position': 2.0, 'has_velocity_limits': False,
                             'max_effort': 12.5},
                  'joint2': {'has_position_limits': False, 'has_velocity_limits': True,
                             'has_effort_limits': False}})
    np.testing.assert_array_equal(model.lower, [-1.0, -math.inf])
    np.testing.assert_array_equal(model.upper, [2.0, math.inf])
    np.testing.assert_array_equal(model.velocity, [math.inf, 5.0])    # true alone: the URDF's
    np.testing.assert_array_equal(model.effort, [12.5, math.inf])


def test_keys_this_package_does_not_check_are_accepted():
    model = load({'joint1': {'has_acceleration_limits': True, 'max_acceleration': 3.0,
                             'has_jerk_limits': False, 'angle_wraparound': False}})
    assert model.velocity[0] == 5.0 and model.effort[0] == 30.0


@pytest.mark.parametrize('limits, parameter, fragment', [
    ({'joint1': {'max_velocty': 1.0}}, 'joint_limits.joint1', 'unknown key(s) max_velocty'),
    ({'joint1': {'max_velocity': 0.0}}, 'joint_limits.joint1.max_velocity', 'must be > 0'),
    ({'joint1': {'max_effort': 'big'}}, 'joint_limits.joint1.max_effort', "'big'"),
    ({'joint1': {'max_effort': float('nan')}}, 'joint_limits.joint1.max_effort', 'finite'),
    ({'joint1': {'has_velocity_limits': 'yes'}}, 'joint_limits.joint1.has_velocity_limits',
     'true or false'),
    ({'joint1': {'min_position': -1.0}}, 'joint_limits.joint1', 'max_position is missing'),
    ({'joint1': {'min_position': 1.0, 'max_position': -1.0}}, 'joint_limits.joint1',
     'min_position=1 > max_position=-1'),
    ({'joint1': 3.0}, 'joint_limits.joint1', 'must be a mapping'),
    ({'elbow': {'max_velocity': 1.0}}, 'joint_limits.elbow', "'elbow' is not a moving joint"),
    ({'payload_joint': {'max_velocity': 1.0}}, 'joint_limits.payload_joint',
     'not a moving joint'),
])
def test_bad_entries_name_the_key_and_value(limits, parameter, fragment):
    with pytest.raises(ModelError) as info:
        load(limits)
    assert info.value.parameter == parameter and fragment in str(info.value), str(info.value)


def test_keep_the_urdf_limit_where_the_urdf_gives_none():
    text = paper_urdf().replace('effort="30.0"', 'effort="0"')
    with pytest.raises(ModelError, match='has_effort_limits is true but max_effort is not given '
                                         'and the URDF gives none'):
        load_chain(text, 'base_link', 'payload',
                   joint_limits={'joint1': {'has_effort_limits': True}})
    model = load_chain(text, 'base_link', 'payload',
                       joint_limits={'joint1': {'max_effort': 7.0}})
    np.testing.assert_array_equal(model.effort, [7.0, math.inf])
    assert any("joint(s) 'joint2'" in note for note in model.notes)    # joint1 has one now


def test_moveit_file_and_parameters_on_top():
    data = read_joint_limits_file(str(DATA / 'panda_joint_limits.yaml'))
    assert data['panda_joint1']['max_velocity'] == 0.5
    merged = merge_limits(data, {'panda_joint1': {'max_velocity': 0.25}})
    assert merged['panda_joint1'] == {'has_velocity_limits': True, 'max_velocity': 0.25,
                                      'has_acceleration_limits': True,
                                      'max_acceleration': 3.75}
    assert data['panda_joint1']['max_velocity'] == 0.5            # not modified
    assert joint_limit_overrides(merged)['panda_joint1'].velocity == 0.25


@pytest.mark.parametrize('text, fragment', [
    ('joint_limit:\n  j: {}\n', 'top-level key joint_limits'),
    ('joint_limits: {}\nspeed: 1\n', 'unknown top-level key(s) speed'),
    ('joint_limits: [1, 2\n', 'not YAML'),
])
def test_bad_limits_files(tmp_path, text, fragment):
    path = tmp_path / 'limits.yaml'
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        read_joint_limits_file(str(path))
    assert info.value.parameter.startswith('joint_limits_file') and fragment in str(info.value)
