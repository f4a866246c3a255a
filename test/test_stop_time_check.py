# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
stop_time too short for the effort limits: refused at configure and at a run-time set.

The shortest stop within the effort limits from the velocity limits (`core.stopping`,
`minimum_stop_time`) is what the refusal names; at that minimum the stop_time is taken, one
period less it is refused (the bound is the minimum itself, not a margin around it). The
PUMA 560 of config/ (effort limits 200/50 N m, 5 rad/s) and the paper's arm.
"""
import dataclasses

import numpy as np
import pytest
import yaml
from chains import paper_model
from test_controller_session import World

from primary_controller.control.controller_config import config_from_file
from primary_controller.control.parameters import ConfigError
from primary_controller.control.run_time_parameters import refusal
from primary_controller.control.stop import stop_time_refusal
from primary_controller.core.stopping import minimum_stop_time, stop_time_shortfall
from primary_controller.paths import config_file

RATE = 1000.0


def puma_file(tmp_path, stop_time):
    """Return config/puma560.yaml with stop_time set, written under tmp_path."""
    text = yaml.safe_load(config_file('puma560.yaml').read_text())
    node = next(iter(text.values()))['ros__parameters']
    node['stop_time'] = stop_time
    path = tmp_path / 'puma.yaml'
    path.write_text(yaml.safe_dump(text))
    return str(path)


def test_the_shortfall_is_none_from_the_minimum_on_and_names_the_joint_below_it():
    model = config_from_file(str(config_file('puma560.yaml'))).model
    q = np.array([0.0, 0.785, -3.14, 0.0, 0.785, 0.0])
    minimum = minimum_stop_time(model, q, RATE)
    assert stop_time_shortfall(model, q, minimum, RATE) is None
    short = stop_time_shortfall(model, q, minimum - 1 / RATE, RATE)
    assert short is not None and short.minimum == pytest.approx(minimum)
    assert short.torque > model.effort[short.joint]


def test_no_stop_time_can_help_velocity_limits_whose_torques_alone_exceed_the_efforts():
    """Centrifugal torques at the velocity limits over the efforts: None (not a refusal)."""
    model = paper_model()
    fast = dataclasses.replace(model, velocity=np.full(model.n, 1e4))
    assert stop_time_shortfall(fast, np.array([0.3, 0.5]), 0.5, RATE) is None


def test_configure_refuses_a_stop_time_too_short_naming_the_shortest_that_works(tmp_path):
    with pytest.raises(ConfigError) as refused:
        config_from_file(puma_file(tmp_path, 0.05))
    text = str(refused.value)
    assert text.startswith('parameter stop_time=0.05: too short for the effort limits at '
                           'initial_positions: a stop from the velocity limits in 0.05 s needs '
                           '|Q| = '), text
    minimum = float(text.rsplit('works there is ', 1)[1].split(' s')[0])
    config_from_file(puma_file(tmp_path, minimum))
    with pytest.raises(ConfigError):
        config_from_file(puma_file(tmp_path, minimum - 1 / RATE))


def test_a_run_time_stop_time_is_checked_at_the_held_state():
    w = World()
    model = w.session.model
    minimum = minimum_stop_time(model, w.session.held_q, RATE)
    short = minimum - 1 / RATE
    reason = w.session.stop_time_refusal(short)
    assert reason == stop_time_refusal(model, w.session.held_q, short, RATE, 'the held state')
    assert 'at the held state' in reason and f'works there is {minimum:.6g} s' in reason
    assert w.session.stop_time_refusal(minimum) == ''
    set_short = [type('P', (), {'name': 'stop_time', 'value': short})()]
    assert refusal(set_short, lambda name: None, 'tip', w.session.stop_time_refusal) == reason
    assert refusal(set_short, lambda name: None, 'tip', None) == ''


def test_a_stop_over_an_effort_limit_says_so_in_its_answer():
    """stop_time set short while a motion runs (checked at rest, the motion is faster): said."""
    from test_controller_session_stop import Cuts, running
    w = World(stop_time=0.3)
    running(w, duration=0.5, into_s=0.2)
    Cuts(w.stream)
    text = w.session.stop()[1]
    assert 'over its effort limit' not in text, text
    w = World(stop_time=0.005)
    running(w, duration=0.5, into_s=0.2)
    Cuts(w.stream)
    text = w.session.stop()[1]
    assert '; the stop needs |Q| = ' in text and 'over its effort limit 30' in text, text
