# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
A payload at run time: a rigid body held by the tip link, combined into the chain's last link.

Pure numpy + stdlib. The parameters payload.mass (kg), payload.center_of_mass (m, [x, y, z] in
the tip link's frame) and payload.inertia ([ixx, iyy, izz, ixy, ixz, iyz] kg m^2 about that
centre of mass, tip-link axes) make the paper's manipulated object (m_s, I_zs at O_s in eq.
(19)-(24)) a parameter. `checked_payload` validates them (one-line `ModelError`s naming
`payload.mass`, `payload.center_of_mass` or `payload.inertia` and the value); `with_payload`
returns a new frozen `ChainModel` whose last moving link carries it: the body is moved by the
model's tip offset into that link's frame (the tip link is that link or a fixed child of it,
whose inertial was folded there) and composed with the link's inertial by the parallel-axis
theorem (`inertial.Inertial.plus`). Every route (`dynamics`, `fast`) reads the model's link
inertials, and the fast kernels are built per model object (`fast.chain.cached`), so the new
model's kernels carry the payload. `payload_urdf` writes the same body as a URDF link fixed to
the tip link (the MuJoCo plant's route, and an independent check of `with_payload`).
"""
import dataclasses
import numbers
from typing import NamedTuple
import xml.etree.ElementTree as ET

import numpy as np

from .errors import ModelError
from .inertial import Inertial, INERTIA_KEYS, inertia_tensor
from .model import principal_moments
from .urdf_reader import parse_urdf

NO_PAYLOAD = (0.0, (0.0, 0.0, 0.0), (0.0,) * 6)              # mass, center_of_mass, inertia


class Payload(NamedTuple):
    """A body held by `link`: mass kg, center_of_mass (3,) m, inertia (6,) kg m^2 (see module)."""

    link: str
    mass: float
    center_of_mass: tuple
    inertia: tuple


def _real(value):
    """Return value as a float, or None when it is not a real number (bools are not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def _numbers(value, count, parameter, what):
    """Return count finite numbers (count,) of a sequence, or raise naming the parameter."""
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    floats = None if items is None else [_real(v) for v in items]
    if floats is None or None in floats or len(floats) != count:
        shown = items if items is not None else value
        raise ModelError(f'expected {count} numbers {what}, got {shown!r}', parameter)
    if not all(np.isfinite(floats)):
        raise ModelError(f'expected {count} finite numbers {what}, got {floats}', parameter)
    return tuple(floats)


def _check_inertia(inertia):
    """Raise ModelError unless inertia (6,) is a physical body's: PSD, triangle inequality."""
    moments, tolerance = principal_moments(inertia_tensor(inertia))
    if moments[0] < -tolerance:
        raise ModelError(f'{list(inertia)} ([ixx, iyy, izz, ixy, ixz, iyz] kg m^2) is not '
                         f'positive semi-definite: principal moments {moments.tolist()}',
                         'payload.inertia')
    if moments[2] > moments[0] + moments[1] + tolerance:
        raise ModelError(f'{list(inertia)} ([ixx, iyy, izz, ixy, ixz, iyz] kg m^2) is not a '
                         f'physical body: principal moments {moments.tolist()} violate the '
                         'triangle inequality I_max <= I_a + I_b', 'payload.inertia')


def checked_payload(link, mass, center_of_mass=NO_PAYLOAD[1], inertia=NO_PAYLOAD[2]):
    """
    Return the `Payload` held by link, checked; None for no body (mass 0 and inertia 0).

    mass kg (finite, >= 0), center_of_mass (3,) m in link's frame, inertia (6,) kg m^2 about
    it (INERTIA_KEYS order, positive semi-definite, triangle inequality). A payload of mass 0
    with inertia is refused: no body has rotational inertia without mass.
    """
    value = _real(mass)
    if value is None or not np.isfinite(value) or value < 0.0:
        raise ModelError(f'expected a finite number >= 0 (kg), got {mass!r}', 'payload.mass')
    com = _numbers(center_of_mass, 3, 'payload.center_of_mass',
                   "[x, y, z] (m, in the tip link's frame)")
    six = _numbers(inertia, 6, 'payload.inertia', '[ixx, iyy, izz, ixy, ixz, iyz] (kg m^2)')
    _check_inertia(six)
    if value == 0.0:
        if any(six):
            raise ModelError(f'{list(six)} with payload.mass = 0: a body without mass has no '
                             'inertia (set payload.mass, or the inertia to zeros)',
                             'payload.inertia')
        return None
    return Payload(str(link), value, com, six)


def payload_in_link(model, payload):
    """Return the payload as an `Inertial` in the last moving link's frame (tip offset), m kg."""
    body = Inertial(payload.mass, payload.center_of_mass, inertia_tensor(payload.inertia))
    return body.moved(model.tip_offset)


def with_payload(model, mass, center_of_mass=NO_PAYLOAD[1], inertia=NO_PAYLOAD[2]):
    """
    Return a new `ChainModel` whose tip link also holds a rigid body (model itself for none).

    mass kg, center_of_mass (3,) m in the tip link's frame, inertia (6,) kg m^2 about it
    (`checked_payload`): mass sum, combined centre of mass and parallel-axis inertia in the
    last link. Raises ModelError for a bad value, or when model already carries a payload
    (add it to the model without one: payloads are not stacked).
    """
    if model.payload is not None:
        raise ModelError(f'the model already carries a payload ({model.payload.mass:.6g} kg on '
                         f'{model.payload.link!r}): give with_payload the model without one')
    payload = checked_payload(model.tip_link, mass, center_of_mass, inertia)
    if payload is None:
        return model
    link = Inertial(model.masses[-1], model.coms[-1], model.inertias[-1])
    link = link.plus(payload_in_link(model, payload))
    masses, coms, inertias = (np.array(v) for v in (model.masses, model.coms, model.inertias))
    masses[-1], coms[-1], inertias[-1] = link.mass, link.com, link.inertia
    return dataclasses.replace(model, masses=masses, coms=coms, inertias=inertias,
                               payload=payload)


def payload_urdf(urdf_text, payload):
    """
    Return the URDF text with the payload as a link fixed to payload.link (None: unchanged).

    The link is '<link>_payload' (suffixed until its name and its joint's are free), its
    <inertial> at center_of_mass with the tip link's axes: what `urdf.load_chain` folds into
    the last moving link, and what the MuJoCo plant simulates.
    """
    if payload is None:
        return urdf_text
    _, links, joints = parse_urdf(urdf_text)
    if payload.link not in links:
        raise ModelError(f'link {payload.link!r} is not in the URDF', 'payload')
    taken = set(links) | {j.get('name') for j in joints}
    name, k = f'{payload.link}_payload', 1
    while name in taken or f'{name}_joint' in taken:
        name, k = f'{payload.link}_payload_{k}', k + 1
    root = ET.fromstring(urdf_text)
    inertial = ET.SubElement(ET.SubElement(root, 'link', name=name), 'inertial')
    ET.SubElement(inertial, 'origin', xyz=' '.join(repr(v) for v in payload.center_of_mass),
                  rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=repr(payload.mass))
    inertia = dict(zip(INERTIA_KEYS, (repr(v) for v in payload.inertia)))
    ET.SubElement(inertial, 'inertia', inertia)
    joint = ET.SubElement(root, 'joint', name=f'{name}_joint', type='fixed')
    ET.SubElement(joint, 'parent', link=payload.link)
    ET.SubElement(joint, 'child', link=name)
    return ET.tostring(root, encoding='unicode') + '\n'
