# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
controller_node as a managed node (autostart:=false): each transition by its service.

unconfigured: nothing streams. configure: the planned state streams, no effort command; plans
are refused "inactive", checks answered. activate: the effort commands start with the hold's
G(q); plans run. deactivate mid-motion: the motion is brought to rest, the last command
(effort_stop_command hold: G(q) at rest) goes out and no effort command after it. activate
again, then shutdown: exit 0. cleanup is refused with the reason.
"""
import os
import signal
import time

import numpy as np
import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.srv import GetPlan
from ros_harness import effort_reader, Listener, stamp_ns, start_process, wait_for, wait_past

from primary_controller.control.controller_config import default_parameters, load_config
from primary_controller.core.planner import holding_torque
from primary_controller.ros.plan_client import build_request

GRAVITY = [0.0, -9.81, 0.0]


class Managed:
    """The lifecycle services of a controller in namespace ns."""

    def __init__(self, listener, ns):
        self.listener = listener
        base = f'/{ns}/primary_controller'
        self.change = listener.node.create_client(ChangeState, base + '/change_state')
        self.get = listener.node.create_client(GetState, base + '/get_state')

    def state(self):
        return self.listener.call(self.get, GetState.Request()).current_state.label

    def transition(self, transition_id):
        return self.listener.call(self.change, ChangeState.Request(
            transition=Transition(id=transition_id)), timeout=30.0).success


def quiet(messages, timeout=15.0):
    """Return how many messages came once none came for 0.3 s (a loaded reader's backlog)."""
    deadline = time.monotonic() + timeout
    count = -1
    while count != len(messages):
        assert time.monotonic() < deadline, f'{len(messages)} messages and still coming'
        count = len(messages)
        time.sleep(0.3)
    return count


@pytest.mark.timeout(180)
def test_every_transition_by_its_service_and_no_effort_command_outside_active(harness):
    ns = f'managed{os.getpid()}'
    _, efforts = effort_reader(harness, ns)
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', 'autostart:=false', '-p', f'gravity:={GRAVITY}',
                         '-p', 'effort_command_topic:=effort_controller/commands',
                         '-p', 'stop_time:=0.5')
    try:
        listener = Listener(harness, ns=f'/{ns}')
        managed = Managed(listener, ns)
        assert managed.state() == 'unconfigured'
        time.sleep(0.5)
        assert listener.count() == 0 and efforts == []          # nothing streams yet
        assert managed.transition(Transition.TRANSITION_CONFIGURE)
        assert managed.state() == 'inactive'
        listener.wait_for_stream(n=500, timeout=30.0)
        assert efforts == []
        assert list(listener.plan((0.5, 0.3), (0.5, 0.5), 1.0).plan.poses) == []
        assert listener.rejection_reasons()[-1].startswith('inactive: the controller is not '
                                                           'active'), listener.rejection_reasons()
        check = listener.node.create_client(GetPlan, f'/{ns}/primary_controller/check_trajectory')
        assert len(listener.call(check, build_request((0.5, 0.3), (0.5, 0.5), 1.0))
                   .plan.poses) == 1001
        assert managed.transition(Transition.TRANSITION_ACTIVATE)
        assert managed.state() == 'active'
        wait_for(lambda: len(efforts) > 0, 10.0, 'the first effort command')
        model = load_config(dict(default_parameters(), gravity=GRAVITY).__getitem__).model
        q0 = np.array(listener.joint_states(listener.count() - 1)[0].position)
        np.testing.assert_allclose(efforts[0].data, holding_torque(model, q0), rtol=0,
                                   atol=1e-9)
        answer = listener.plan((0.5, 0.3), (0.5, 0.5), 4.0)
        t_start = stamp_ns(answer.plan.poses[0].header.stamp)
        wait_past(t_start + 1_000_000_000, 30.0, 'the motion did not run 1 s')
        assert managed.transition(Transition.TRANSITION_DEACTIVATE)
        assert managed.state() == 'inactive'
        count = quiet(efforts)            # the reader's backlog taken: then none comes
        time.sleep(0.5)
        assert len(efforts) == count                          # no effort command after it
        at_rest = np.array(listener.joint_states(listener.count() - 1)[0].position)
        assert np.abs(np.array(listener.joint_states(listener.count() - 1)[0].velocity)).max() \
            == 0.0
        np.testing.assert_allclose(efforts[-1].data, holding_torque(model, at_rest), rtol=0,
                                   atol=1e-9)                # the last command: hold at rest
        assert not managed.transition(Transition.TRANSITION_CLEANUP)
        assert managed.transition(Transition.TRANSITION_ACTIVATE)
        wait_for(lambda: len(efforts) > count + 10, 10.0, 'the effort commands again')
        assert managed.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and 'Traceback' not in err, err[-3000:]
    assert 'cleanup is not supported' in err, err[-3000:]


@pytest.mark.timeout(120)
def test_a_stop_time_set_while_unconfigured_is_checked_at_configure(harness):
    """ros2 param set stop_time 0.1 before configure (not checked then): configure refuses it."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    ns = f'late_stop_time{os.getpid()}'
    proc = start_process('controller_node', '--ros-args', '-r', f'__ns:=/{ns}',
                         '-p', 'autostart:=false', '-p', f'gravity:={GRAVITY}')
    try:
        listener = Listener(harness, ns=f'/{ns}')
        managed = Managed(listener, ns)
        assert managed.state() == 'unconfigured'
        client = listener.node.create_client(SetParameters,
                                             f'/{ns}/primary_controller/set_parameters')
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.1)
        result = listener.call(client, SetParameters.Request(
            parameters=[Parameter(name='stop_time', value=value)]))
        assert result.results[0].successful, result
        assert not managed.transition(Transition.TRANSITION_CONFIGURE)
        assert managed.state() == 'unconfigured'
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert ('configure failed: parameter stop_time=0.1: too short for the effort limits at '
            'initial_positions') in err, err[-3000:]
