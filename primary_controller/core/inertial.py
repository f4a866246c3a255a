# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A rigid body's mass properties in a frame: moved to another frame, and composed.

Pure numpy. `Inertial` is the mass m (kg), the centre of mass c (3,) m and the inertia I (3, 3)
kg m^2 about c, in some frame. Where T = (R, p) places that frame the body is (m, R c + p,
R I R^T) (`moved`); two bodies in one frame compose by the parallel-axis theorem (`plus`):
m = m_1 + m_2, c = (m_1 c_1 + m_2 c_2) / m, I = sum_i I_i + m_i (|d_i|^2 1 - d_i d_i^T) with
d_i = c_i - c. `inertia_tensor` makes I of its six values (`INERTIA_KEYS` order, the payload
parameter's). A URDF <inertial> is read as one (`urdf_reader.link_inertial`), and the bodies
that move with a chain link fold into it this way (`urdf_reduction`).
"""
from dataclasses import dataclass, field

import numpy as np

INERTIA_KEYS = ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')   # the order inertia_tensor reads


def inertia_tensor(inertia):
    """Return the symmetric tensor (3, 3) kg m^2 of [ixx, iyy, izz, ixy, ixz, iyz] (6,)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True, eq=False)
class Inertial:
    """A rigid body in some frame: mass kg, com (3,) m, inertia (3, 3) kg m^2 about the com."""

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        object.__setattr__(self, 'mass', float(self.mass))
        object.__setattr__(self, 'com', np.asarray(self.com, dtype=float))
        object.__setattr__(self, 'inertia', np.asarray(self.inertia, dtype=float))

    def moved(self, T):
        """Return this body expressed in the frame where T (4, 4) places its frame."""
        R = T[:3, :3]
        return Inertial(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)

    def plus(self, other):
        """Return the composite of two bodies in one frame (parallel-axis theorem)."""
        m = self.mass + other.mass
        if m == 0.0:
            # Massless bodies can still carry rotational inertia (PUMA 560 link 1: m = 0,
            # I_yy = 0.35): no centre of mass, no parallel-axis term, the tensors add.
            return Inertial(0.0, (0.0, 0.0, 0.0), self.inertia + other.inertia)
        c = (self.mass * self.com + other.mass * other.com) / m
        inertia = np.zeros((3, 3))
        for body in (self, other):
            d = body.com - c
            inertia += body.inertia + body.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return Inertial(m, c, inertia)
