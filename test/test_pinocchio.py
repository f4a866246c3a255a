# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Our Lagrangian engine against Pinocchio on URDF chains built in `chains.py`.

Pinocchio's `rnea` is the recursive Newton-Euler algorithm: agreement of Q = A q'' + B P + C R + G
(Lagrange, eq. (7)-(13)) with rnea on random states is the proof that Lagrange equals
Newton-Euler here. `crba` (composite rigid body algorithm) is an independent A(q).
Tolerance: |ours - pin| <= 1e-9 max(1, |pin|). Motor inertias are kept zero in the Pinocchio
models (they are not URDF data) except in the test that adds I_m q'' to rnea explicitly.
"""
import numpy as np
import pinocchio as pin
import pytest

from chains import pin_chains, random_states
from primary_controller.core import dynamics as dyn
from primary_controller.core.fast import dynamics as fast_dyn
from primary_controller.core import kinematics as kin

CHAINS = {chain.name: chain for chain in pin_chains()}
REL = 1e-9


def _pin(chain):
    model = pin.buildModelFromXML(chain.urdf)
    model.gravity.linear = np.array(chain.gravity, dtype=float)
    return model, model.createData()


def _close(ours, ref):
    ours, ref = np.asarray(ours), np.asarray(ref)
    bound = REL * np.maximum(1.0, np.abs(ref))
    assert np.all(np.abs(ours - ref) <= bound), np.max(np.abs(ours - ref) / bound)


def test_the_chains_cover_the_required_cases():
    """
    The chains cover the required cases, with Pinocchio's joint count.

    Prismatic joint, gravity on a tilted base, 6R with rpy origins and products of inertia, and
    fixed joints folded (on the path and off it).
    """
    models = {name: chain.model() for name, chain in CHAINS.items()}
    assert 1.0 in models['prismatic'].sigma
    assert np.any(CHAINS['gravity'].gravity) and 'type="fixed"' in CHAINS['gravity'].urdf
    six = models['six_r']
    assert six.n == 6 and np.all(six.sigma == 0.0)
    assert np.max(np.abs(six.inertias - np.diagonal(six.inertias, axis1=1, axis2=2)[
        ..., None] * np.eye(3))) > 1e-4
    assert 'sensor_cap' in CHAINS['folded'].urdf and models['folded'].n == 3
    for name, chain in CHAINS.items():
        pm, _ = _pin(chain)
        assert 'continuous' not in chain.urdf
        assert pm.nq == pm.nv == models[name].n, name
        assert list(pm.names)[1:] == list(models[name].joint_names), name


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_generalized_forces_equal_rnea(name):
    """Q (Lagrange) = pin.rnea (Newton-Euler) on random states, gravity included."""
    chain = CHAINS[name]
    model = chain.model()
    pm, pd = _pin(chain)
    q, dq, ddq = random_states(model, 25, seed=31)
    Q = fast_dyn.generalized_forces(model, q, dq, ddq).Q
    ref = np.array([pin.rnea(pm, pd, q[k], dq[k], ddq[k]) for k in range(len(q))])
    _close(Q, ref)
    assert np.max(np.abs(ref)) > 1.0


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_velocity_and_gravity_terms_equal_rnea(name):
    """B P + C R + G = rnea(q, q', 0) and G = rnea(q, 0, 0), separately."""
    chain = CHAINS[name]
    model = chain.model()
    pm, pd = _pin(chain)
    q, dq, _ = random_states(model, 15, seed=32)
    zero = np.zeros_like(q)
    terms = fast_dyn.generalized_forces(model, q, dq, zero)
    h = np.array([pin.rnea(pm, pd, q[k], dq[k], zero[k]) for k in range(len(q))])
    g = np.array([pin.rnea(pm, pd, q[k], zero[k], zero[k]) for k in range(len(q))])
    _close(terms.coriolis + terms.centrifugal + terms.gravity, h)
    _close(terms.gravity, g)


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_inertia_matrix_equals_crba(name):
    """A(q) = pin.crba(q) (symmetrised from its upper triangle)."""
    chain = CHAINS[name]
    model = chain.model()
    pm, pd = _pin(chain)
    q, _, _ = random_states(model, 25, seed=33)
    A = dyn.inertia_matrix(model, q)
    for k in range(len(q)):
        M = np.array(pin.crba(pm, pd, q[k]))
        M = np.triu(M) + np.triu(M, 1).T
        _close(A[k], M)


def test_motor_inertias_add_Im_ddq_to_rnea():
    """With rotor inertias I_m: Q = rnea + I_m q'' (added explicitly, not pin's armature)."""
    chain = CHAINS['six_r']
    I_m = np.array([0.05, 0.04, 0.03, 0.02, 0.01, 0.005])
    model = chain.model(motor_inertias=I_m)
    pm, pd = _pin(chain)
    q, dq, ddq = random_states(model, 10, seed=34)
    Q = fast_dyn.generalized_forces(model, q, dq, ddq).Q
    ref = np.array([pin.rnea(pm, pd, q[k], dq[k], ddq[k]) for k in range(len(q))])
    _close(Q, ref + I_m * ddq)
    assert np.max(np.abs(I_m * ddq)) > 1e-3        # the rotor term is visible at 1e-9


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_frames_and_jacobian_equal_pinocchio(name):
    """
    0T_i (eq. (3)) = oMi of each joint.

    The tip frame and its geometric Jacobian (base-frame axes, tip origin) = Pinocchio's frame
    placement and LOCAL_WORLD_ALIGNED frame Jacobian.
    """
    chain = CHAINS[name]
    model = chain.model()
    pm, pd = _pin(chain)
    fid = pm.getFrameId(chain.tip_link)
    q, _, _ = random_states(model, 10, seed=35)
    frames = kin.link_frames(model, q)
    tips = kin.tip_frame(model, q)
    J = kin.geometric_jacobian(model, q)
    for k in range(len(q)):
        pin.forwardKinematics(pm, pd, q[k])
        pin.updateFramePlacements(pm, pd)
        for i in range(model.n):
            np.testing.assert_allclose(frames[k, i], pd.oMi[i + 1].homogeneous, atol=1e-12)
        np.testing.assert_allclose(tips[k], pd.oMf[fid].homogeneous, atol=1e-12)
        Jp = pin.computeFrameJacobian(pm, pd, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[k], Jp, atol=1e-12)


@pytest.mark.parametrize('name', sorted(CHAINS))
def test_energies_equal_pinocchio(name):
    """E_C = 1/2 q'^T A q' and differences of V equal Pinocchio's kinetic / potential energy."""
    chain = CHAINS[name]
    model = chain.model()
    pm, pd = _pin(chain)
    q, dq, _ = random_states(model, 10, seed=36)
    E = dyn.kinetic_energy(model, q, dq)
    V = dyn.potential_energy(model, q)
    E_ref = np.array([pin.computeKineticEnergy(pm, pd, q[k], dq[k]) for k in range(len(q))])
    V_ref = np.array([pin.computePotentialEnergy(pm, pd, q[k]) for k in range(len(q))])
    _close(E, E_ref)
    # Bodies fixed to the base add a constant: compare V up to it.
    _close(V - V[0], V_ref - V_ref[0])


def test_puma560_published_data_matches_pinocchio():
    """
    The shipped PUMA 560: Q and A agree with rnea and crba on random states.

    Armstrong et al. data, gravity, DH frames through fixed joints, a massless link 1 that still
    has I_yy = 0.35 and a link 3 tensor outside the triangle inequality.
    """
    from conftest import REPO
    from primary_controller.core.urdf import load_chain
    urdf = (REPO / 'config' / 'puma560.urdf').read_text()
    ours = load_chain(urdf, 'base_link', 'link6', None, (0.0, 0.0, -9.81))
    pm = pin.buildModelFromXML(urdf)
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    pd = pm.createData()
    rng = np.random.default_rng(560)
    q, dq, ddq = rng.uniform(-2.0, 2.0, size=(3, 20, 6))
    Q = fast_dyn.generalized_forces(ours, q, dq, ddq).Q
    A = dyn.inertia_matrix(ours, q)
    for k in range(20):
        _close(Q[k], pin.rnea(pm, pd, q[k], dq[k], ddq[k]))
        M = pin.crba(pm, pd, q[k])
        _close(A[k], np.triu(M) + np.triu(M, 1).T)
    assert ours.masses[0] == 0.0 and ours.inertias[0][2, 2] == pytest.approx(0.35)  # about u_1
