# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The Lagrangian dynamic model A(q) q'' + B(q) P + C(q) R + G(q) = Q, eq. (7)-(13).

Pure numpy, vectorised over samples: q, dq, ddq have shape (N, n). A(q) is identified from the
kinetic energy of links, payload (folded into its link) and motors; its derivatives dA/dq_k are
analytic (derivatives of the Jacobian columns), so B (eq. (9)) and C (eq. (11)) are exact.
Units: rad, rad/s, rad/s^2 (m, m/s, m/s^2 for translation joints); torques N m (forces N).
This is the paper's route, the reference; the planner runs `fast.dynamics` (same numbers).
"""
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .kinematics import (angular_jacobian_columns, joint_axes_and_origins, link_frames,
                         point_jacobian_columns)


@dataclass(frozen=True)
class LinkState:
    """Base-frame kinematic quantities of every link at N samples (all arrays, no methods)."""

    z: np.ndarray        # (N, n, 3) joint axes u_i
    o: np.ndarray        # (N, n, 3) link origins O_i
    c: np.ndarray        # (N, n, 3) centres of mass C_i
    Jv: np.ndarray       # (N, n, n, 3) [link l, joint j] column of the linear Jacobian of C_l
    Jw: np.ndarray       # (N, n, n, 3) [link l, joint j] column of the angular Jacobian
    Ic: np.ndarray       # (N, n, 3, 3) link inertia about C_l in base-frame axes


def link_state(model, q):
    """Return the `LinkState` of the chain at q (N, n), from eq. (1)-(6)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    frames = link_frames(model, q)
    R = frames[..., :3, :3]
    z, o = joint_axes_and_origins(model, frames)
    c = o + np.einsum('nlab,lb->nla', R, model.coms)
    Jv = point_jacobian_columns(model, z, o, c, np.arange(model.n))
    Jw = angular_jacobian_columns(model, z)
    Ic = R @ model.inertias @ np.swapaxes(R, -1, -2)
    return LinkState(z, o, c, Jv, Jw, Ic)


def inertia_matrix(model, q, state=None):
    """
    Return the inertia matrix A(q), eq. (7), identified from the kinetic energy: (N, n, n).

    A = sum_l m_l Jv_l^T Jv_l + Jw_l^T Ic_l Jw_l + diag(I_m) (the motor rotors, eq. (20), (22)).
    """
    s = link_state(model, q) if state is None else state
    A = np.einsum('l,nlia,nlja->nij', model.masses, s.Jv, s.Jv)
    IJw = np.einsum('nlab,nljb->nlja', s.Ic, s.Jw)
    A += np.einsum('nlia,nlja->nij', s.Jw, IJw)
    A += np.diag(model.motor_inertias)
    return A


def check_inertia_matrix(model, q, parameter='initial_positions'):
    """
    Raise ModelError unless A(q) of eq. (7), motor inertias included, is definite at q (n,).

    The message names the joint whose row is singular (a joint that moves no inertia).
    """
    A = inertia_matrix(model, np.asarray(q, dtype=float)[None])[0]
    eig, vectors = np.linalg.eigh(A)
    if eig[0] > 1e-12 * max(float(eig[-1]), 1e-300):
        return
    weight = np.abs(vectors[:, 0])
    joints = [model.joint_names[j] for j in np.argsort(-weight) if weight[j] > 0.5 * weight.max()]
    raise ModelError(
        f'the inertia matrix A(q) is singular there (smallest eigenvalue {eig[0]:.3g} of '
        f'{eig[-1]:.3g} kg m^2): the row of joint {joints[0]!r}'
        + (f' (with {", ".join(map(repr, joints[1:]))})' if len(joints) > 1 else '')
        + ' has no inertia: the bodies it moves have no mass or inertia about its axis; give '
        'them <inertial> data or set a motor inertia for it (motor_inertias)', parameter)


