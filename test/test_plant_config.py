# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The plant's parameters and restart rule without ROS: `control.plant_config`.

The config file mirrors the specs; every bad value is one line naming parameter and value; the
restart rule decides each case the node meets (first sample, a stamp not after the last, a gap,
a plan start), in the node's order. The node's translation of messages: test_plant_node.py.
"""
import numpy as np
import pytest

from chains import paper_urdf
from param_files import assert_config_mirrors
from primary_controller.control import plant_config
from primary_controller.control.parameters import ConfigError
from primary_controller.control.plant_config import (ADVANCE, check_joint_counts,
                                                     command_columns, default_parameters,
                                                     description_parameter, DROP,
                                                     FIRST_SAMPLE, float_array_stamp,
                                                     NO_POSITION, PLAN_START, RESTART,
                                                     RestartRule, Step)

JOINTS = ('joint1', 'joint2')
S = 1_000_000_000      # 1 s in ns
T0 = 1_800_000_000 * S


def config(**given):
    """Return the PlantConfig of the defaults with given values."""
    return plant_config.plant_config({**default_parameters(), **given})


def test_config_file_mirrors_the_declared_parameters():
    assert_config_mirrors(plant_config, 'plant.yaml', 'plant')


def test_the_defaults_validate_to_typed_values():
    c = config()
    assert (c.controller, c.effort_topic, c.effort_topic_type) == (
        'primary_controller', 'primary_controller/joint_states', 'auto')
    assert c.kp.size == c.kd.size == c.initial_positions.size == 0
    assert c.max_gap_ns == S and c.substeps == 10 and c.queue_depth == 10000
    assert c.sync_on_plan is True and c.command_joints == () and c.xacro_arguments == ()
    assert c.restart_rule() == RestartRule(S, True, False)
    given = config(kp=[300, 200], initial_positions=[0.0, 1.0], max_gap_s=0.25,
                   sync_on_plan=False)
    np.testing.assert_array_equal(given.kp, [300.0, 200.0])
    assert given.restart_rule() == RestartRule(S // 4, False, True)
    with pytest.raises(AttributeError):
        given.max_gap_ns = 0                                  # frozen


@pytest.mark.parametrize('given, expected', [
    ({'kp': ['a', 'b']}, "parameter kp=['a', 'b']: expected a list of numbers"),
    ({'kd': [1.0, float('nan')]}, 'parameter kd=[1.0, nan]: values must be finite'),
    ({'initial_positions': ['x']},
     "parameter initial_positions=['x']: expected a list of numbers"),
    ({'command_joints': [1, 2]}, 'parameter command_joints=[1, 2]: expected a list of strings'),
    ({'max_gap_s': -1.0}, 'parameter max_gap_s=-1.0: must be a finite number >= 0'),
    ({'max_gap_s': float('inf')}, 'parameter max_gap_s=inf: must be a finite number >= 0'),
    ({'controller': '/'}, "parameter controller='': expected the controller node's name"),
    ({'effort_topic': ''}, "parameter effort_topic='': expected a topic name"),
    ({'xacro_arguments': 'a:=b'}, "parameter xacro_arguments='a:=b': expected a list of strings"),
])
def test_a_bad_value_is_one_line_naming_parameter_and_value(given, expected):
    with pytest.raises(ConfigError) as error:
        config(**given)
    assert str(error.value) == expected


def test_the_description_parameters_text_then_file_then_the_topic(tmp_path):
    path = tmp_path / 'arm.urdf'
    path.write_text(paper_urdf())
    assert description_parameter(config()) is None                       # the topic
    assert description_parameter(config(robot_description_file=str(path))) == paper_urdf()
    assert description_parameter(config(robot_description='<robot/>',
                                        robot_description_file=str(path))) == '<robot/>'
    with pytest.raises(ConfigError) as error:
        description_parameter(config(robot_description_file='/no/such.urdf'))
    assert str(error.value).startswith(
        "parameter robot_description_file: '/no/such.urdf': cannot read"), error.value
    assert '\n' not in str(error.value)
    with pytest.raises(ConfigError) as error:
        description_parameter(config(robot_description_file=str(path),
                                     xacro_arguments=['a:=b']))
    assert str(error.value).startswith('parameter xacro_arguments: given, but '), error.value


def test_gains_and_initial_positions_have_one_value_per_joint_or_none():
    check_joint_counts(config(), JOINTS)
    check_joint_counts(config(kp=[1.0, 2.0], kd=[0.1, 0.2], initial_positions=[0, 1]), JOINTS)
    with pytest.raises(ConfigError) as error:
        check_joint_counts(config(kd=[1.0]), JOINTS)
    assert str(error.value) == ("parameter kd=[1.0]: expected 2 values (joints ['joint1', "
                                "'joint2']) or []")


def test_a_float_array_is_read_in_command_joints_order_else_the_controllers():
    columns, count = command_columns(config(command_joints=['joint2', 'x', 'joint1']),
                                     JOINTS, JOINTS)
    assert columns.tolist() == [2, 0] and count == 3
    columns, count = command_columns(config(), ('joint2', 'joint1'), JOINTS)
    assert columns.tolist() == [1, 0] and count == 2
    with pytest.raises(ConfigError) as error:
        command_columns(config(command_joints=['joint2']), JOINTS, JOINTS)
    assert str(error.value) == ("parameter command_joints=['joint2']: joints ['joint1'] of the "
                                'chain are missing')


def test_float_array_samples_are_timed_by_the_rate():
    assert [float_array_stamp(T0, k, 1000.0) - T0 for k in (0, 1, 1151)] == [
        0, 1_000_000, 1_151_000_000]
    assert float_array_stamp(0, 1, 3.0) == 333_333_333       # rounded to the ns


RULE = RestartRule(max_gap_ns=S)
MS = 1_000_000


def test_the_first_sample_restarts_the_plant_from_it_or_from_initial_positions():
    assert RULE.step(None, T0) == Step(RESTART, FIRST_SAMPLE)
    assert RULE.step(None, T0, plan_start=True) == Step(RESTART, FIRST_SAMPLE)
    assert RULE.step(None, T0, has_position=False) == Step(
        NO_POSITION, 'a first JointState without position (set initial_positions)')
    with_initial = RestartRule(S, has_initial=True)
    assert with_initial.step(None, T0) == Step(RESTART, FIRST_SAMPLE, from_initial=True)
    assert with_initial.step(None, T0, has_position=False) == Step(RESTART, FIRST_SAMPLE, True)
    assert RULE.step(None, T0).log_line(T0) == ''              # the first one is not logged


@pytest.mark.parametrize('t', [T0, T0 - MS])
def test_a_stamp_not_after_the_last_is_dropped(t):
    step = RULE.step(T0, t, plan_start=True)
    assert step == Step(DROP, f'a sample stamped {t} ns, not after the last one ({T0} ns)')
    assert step.log_line(t) == ''


def test_a_gap_longer_than_max_gap_s_restarts_at_the_new_sample():
    assert RULE.step(T0, T0 + S) == Step(ADVANCE)                  # as long: integrated
    step = RULE.step(T0, T0 + S + MS)
    assert step == Step(RESTART, 'gap of 1.001 s')
    assert step.log_line(T0 + S + MS) == (
        f"gap of 1.001 s at {T0 + S + MS} ns: plant state set to the sample's q, dq")
    # From the sample even with initial_positions (they are the first sample's only); the
    # gap is named before a plan start on the same sample.
    assert RestartRule(S, has_initial=True).step(T0, T0 + 2 * S, plan_start=True) == Step(
        RESTART, 'gap of 2.000 s')
    assert RULE.step(T0, T0 + 2 * S, has_position=False) == Step(
        NO_POSITION, 'a first JointState without position (set initial_positions)')
    assert RestartRule(0).step(T0, T0 + 1) == Step(RESTART, 'gap of 0.000 s')


def test_a_plan_start_restarts_at_its_planned_state_with_sync_on_plan():
    step = RULE.step(T0, T0 + MS, plan_start=True)
    assert step == Step(RESTART, PLAN_START)
    assert step.log_line(T0 + MS) == (
        f"plan start at {T0 + MS} ns: plant state set to the sample's q, dq")
    assert RULE.step(T0, T0 + MS, plan_start=True, has_position=False) == Step(ADVANCE)
    off = RestartRule(S, sync_on_plan=False)
    assert off.step(T0, T0 + MS, plan_start=True) == Step(ADVANCE)
    assert RULE.step(T0, T0 + MS) == Step(ADVANCE)
