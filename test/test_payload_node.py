# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A payload set at run time through the controller's parameter services, as ros2 param does.

`ros2 param set` sends one SetParameters request per parameter, `ros2 param load` and
SetParametersAtomically several at once; over the service rclpy hands a double array over as an
`array.array('d')`, which the centre of mass and the inertia were refused as ("got
array('d', ...)"). Here each way sets payload.center_of_mass and payload.inertia on a
controller node, and the torques it then streams on ~/dynamics are Pinocchio's RNEA of the paper
arm with the same body appended to the tip link (`test_payload._pinocchio`).
"""
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from robot_catalogue import pinocchio_reference
from ros_harness import Harness, Listener, wait_for
from test_payload import _pinocchio

from primary_controller.control.controller_config import config_from_file
from primary_controller.core.payload import inertia_tensor
from primary_controller.paths import config_file
from primary_controller.ros.controller_node import PrimaryController
from primary_controller.stamps import stamp_ns

START, GOAL = (0.5, 0.3), (0.5, 0.5)
MASS, COM, INERTIA = 2.0, [0.05, 0.02, 0.1], [0.02, 0.025, 0.03, 0.001, 0.002, 0.003]


@pytest.fixture(scope='module')
def controller():
    """Return (the node, a Listener, a parameter client) of a controller in /rtload."""
    harness = Harness()
    try:
        node = harness.add(PrimaryController(context=harness.context, namespace='rtload'))
        listener = Listener(harness, '/rtload')
        listener.wait_for_stream()
        client = AsyncParameterClient(listener.node, '/rtload/primary_controller')
        assert client.wait_for_services(10.0)
        yield node, listener, client
    finally:
        harness.close()


def answered(future):
    wait_for(future.done, 10.0, 'no answer from the parameter service')
    return future.result()


def set_one_by_one(client, values):
    """Set each parameter in a SetParameters request of its own, as `ros2 param set` does."""
    for name, value in values:
        (result,) = answered(client.set_parameters([Parameter(name, value=value)])).results
        assert result.successful, result.reason


def set_together(client, values):
    """Set the parameters in one SetParameters request, as `ros2 param load` does."""
    results = answered(client.set_parameters([Parameter(n, value=v) for n, v in values]))
    for result in results.results:
        assert result.successful, result.reason


def set_atomically(client, values):
    """Set the parameters in one SetParametersAtomically request."""
    result = answered(client.set_parameters_atomically(
        [Parameter(n, value=v) for n, v in values])).result
    assert result.successful, result.reason


def streamed_run(listener, response):
    """Return q, q', q'', Q (N, 2) of the planned run as ~/dynamics streamed it."""
    poses = response.plan.poses
    t0, t1 = stamp_ns(poses[0].header.stamp), stamp_ns(poses[-1].header.stamp)

    def newest():
        msgs = listener.dynamics(0)
        return stamp_ns(msgs[-1].header.stamp) if msgs else 0
    wait_for(lambda: newest() >= t1, 20.0, 'the motion streamed')
    run = [m for m in listener.dynamics(0) if t0 <= stamp_ns(m.header.stamp) <= t1]
    assert len(run) == len(response.plan.poses)
    point = [m.points[0] for m in run]
    return (np.array([getattr(p, field) for p in point])
            for field in ('positions', 'velocities', 'accelerations', 'effort'))


def pinocchio_rnea(q, dq, ddq, payload):
    """Return Pinocchio's Q (N, 2) of the paper arm, with the body appended to its tip link."""
    model = config_from_file().model
    urdf = config_file('paper_2dof.urdf').read_text(encoding='utf-8')
    ref = (_pinocchio(urdf, model, MASS, COM, inertia_tensor(INERTIA)) if payload
           else pinocchio_reference(urdf, model))
    ref.model.armature = np.array(model.motor_inertias)     # I_m of eq. (20), (22)
    ref.data = ref.model.createData()
    return ref.rnea(q, dq, ddq)


@pytest.mark.parametrize('how', [set_one_by_one, set_together, set_atomically])
def test_a_payload_set_through_the_parameter_services_streams_pinocchios_torques(controller,
                                                                                 how):
    node, listener, client = controller
    wait_for(lambda: listener.reset().success, 20.0, 'the controller stays busy')
    how(client, [('payload.mass', 0.0), ('payload.center_of_mass', [0.0, 0.0, 0.0]),
                 ('payload.inertia', [0.0] * 6)][::-1])
    how(client, [('payload.mass', MASS), ('payload.center_of_mass', COM),
                 ('payload.inertia', INERTIA)])
    response = listener.plan(START, GOAL, 0.5)
    assert len(response.plan.poses) == 501, listener.rejection_reasons()[-1:]
    q, dq, ddq, Q = streamed_run(listener, response)
    reference = pinocchio_rnea(q, dq, ddq, payload=True)
    np.testing.assert_allclose(Q, reference, rtol=0, atol=1e-9 * np.abs(reference).max())
    bare = pinocchio_rnea(q, dq, ddq, payload=False)
    assert np.abs(Q - bare).max() > 0.1 * np.abs(bare).max()     # the payload told
    assert node.model.payload.center_of_mass == tuple(COM)
