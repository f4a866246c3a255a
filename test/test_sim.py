# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The MuJoCo plant (primary_controller.sim): closed forms, the controller's model, tracking.

The plant is an independent engine on the same URDF: its mass matrix, bias forces and tip pose
equal the controller's model (core) on the paper's arm, the PUMA 560, the synthetic test
chains and real robot files (locked joints, branches, point masses); driven by closed-form
torques it follows closed-form motions (a prismatic joint under a linear force, a pendulum in
gravity); driven by the planned Q it follows the planned line within issue 14's bounds, and a
plant whose payload differs does not.
"""
import ast
import sys

import numpy as np
import pytest

from chains import paper_urdf, pin_chains, random_states
from conftest import REPO
from primary_controller.core.dynamics import generalized_forces, inertia_matrix
from primary_controller.core.errors import ModelError
from primary_controller.core.kinematics import rpy_matrix, tip_frame
from primary_controller.core.planner import plan_line, PlannerSettings, tip_pose as core_tip
from primary_controller.core.urdf import load_chain
from primary_controller.review.tracking import tracking
from primary_controller.recording.model_parameters import (model_parameters_yaml,
                                                           read_model_parameters)
from primary_controller.control.controller_config import config_from_file
from primary_controller.sim.plant import (bias_forces, build_plant, INTEGRATORS, mass_matrix,
                                          plant_from_parameters, PlantError, tip_pose)
from primary_controller.sim.simulate import simulate, Simulator

PAPER_BOUND = 0.05e-3     # m, issue 14: the paper case open loop
PUMA_BOUND = 0.5e-3       # m, issue 14: PUMA 560 with gravity, a 3 s line, open loop
PAPER_MOTORS = [1.8e-2, 4.7605e-2]


def _puma():
    """Return the controller's `Config` of config/puma560.yaml."""
    return config_from_file(REPO / 'config' / 'puma560.yaml')


def _stamps(t):
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def slider_urdf(mass=2.0, axis='1 0 0'):
    """Return a one-link URDF: a prismatic joint along axis carrying a box of mass kg."""
    return f"""<robot name="slider">
  <link name="base_link"/>
  <joint name="slide" type="prismatic">
    <parent link="base_link"/><child link="carriage"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="{axis}"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="carriage">
    <visual><geometry><mesh filename="package://nowhere/carriage.stl"/></geometry></visual>
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
    <inertial><origin xyz="0.05 0 0"/><mass value="{mass}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial>
  </link>
</robot>
"""


def pendulum_urdf(mass=1.5, length=0.4, inertia=0.02):
    """Return a pendulum: revolute about y, centre of mass `length` m below the axis."""
    return f"""<robot name="pendulum">
  <link name="base_link"/>
  <joint name="swing" type="continuous">
    <parent link="base_link"/><child link="bob"/><axis xyz="0 1 0"/>
  </joint>
  <link name="bob">
    <inertial><origin xyz="0 0 -{length}"/><mass value="{mass}"/>
      <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="bob"/><child link="tip"/><origin xyz="0 0 -{2 * length}"/>
  </joint>
  <link name="tip"/>
</robot>
"""