def inertia_matrix_derivatives(model, q, state=None):
    """
    Return dA/dq, shape (N, n, n, n) with [:, k, i, j] = d A_ij / d q_k (analytic, exact).

    With sb = 1 - sigma, a point x fixed to a link moved by joint k moves, per unit dq_k, by
    sb_k u_k x (x - O_k) + sigma_k u_k; a joint axis u_j (k < j) turns by sb_k u_k x u_j.
    """
    s = link_state(model, q) if state is None else state
    n = model.n
    sb = 1.0 - model.sigma
    mask = model.ancestor_mask
    strict = model.strict_ancestor_mask
    # du[j, k] = d u_j / d q_k, nonzero for k < j.
    du = sb[None, :, None] * np.cross(s.z[:, None, :, :], s.z[:, :, None, :])
    du = du * strict[:, :, None]                                            # (N, j, k, 3)
    # dO[j, k] = d O_j / d q_k (O_j fixed to link j-1 for a rotation joint), k < j.
    dO = point_jacobian_columns(model, s.z, s.o, s.o, np.arange(n)) * strict[:, :, None]
    # dC[l, k] = d C_l / d q_k for k <= l: the linear Jacobian itself.
    dC = s.Jv
    # d Jv[l, j] / d q_k = sb_j (du_jk x (C_l - O_j) + u_j x (dC_lk - dO_jk)) + sigma_j du_jk.
    lever = s.c[:, :, None, :] - s.o[:, None, :, :]                         # (N, l, j, 3)
    term1 = np.cross(du[:, None, :, :, :], lever[:, :, :, None, :])         # (N, l, j, k, 3)
    term2 = np.cross(s.z[:, None, :, None, :],
                     dC[:, :, None, :, :] - dO[:, None, :, :, :])
    dJv = sb[None, None, :, None, None] * (term1 + term2)
    dJv = dJv + model.sigma[None, None, :, None, None] * du[:, None]
    dJv = dJv * mask[None, :, :, None, None]
    dJw = (sb[:, None, None] * du)[:, None] * mask[None, :, :, None, None]  # (N, l, j, k, 3)
    # X[k, i, j] = sum_l m_l dJv[l,i,k].Jv[l,j] + dJw[l,i,k].(Ic Jw)[l,j]; dA = X + X^T + dI term.
    IJw = np.einsum('nlab,nljb->nlja', s.Ic, s.Jw)
    X = np.einsum('l,nlika,nlja->nkij', model.masses, dJv, s.Jv)
    X += np.einsum('nlika,nlja->nkij', dJw, IJw)
    dA = X + np.swapaxes(X, -1, -2)
    # d Ic_l / d q_k = [w_k]x Ic_l - Ic_l [w_k]x with w_k = sb_k u_k, for k <= l:
    # Jw_i . (w_k x Ic Jw_j) - Jw_i . Ic (w_k x Jw_j).
    wk = sb[None, :, None] * s.z                                           # (N, k, 3)
    cross_wI = np.cross(wk[:, None, :, None, :], IJw[:, :, None, :, :])    # (N, l, k, j, 3)
    cross_wJ = np.cross(wk[:, None, :, None, :], s.Jw[:, :, None, :, :])   # (N, l, k, j, 3)
    I_cross = np.einsum('nlab,nlkjb->nlkja', s.Ic, cross_wJ)
    dI = np.einsum('nlia,nlkja->nlkij', s.Jw, cross_wI - I_cross)
    dA += np.einsum('nlkij,lk->nkij', dI, mask)
    return dA


def pair_indices(n):
    """Return the index arrays (j, k), j < k, in the order of P, eq. (10)."""
    return np.triu_indices(n, 1)


