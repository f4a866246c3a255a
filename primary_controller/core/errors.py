# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The errors of the core, each carrying what it is about (names and values in the message)."""


class ModelError(ValueError):
    """
    An invalid robot description or parameter; the message names the element and the value.

    `parameter`: the node parameter it is about (e.g. 'tip_link', 'locked_joint_positions.NAME'),
    or None; `element`: the part of the description (e.g. "link 'link2' <inertial> <mass>"), or
    None; `reason`: the message without them. str() is 'parameter: reason', 'element: reason' or
    the reason alone.
    """

    def __init__(self, reason, parameter=None, element=None):
        where = parameter or element
        super().__init__(f'{where}: {reason}' if where else reason)
        self.reason = reason
        self.parameter = parameter
        self.element = element


class Unreachable(ValueError):
    """The inverse geometric model has no solution for a target (`index`: which one)."""

    def __init__(self, message, index=0, residual=float('nan')):
        super().__init__(message)
        self.index = index
        self.residual = residual


class PlanRejected(ValueError):
    """A trajectory request that cannot be executed; str() is the specific reason."""


class Interrupted(PlanRejected):
    """Planning was asked to stop (the caller's `cancelled()` became true) before it ended."""


def stop_if(cancelled):
    """Raise Interrupted if cancelled (a callable, or None: never) says so."""
    if cancelled is not None and cancelled():
        raise Interrupted('planning interrupted')