# ------------------------------------------------------------------------- closed forms
def test_prismatic_joint_under_a_linear_force_follows_the_closed_form():
    """
    M x'' = a + b t + m g_axis with M = m + armature, at irregular stamps (jittered 1 kHz).

    Linear hold: the closed form cubic; zero hold: the exact piecewise-constant recursion.
    A wrong armature or a swapped hold is caught.
    """
    m, armature, a, b = 2.0, 0.7, 3.0, -4.0
    axis = np.array([1.0, 0.0, 0.0])
    gravity = np.array([0.5, -1.0, -9.81])
    plant = build_plant(slider_urdf(m), 'base_link', 'carriage', [armature], gravity)
    R = rpy_matrix([0.3, -0.2, 0.5])
    g_axis = float((R @ axis) @ gravity)        # gravity along the slide, base frame
    M = m + armature
    rng = np.random.default_rng(5)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5e-3, 1.6e-3, 1500))])
    t_ns = _stamps(t)
    t = t_ns * 1e-9
    force = a + b * t
    x0, v0 = 0.05, -0.2
    run = simulate(plant, t_ns, force[:, None], [x0], [v0])
    acc0 = (a + m * g_axis) / M
    x = x0 + v0 * t + acc0 * t ** 2 / 2 + b * t ** 3 / (6 * M)
    v = v0 + acc0 * t + b * t ** 2 / (2 * M)
    np.testing.assert_allclose(run.q[:, 0], x, atol=1e-9)
    np.testing.assert_allclose(run.dq[:, 0], v, atol=1e-9)
    np.testing.assert_allclose(run.effort[:, 0], force)
    # The tip pose: the carriage frame slides along its axis from the joint origin.
    np.testing.assert_allclose(run.tip_x, [0.1, 0.2, 0.3] + x[:, None] * (R @ axis), atol=1e-9)
    held = simulate(plant, t_ns, force[:, None], [x0], [v0], hold='zero')
    xz, vz = [x0], [v0]
    for k in range(len(t) - 1):
        h, acc = t[k + 1] - t[k], (force[k] + m * g_axis) / M
        xz.append(xz[-1] + vz[-1] * h + acc * h * h / 2)
        vz.append(vz[-1] + acc * h)
    np.testing.assert_allclose(held.q[:, 0], xz, atol=1e-9)
    assert np.max(np.abs(held.q[:, 0] - x)) > 1e-6       # the two rules differ measurably
    light = build_plant(slider_urdf(m), 'base_link', 'carriage', [0.0], gravity)
    assert np.max(np.abs(simulate(light, t_ns, force[:, None], [x0], [v0]).q[:, 0] - x)) > 1e-3


def test_pendulum_in_gravity_follows_the_motion_its_closed_form_torque_prescribes():
    """
    J theta'' + m g l sin(theta) = tau, J = I_yy + m l^2 + I_m: tau of a chosen theta(t).

    Simulated from theta(0), theta'(0) under tau at 1 kHz (linear hold), theta(t) is followed
    to 1e-5 rad over 2 s of large swings; the tip is where the pendulum's geometry puts it.
    """
    m, length, inertia, motor, g = 1.5, 0.4, 0.02, 0.05, 9.81
    plant = build_plant(pendulum_urdf(m, length, inertia), 'base_link', 'tip', [motor],
                        [0.0, 0.0, -g])
    J = inertia + m * length ** 2 + motor
    t = np.arange(2001) * 1e-3
    w1, w2 = 2.0, 5.0
    theta = 1.0 * np.sin(w1 * t) + 0.3 * np.sin(w2 * t)
    dtheta = w1 * np.cos(w1 * t) + 0.3 * w2 * np.cos(w2 * t)
    ddtheta = -w1 ** 2 * np.sin(w1 * t) - 0.3 * w2 ** 2 * np.sin(w2 * t)
    tau = J * ddtheta + m * g * length * np.sin(theta)
    run = simulate(plant, _stamps(t), tau[:, None], [theta[0]], [dtheta[0]])
    error = np.max(np.abs(run.q[:, 0] - theta))
    assert error < 1e-5, error
    np.testing.assert_allclose(run.tip_x[:, 0], -2 * length * np.sin(theta), atol=2e-5)
    np.testing.assert_allclose(run.tip_x[:, 2], -2 * length * np.cos(theta), atol=2e-5)
    # Without the motor inertia (armature) the same torques miss the motion by far.
    bare = build_plant(pendulum_urdf(m, length, inertia), 'base_link', 'tip', [0.0],
                       [0.0, 0.0, -g])
    assert np.max(np.abs(simulate(bare, _stamps(t), tau[:, None], [theta[0]],
                                  [dtheta[0]]).q[:, 0] - theta)) > 100 * error


# ------------------------------------------------------------------- the controller's model
def _catalogue_cases():
    from robot_catalogue import CATALOGUE
    wanted = {'panda_tcp', 'pr2_torso_right_arm', 'icub_right_leg', 'ur5_gripper', 'two_dof',
              'talos_torso_left_arm', 'double_pendulum_continuous'}
    return [c for c in CATALOGUE if c.name in wanted]


