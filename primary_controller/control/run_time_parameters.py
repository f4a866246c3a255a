# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's parameters set at run time (`ros2 param set`): checked before they are taken.

rclpy calls `refusal` with the parameters of one set request before any is set; a non-empty reason
refuses them all, and `ros2 param set` prints it. use_sim_time=true is refused as at start-up (the
stream's deadlines and stamps are system time: a /clock would make every stamp a lie and the
diagnostics silent). A payload is checked as a whole (mass, centre of mass and inertia together, as
`core.payload.checked_payload` takes them) and takes effect at the next request. A stop_time is
checked against the effort limits at the held state (`stop.stop_time_refusal`, as at configure at
initial_positions). rclpy hands a double-array parameter set at run time (`ros2 param set`, `ros2
param load`, SetParametersAtomically) over as an `array.array('d')`, one from a params file at
start-up as a list: both are read as a list of floats here (`plain`).
"""
import array

from ..core.errors import ModelError
from ..core.payload import checked_payload

PAYLOAD = ('payload.mass', 'payload.center_of_mass', 'payload.inertia')
SIM_TIME_REFUSED = ('use_sim_time=true: not supported (the stream is timed by the system clock: '
                    'its deadlines and stamps are system time)')


def refusal(parameters, current, tip_link, stop_time_check=None):
    """
    Return why a set of parameters is refused ('' to accept them).

    parameters: the rclpy Parameters of one set request; current(name) -> the value now (the
    payload's other parameters); tip_link: the link that holds the payload;
    stop_time_check(s) -> why a stop_time is refused, '' (None: not checked, unconfigured).
    """
    given = {p.name: plain(p.value) for p in parameters}
    if given.get('use_sim_time'):
        return SIM_TIME_REFUSED
    if 'stop_time' in given and stop_time_check is not None:
        reason = stop_time_check(float(given['stop_time']))
        if reason:
            return reason
    if any(name in given for name in PAYLOAD):
        values = [given[name] if name in given else current(name) for name in PAYLOAD]
        try:
            checked_payload(tip_link, *(plain(v) for v in values))
        except ModelError as exc:
            return str(exc)
    return ''


def plain(value):
    """Return a parameter value with an array.array (rclpy's double arrays) as a list."""
    return value.tolist() if isinstance(value, array.array) else value


def payload_values(get):
    """Return (mass, center_of_mass, inertia) of the payload parameters, get(name) -> value."""
    return tuple(plain(get(name)) for name in PAYLOAD)
