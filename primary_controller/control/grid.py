# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The sample grid of the stream: stamps anchor + round(k period), ns (one rule for every side).

The stream scheduler publishes on it (`stream.StreamScheduler`) and the controller's stop picks
its cut on it (`stop.cut_point`); the stream checks a cut stamp against the same rule, so both
must compute it alike.
"""
import numpy as np


def tick_ns(anchor_ns, k, period_ns):
    """Return the stamp of sample k of the grid anchored at anchor_ns, ns (period_ns float)."""
    return anchor_ns + int(round(k * period_ns))


def first_at_or_after(anchor_ns, period_ns, t_ns, k=0):
    """Return the first sample index >= k of the grid whose stamp is at or after t_ns."""
    j = max(k, int(np.ceil((t_ns - anchor_ns) / period_ns)) - 1)
    while tick_ns(anchor_ns, j, period_ns) < t_ns:
        j += 1
    return j