def _compare_with_core(plant, count=4, seed=1):
    model = plant.chain
    q, dq, _ = random_states(model, count, seed)
    A = inertia_matrix(model, q)
    M = np.array([mass_matrix(plant, row) for row in q])
    np.testing.assert_allclose(M, A, atol=1e-12 * np.max(np.abs(A)))
    Q = generalized_forces(model, q, dq, np.zeros_like(q)).Q
    bias = np.array([bias_forces(plant, a, b) for a, b in zip(q, dq)])
    np.testing.assert_allclose(bias, Q, atol=1e-12 * max(np.max(np.abs(Q)), 1.0))
    x, R = tip_pose(plant, q)
    T = tip_frame(model, q)
    np.testing.assert_allclose(x, T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(R, T[:, :3, :3], atol=1e-12)


@pytest.mark.parametrize('chain', pin_chains(), ids=lambda c: c.name)
def test_plant_equals_the_controller_model_on_the_test_chains(chain):
    motors = np.linspace(0.01, 0.05, chain.model().n)
    plant = build_plant(chain.urdf, chain.base_link, chain.tip_link, motors, chain.gravity)
    _compare_with_core(plant)


@pytest.mark.parametrize('chain', _catalogue_cases(), ids=lambda c: c.name)
def test_plant_equals_the_controller_model_on_real_robot_files(chain):
    """Meshes dropped, mimic fingers and branches locked, point masses and rods restored."""
    plant = build_plant(chain.urdf(), chain.base_link, chain.tip_link, None, [0.3, -1.0, -9.81])
    _compare_with_core(plant)


def test_locked_joints_are_fixed_where_the_controller_locks_them():
    """A prismatic finger and a revolute joint beyond the tip, at non-default positions."""
    from robot_catalogue import CATALOGUE
    (chain,) = [c for c in CATALOGUE if c.name == 'panda_to_link4']
    locked = {'panda_joint5': 0.7, 'panda_joint7': -1.1, 'panda_finger_joint1': 0.03}
    plant = build_plant(chain.urdf(), chain.base_link, chain.tip_link, None, [0.0, 0.0, -9.81],
                        locked)
    assert {j.name: j.value for j in plant.chain.locked_joints}['panda_joint5'] == 0.7
    _compare_with_core(plant)
    other = build_plant(chain.urdf(), chain.base_link, chain.tip_link, None, [0.0, 0.0, -9.81])
    q = np.full((1, 4), 0.3)
    assert not np.allclose(bias_forces(plant, q[0], q[0]), bias_forces(other, q[0], q[0]))


def test_puma560_inertials_are_restored_as_given():
    """
    Link 1 (m = 0, I_yy only) and link 3 (triangle inequality violated) are written exactly.

    MuJoCo would refuse both; balanceinertia would average link 3's moments.
    """
    model = _puma().model
    plant = build_plant(model.description, 'base_link', 'link6', model.motor_inertias,
                        model.gravity)
    assert {'link1', 'link3'} <= set(plant.restored)
    body = plant.model.body('link3').id
    np.testing.assert_allclose(sorted(plant.model.body_inertia[body]), [0.0125, 0.066, 0.086])
    assert plant.model.body_mass[plant.model.body('link1').id] == 0.0
    _compare_with_core(plant)


def test_the_rewritten_urdf_has_no_geometry_and_fixed_locked_joints():
    from robot_catalogue import CATALOGUE
    (chain,) = [c for c in CATALOGUE if c.name == 'panda_tcp']
    plant = build_plant(chain.urdf(), chain.base_link, chain.tip_link)
    assert '<visual' not in plant.urdf and '<collision' not in plant.urdf
    assert 'mimic' not in plant.urdf
    assert plant.model.ngeom == 0 and plant.model.nv == 7
    # No <limit> is copied, so no joint is limited (no hard stops, no option needed).
    assert '<limit' not in plant.urdf and not plant.model.jnt_limited.any()
    assert plant.model.opt.integrator == INTEGRATORS['RK4']
    assert plant.max_step_s == pytest.approx(1e-4)
    assert plant.model.body(chain.tip_link).id == plant.tip_body


def test_a_urdf_mujoco_cannot_compile_is_one_line():
    """The controller takes a 1e-11 axis (it normalises it); MuJoCo's compiler does not."""
    urdf = paper_urdf().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1e-11"/>', 1)
    load_chain(urdf, 'base_link', 'payload')
    with pytest.raises(PlantError) as info:
        build_plant(urdf, 'base_link', 'payload')
    message = str(info.value)
    assert '\n' not in message and 'MuJoCo cannot compile' in message, message
    assert 'axis too small' in message and 'joint1' in message, message
    with pytest.raises(ModelError, match='tip_link'):
        build_plant(paper_urdf(), 'base_link', 'nowhere')


def test_a_joint_that_moves_no_inertia_needs_its_motor_inertia():
    """
    A pendulum whose bob is a point mass on its own axis: M = armature only.

    Without a motor inertia the plant is refused (singular); `require_definite=False` (the
    node's check of a URDF given before ~/model_parameters) only compiles it.
    """
    urdf = pendulum_urdf(mass=1.5, length=0.0, inertia=0.0)
    with pytest.raises(PlantError, match='singular'):
        build_plant(urdf, 'base_link', 'tip')
    assert build_plant(urdf, 'base_link', 'tip', require_definite=False).n == 1
    plant = build_plant(urdf, 'base_link', 'tip', [0.05])
    assert 'bob' in plant.restored
    np.testing.assert_allclose(mass_matrix(plant, [0.3]), [[0.05]], rtol=1e-12)


def test_simulate_is_pure_and_checks_its_inputs():
    plant = build_plant(paper_urdf(), 'base_link', 'payload', PAPER_MOTORS)
    step = plant.model.opt.timestep
    t_ns = np.array([0, 700_000, 2_000_000, 2_500_000])
    first = simulate(plant, t_ns, np.ones((4, 2)), [0.0, 1.0])
    assert plant.model.opt.timestep == step
    np.testing.assert_array_equal(simulate(plant, t_ns, np.ones((4, 2)), [0.0, 1.0]).q, first.q)
    with pytest.raises(PlantError, match='stamps must increase'):
        simulate(plant, t_ns[::-1], np.ones((4, 2)), [0.0, 1.0])
    with pytest.raises(PlantError, match='effort'):
        simulate(plant, t_ns, np.ones((4, 3)), [0.0, 1.0])
    with pytest.raises(PlantError, match='kp'):
        Simulator(plant, kp=[1.0])
    sim = Simulator(plant, kp=[1.0, 1.0])
    with pytest.raises(PlantError, match='planned q and dq'):
        sim.reset(0, [0.0, 1.0], effort=[0.0, 0.0])
    with pytest.raises(PlantError, match='hold'):
        Simulator(plant, hold='cubic')


# ------------------------------------------------------------------------------ tracking
def _paper_plan():
    model = load_chain(paper_urdf(), 'base_link', 'payload', PAPER_MOTORS)
    q0 = config_from_file().initial_positions
    return plan_line(model, q0, [0.5, 0.3, 0.0], [0.5, 0.5, 0.0], 1.15)


def _puma_plan():
    config = _puma()
    model, q0 = config.model, config.initial_positions
    x0, R0 = core_tip(model, q0)
    plan = plan_line(model, q0, x0, x0 + [0.1, 0.1, -0.1], 3.0, PlannerSettings(), R0, R0)
    return config.urdf, read_model_parameters(model_parameters_yaml(model, config.rate_hz)), plan


def _track(plant, plan, **kwargs):
    t_ns = _stamps(plan.t)
    run = simulate(plant, t_ns, plan.terms.Q, plan.q[0], plan.dq[0], q_ref=plan.q,
                   dq_ref=plan.dq, **kwargs)
    return tracking(t_ns, plan.x, plan.q, run.t_ns, run.q, run.tip_x)


def test_paper_plan_open_loop_stays_on_the_line():
    """Issue 14: the planned Q, open loop, keeps the tip within 0.05 mm of the line."""
    plan = _paper_plan()
    plant = build_plant(paper_urdf(), 'base_link', 'payload', PAPER_MOTORS)
    report = _track(plant, plan)
    assert report.missing_samples == 0
    assert report.max_line_deviation <= PAPER_BOUND, report.max_line_deviation
    # Measured: 0.12 um from the line, 0.67 um from the planned point: both far inside.
    assert report.max_tip_error < 0.01e-3 and np.all(report.max_joint_error < 1e-5)


def test_paper_plan_fails_the_bound_when_the_plant_payload_is_doubled():
    """The same torques on a plant whose payload is 1 kg instead of 0.5 kg leave the line."""
    plan = _paper_plan()
    heavy = paper_urdf().replace('<mass value="0.5"/>', '<mass value="1.0"/>')
    assert heavy != paper_urdf()
    plant = build_plant(heavy, 'base_link', 'payload', PAPER_MOTORS)
    report = _track(plant, plan)
    assert report.max_line_deviation > PAPER_BOUND, report.max_line_deviation
    assert report.max_line_deviation > 1e-3        # measured ~7 mm
    # The joint PD around the feedforward brings the heavy plant back near the line.
    servo = _track(plant, plan, kp=[400.0, 400.0], kd=[40.0, 40.0])
    assert servo.max_line_deviation < report.max_line_deviation / 20


def test_puma560_3s_line_with_gravity_open_loop_within_half_a_millimetre():
    urdf, params, plan = _puma_plan()
    plant = plant_from_parameters(urdf, params)
    report = _track(plant, plan)
    assert report.max_line_deviation <= PUMA_BOUND, report.max_line_deviation
    assert report.max_line_deviation < 0.02e-3      # measured 3.3 um
    # Link 6 (the flange that would carry a payload) twice as heavy in the plant only: the
    # arm sags open loop, far beyond the bound.
    heavy = urdf.replace('<mass value="0.09"/>', '<mass value="0.18"/>')
    assert heavy.count('0.18') == 1
    heavy_report = _track(plant_from_parameters(heavy, params), plan)
    assert heavy_report.max_line_deviation > PUMA_BOUND, heavy_report.max_line_deviation


# -------------------------------------------------------------------------------- layers
def test_sim_imports_numpy_mujoco_core_and_the_standard_library_only():
    """The sim layer sits between core and ros: no rclpy, no ROS message, no ros/review."""
    allowed = {'numpy', 'mujoco'} | set(sys.stdlib_module_names)
    for path in sorted((REPO / 'primary_controller' / 'sim').glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = ['.' * node.level + (node.module or '')]
            else:
                continue
            for name in names:
                if name.startswith('..'):
                    assert name.split('.')[2] == 'core', (path.name, name)
                elif not name.startswith('.'):
                    assert name.split('.')[0] in allowed, (path.name, name)


def test_the_offline_demo_route_is_the_plan_simulated():
    """`sim_demo.offline` (the make bench rows): the paper plan on the node's plant."""
    from primary_controller.review.sim_demo import offline
    report, bound = offline('paper')
    direct = _track(build_plant(paper_urdf(), 'base_link', 'payload', PAPER_MOTORS),
                    _paper_plan())
    assert bound == PAPER_BOUND and report.missing_samples == 0
    assert report.max_line_deviation == pytest.approx(direct.max_line_deviation, rel=1e-6)
    assert report.max_line_deviation <= bound


def test_mujoco_warnings_go_to_the_callback_not_to_a_file(tmp_path, monkeypatch):
    """An unstable simulation warns through route_warnings; no MUJOCO_LOG.TXT is written."""
    import mujoco
    from primary_controller.sim.plant import route_warnings
    monkeypatch.chdir(tmp_path)
    plant = build_plant(paper_urdf(), 'base_link', 'payload', PAPER_MOTORS)
    got = []
    route_warnings(got.append)
    try:
        data = mujoco.MjData(plant.model)
        data.qfrc_applied[:] = 1e300
        mujoco.mj_step(plant.model, data)
    finally:
        route_warnings(None)
    assert any('QACC' in text for text in got), got
    assert not (tmp_path / 'MUJOCO_LOG.TXT').exists()