def coriolis_matrix_B(dA):
    """Return B (N, n, n(n-1)/2), B_i,jk = dA_ij/dq_k + dA_ik/dq_j - dA_jk/dq_i, eq. (9)."""
    n = dA.shape[-1]
    j, k = pair_indices(n)
    d = np.swapaxes(dA, 1, 2)                  # d[:, i, k, j] = dA_ij / dq_k
    return d[:, :, k, j] + d[:, :, j, k] - dA[:, :, j, k]


def centrifugal_matrix_C(dA):
    """Return C (N, n, n), C_ij = dA_ij/dq_j - 1/2 dA_jj/dq_i, eq. (11)."""
    n = dA.shape[-1]
    idx = np.arange(n)
    dA_ij_j = dA[:, idx[None, :], idx[:, None], idx[None, :]]   # [n, i, j] = dA_ij / dq_j
    dA_jj_i = dA[:, idx[:, None], idx[None, :], idx[None, :]]   # [n, i, j] = dA_jj / dq_i
    return dA_ij_j - 0.5 * dA_jj_i


def velocity_products_P(dq):
    """Return P = [dq_1 dq_2, dq_1 dq_3, ..., dq_(n-1) dq_n], eq. (10): (N, n(n-1)/2)."""
    dq = np.atleast_2d(dq)
    j, k = pair_indices(dq.shape[1])
    return dq[:, j] * dq[:, k]


def velocity_squares_R(dq):
    """Return R = [dq_1^2, ..., dq_n^2], eq. (12): (N, n)."""
    return np.atleast_2d(dq) ** 2


def gravity_vector_G(model, q, state=None):
    """Return G = dV/dq, eq. (13), V = -sum_l m_l g . C_l: G = -sum_l m_l Jv_l^T g, (N, n)."""
    s = link_state(model, q) if state is None else state
    return -np.einsum('l,nlja,a->nj', model.masses, s.Jv, model.gravity)


@dataclass(frozen=True)
class TorqueTerms:
    """Q and its parts at N samples, (N, n) each: Q = inertial + coriolis + centrifugal + G."""

    Q: np.ndarray            # generalized forces (actuator torques / forces), eq. (7)
    inertial: np.ndarray     # A(q) q''
    coriolis: np.ndarray     # B(q) P
    centrifugal: np.ndarray  # C(q) R
    gravity: np.ndarray      # G(q)


def generalized_forces(model, q, dq, ddq):
    """
    Return the `TorqueTerms` of Q = A q'' + B P + C R + G, eq. (7)-(8), from the matrices.

    The paper's route: A (eq. (7)), the exact dA/dq, B (eq. (9)), P (eq. (10)), C (eq. (11)),
    R (eq. (12)) and G (eq. (13)); q, dq, ddq (N, n). `fast.dynamics.generalized_forces` gives
    the same numbers without forming the matrices, and is what the planner runs.
    """
    q, dq, ddq = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (q, dq, ddq))
    s = link_state(model, q)
    dA = inertia_matrix_derivatives(model, q, s)
    inertial = np.einsum('nij,nj->ni', inertia_matrix(model, q, s), ddq)
    coriolis = np.einsum('nip,np->ni', coriolis_matrix_B(dA), velocity_products_P(dq))
    centrifugal = np.einsum('nij,nj->ni', centrifugal_matrix_C(dA), velocity_squares_R(dq))
    gravity = gravity_vector_G(model, q, s)
    return TorqueTerms(inertial + coriolis + centrifugal + gravity, inertial, coriolis,
                       centrifugal, gravity)


def kinetic_energy(model, q, dq):
    """Return the total kinetic energy E_C = 1/2 dq^T A(q) dq, eq. (16): (N,) J."""
    dq = np.atleast_2d(dq)
    return 0.5 * np.einsum('ni,nij,nj->n', dq, inertia_matrix(model, q), dq)


def potential_energy(model, q):
    """Return the potential energy V(q) = -sum_l m_l g . C_l of eq. (13): (N,) J."""
    s = link_state(model, q)
    return -np.einsum('l,nla,a->n', model.masses, s.c, model.gravity)
