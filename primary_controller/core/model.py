# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The frozen description of a serial chain that every algorithm reads (model/data split).

Pure numpy. Build one from URDF with `urdf.load_chain` (or with the dataclass itself); it is
immutable afterwards, and all algorithms are pure functions of (model, state). What is derived
from it (compiled kernels) is kept apart, in `fast.chain.cached`.
"""
import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .errors import ModelError


class LockedJoint(NamedTuple):
    """A joint off the chain held at `value` (rad or m); `mimic_of`: its leader, or ''."""

    name: str
    value: float
    mimic_of: str = ''


class FoldedBody(NamedTuple):
    """Links off the chain (`links`, `mass` kg in all) folded rigidly into chain link `link`."""

    link: str
    mass: float
    links: tuple


def _frozen(a, shape=None):
    a = np.array(a, dtype=float)
    if shape is not None:
        a = a.reshape(shape)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ChainModel:
    """
    A serial chain of n moving links after fixed joints were folded into their parents.

    Per joint i (0-based; link i is its child): `joint_origins[i]` (4, 4) places joint i in link
    i-1 (the base for i = 0), `axes[i]` the unit axis u_i in the joint frame, `sigma[i]` 0 for a
    rotation joint and 1 for a translation joint (eq. (6)). Per link: `masses` (kg), `coms` (m, in
    the link frame) and `inertias` (kg m^2, about the centre of mass, link-frame axes), payload and
    fixed children included. `motor_inertias` (kg m^2) add to A_ii (rotor model of eq. (20), (22)).
    `gravity` (m/s^2, base frame). Limits: `lower`, `upper` (rad or m), `velocity`, `effort`
    (+inf where absent). `payload`: the `payload.Payload` combined into the last link's
    inertial at run time (`payload.with_payload`), None for the URDF's bodies alone.
    """

    name: str
    base_link: str
    tip_link: str
    joint_names: tuple
    link_names: tuple
    joint_origins: np.ndarray
    axes: np.ndarray
    sigma: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    tip_offset: np.ndarray
    motor_inertias: np.ndarray
    gravity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    description: str = ''
    notes: tuple = ()       # remarks on the description that are not errors
    locked_joints: tuple = ()   # LockedJoint of every joint off the chain that moves with it
    folded_bodies: tuple = ()   # FoldedBody per chain link that carries links off the chain
    payload: object = None      # payload.Payload held by the tip link, or None
    ancestor_mask: np.ndarray = field(init=False, repr=False)
    strict_ancestor_mask: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        n = len(self.joint_names)
        for key, shape in (('joint_origins', (n, 4, 4)), ('axes', (n, 3)), ('sigma', (n,)),
                           ('masses', (n,)), ('coms', (n, 3)), ('inertias', (n, 3, 3)),
                           ('tip_offset', (4, 4)), ('motor_inertias', (n,)), ('gravity', (3,)),
                           ('lower', (n,)), ('upper', (n,)), ('velocity', (n,)),
                           ('effort', (n,))):
            value = np.asarray(getattr(self, key), dtype=float)
            if value.shape != shape:
                raise ModelError(f'{key}: expected shape {shape}, got {value.shape}')
            object.__setattr__(self, key, _frozen(value))
        if n == 0:
            raise ModelError('chain: no moving joint between base and tip')
        # ancestor_mask[l, j] = 1 when joint j moves link l (j <= l in a serial chain).
        object.__setattr__(self, 'ancestor_mask', _frozen(np.tril(np.ones((n, n)))))
        object.__setattr__(self, 'strict_ancestor_mask', _frozen(np.tril(np.ones((n, n)), -1)))
        self._validate()

    @property
    def n(self):
        """Return the number of joints n."""
        return len(self.joint_names)

    @property
    def task_dim(self):
        """Return the task dimension: 6 (pose) for chains with 6+ joints, else 3 (position)."""
        return 6 if self.n >= 6 else 3

    @property
    def n_pairs(self):
        """Return n(n-1)/2, the length of P, eq. (10)."""
        return self.n * (self.n - 1) // 2

    def _validate(self):
        for i, name in enumerate(self.joint_names):
            norm = np.linalg.norm(self.axes[i])
            if not abs(norm - 1.0) < 1e-9:
                raise ModelError(f'joint {name!r}: axis must be a unit vector, got {self.axes[i]}')
            if self.sigma[i] not in (0.0, 1.0):
                raise ModelError(f'joint {name!r}: sigma must be 0 or 1, got {self.sigma[i]}')
            if self.lower[i] > self.upper[i]:
                raise ModelError(f'joint {name!r}: limit lower={self.lower[i]} > '
                                 f'upper={self.upper[i]}')
            for key in ('velocity', 'effort'):
                if not getattr(self, key)[i] > 0.0:
                    raise ModelError(f'joint {name!r}: limit {key} must be > 0, '
                                     f'got {getattr(self, key)[i]}')
        for i, name in enumerate(self.link_names):
            if not np.isfinite(self.masses[i]) or self.masses[i] < 0.0:
                raise ModelError(f'link {name!r}: mass must be >= 0, got {self.masses[i]}')
            check_inertia(f'link {name!r}', self.inertias[i])
        for i, name in enumerate(self.joint_names):
            if not np.isfinite(self.motor_inertias[i]) or self.motor_inertias[i] < 0.0:
                raise ModelError(f'motor_inertias[{i}] (joint {name!r}): must be >= 0, '
                                 f'got {self.motor_inertias[i]}', 'motor_inertias')
        if not np.all(np.isfinite(self.gravity)):
            raise ModelError(f'must be finite, got {self.gravity.tolist()}', 'gravity')
        for key in ('joint_origins', 'axes', 'coms', 'tip_offset'):
            if not np.all(np.isfinite(getattr(self, key))):
                raise ModelError(f'{key}: non-finite value')

    def with_extras(self, motor_inertias=None, gravity=None):
        """Return a copy with other motor inertias (n,) and/or gravity (3,)."""
        kwargs = {}
        if motor_inertias is not None:
            motor_inertias = np.asarray(motor_inertias, dtype=float)
            if motor_inertias.shape != (self.n,):
                raise ModelError(f'expected {self.n} values (one per joint '
                                 f'{list(self.joint_names)}), got {motor_inertias.size}: '
                                 f'{motor_inertias.tolist()}', 'motor_inertias')
            kwargs['motor_inertias'] = motor_inertias
        if gravity is not None:
            gravity = np.asarray(gravity, dtype=float)
            if gravity.shape != (3,):
                raise ModelError(f'expected 3 values (m/s^2), got {gravity.size}: '
                                 f'{gravity.tolist()}', 'gravity')
            kwargs['gravity'] = gravity
        return dataclasses.replace(self, **kwargs)


# Principal moments may be negative by this much (rounding of printed data, e.g. a rod whose
# products of inertia were written with 6 digits): relative to the largest, plus kg m^2.
INERTIA_RELATIVE_TOLERANCE = 1e-6
INERTIA_ABSOLUTE_TOLERANCE = 1e-12


def principal_moments(inertia):
    """
    Return (principal moments (3,) ascending, tolerance) of a symmetric inertia (3, 3) kg m^2.

    tolerance (kg m^2): how far the moments may miss a bound (>= 0, triangle inequality) by
    rounding, INERTIA_RELATIVE_TOLERANCE of the largest plus INERTIA_ABSOLUTE_TOLERANCE.
    """
    moments = np.linalg.eigvalsh(inertia)
    return moments, (INERTIA_RELATIVE_TOLERANCE * float(np.max(np.abs(moments)))
                     + INERTIA_ABSOLUTE_TOLERANCE)


def check_inertia(where, inertia):
    """
    Raise ModelError unless inertia (3, 3) is symmetric positive semi-definite (tolerance).

    Return notes (a list of strings) on other non-physical features.
    """
    inertia = np.asarray(inertia, dtype=float)
    if not np.all(np.isfinite(inertia)):
        raise ModelError(f'inertia has non-finite values {inertia.tolist()}', element=where)
    if not np.allclose(inertia, inertia.T, atol=1e-12):
        raise ModelError(f'inertia is not symmetric: {inertia.tolist()}', element=where)
    eig, tolerance = principal_moments(inertia)
    if eig[0] < -tolerance:
        raise ModelError(f'inertia {inertia.tolist()} is not positive semi-definite, principal '
                         f'moments {eig.tolist()}', element=where)
    # Triangle inequality of principal moments: a physical body satisfies I_a <= I_b + I_c.
    # Published data sometimes violates it (PUMA 560 link 3): a note, not an error, since the
    # dynamics stay well defined (A stays positive definite).
    if eig[2] > eig[0] + eig[1] + tolerance:
        return [f'{where}: inertia {inertia.tolist()} has principal moments {eig.tolist()} '
                'that violate the triangle inequality I_max <= I_a + I_b of a physical body']
    return []
