# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
`~/model_parameters`: what the URDF cannot carry, so that a recording rebuilds the model.

The controller publishes it latched as std_msgs/String, YAML of one mapping: base_link, tip_link,
joint_names, motor_inertias (kg m^2, one per joint), gravity (m/s^2, base frame), rate_hz (Hz,
the samples' rate), locked_joint_positions ({joint: rad or m} of the joints off the chain;
mimic joints follow their leaders) and, when the tip link holds one, payload ({link, mass kg,
center_of_mass [x, y, z] m in that link's frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] kg m^2
about it}: `core.payload`; absent, or mass 0: none). Written here (`model_parameters_yaml`)
and read here (`read_model_parameters`) by the recorder (the samples' period), compare_run and
the plant (`ModelParameters.chain`: the same `core.urdf.load_chain` and
`core.payload.with_payload` as the controller's). No rclpy.
"""
import dataclasses
import math
from dataclasses import dataclass

import yaml

from ..core.errors import ModelError
from ..core.payload import checked_payload, with_payload
from ..core.urdf import load_chain

PAYLOAD_KEYS = ('link', 'mass', 'center_of_mass', 'inertia')


@dataclass(frozen=True)
class ModelParameters:
    """The mapping of ~/model_parameters, checked (see the module docstring)."""

    base_link: str
    tip_link: str
    joint_names: tuple = ()
    motor_inertias: tuple = ()
    gravity: tuple = (0.0, 0.0, 0.0)
    rate_hz: float = 1000.0
    locked_joint_positions: dict = dataclasses.field(default_factory=dict)
    payload: object = None      # core.payload.Payload, or None

    def chain(self, urdf_text):
        """Return the `ChainModel` the controller built from urdf_text and these parameters."""
        model = load_chain(urdf_text, self.base_link, self.tip_link,
                           list(self.motor_inertias) or None, list(self.gravity),
                           dict(self.locked_joint_positions) or None)
        if self.payload is None:
            return model
        if self.payload.link != self.tip_link:
            raise ModelError(f'held by link {self.payload.link!r}, but the chain ends at '
                             f'{self.tip_link!r}', 'payload')
        return with_payload(model, *self.payload[1:])

    def replace(self, **changes):
        """Return a copy with some fields changed (e.g. another tip_link for a plant)."""
        return dataclasses.replace(self, **changes)


def model_parameters_yaml(model, rate_hz):
    """Return the YAML text of ~/model_parameters for a `ChainModel` and its rate (Hz)."""
    mapping = {
        'base_link': model.base_link, 'tip_link': model.tip_link,
        'joint_names': list(model.joint_names),
        'motor_inertias': [float(v) for v in model.motor_inertias],
        'gravity': [float(v) for v in model.gravity], 'rate_hz': float(rate_hz),
        'locked_joint_positions': {j.name: float(j.value) for j in model.locked_joints
                                   if not j.mimic_of}}
    if model.payload is not None:
        mapping['payload'] = {'link': model.payload.link, 'mass': model.payload.mass,
                              'center_of_mass': list(model.payload.center_of_mass),
                              'inertia': list(model.payload.inertia)}
    return yaml.safe_dump(mapping, sort_keys=False)


def yaml_mapping(text):
    """Return the mapping of a YAML text (a latched String topic's), or raise ValueError."""
    try:
        mapping = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'not YAML ({exc})'.replace('\n', ' ')) from None
    if not isinstance(mapping, dict):
        raise ValueError(f'expected a mapping, got {type(mapping).__name__}')
    return mapping


def numbers(mapping, key, default, count=None):
    """Return mapping[key] (default when absent or null) as floats; ValueError naming it."""
    value = mapping.get(key, default)
    if value is None:
        value = default
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f'{key}={value!r}: expected a list of numbers')
    if count is not None and len(value) != count:
        raise ValueError(f'{key}={value!r}: expected {count} numbers')
    return tuple(float(v) for v in value)


def read_model_parameters(text):
    """Return the `ModelParameters` of the YAML text, or raise ValueError saying what is wrong."""
    mapping = yaml_mapping(text)
    for key in ('base_link', 'tip_link'):
        if not isinstance(mapping.get(key), str) or not mapping[key]:
            raise ValueError(f'{key}={mapping.get(key)!r}: expected a link name')
    rate = mapping.get('rate_hz', 1000.0)
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (
            math.isfinite(rate) and 0.0 < rate < 1e9):
        raise ValueError(f'rate_hz={rate!r}: expected a rate in Hz')
    locked = mapping.get('locked_joint_positions') or {}
    if not isinstance(locked, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in locked.values()):
        raise ValueError(f'locked_joint_positions={locked!r}: expected {{joint: number}}')
    names = mapping.get('joint_names') or []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ValueError(f'joint_names={names!r}: expected a list of joint names')
    return ModelParameters(
        mapping['base_link'], mapping['tip_link'], tuple(names),
        numbers(mapping, 'motor_inertias', []), numbers(mapping, 'gravity', [0.0] * 3, 3),
        float(rate), {str(k): float(v) for k, v in locked.items()},
        _payload(mapping.get('payload'), mapping['tip_link']))


def _payload(value, tip_link):
    """Return the checked `Payload` of the payload mapping (None: absent or mass 0)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ValueError(f'payload={value!r}: expected {{link, mass, center_of_mass, inertia}}')
    unknown = sorted(set(map(str, value)) - set(PAYLOAD_KEYS))
    if unknown:
        raise ValueError(f'payload.{unknown[0]}: unknown key (keys: {", ".join(PAYLOAD_KEYS)})')
    link = value.get('link', tip_link)
    if not isinstance(link, str) or not link:
        raise ValueError(f'payload.link={link!r}: expected a link name')
    return checked_payload(link, value.get('mass', 0.0),
                           value.get('center_of_mass', [0.0] * 3), value.get('inertia', [0.0] * 6))
