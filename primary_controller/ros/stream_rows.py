# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stream's serialized samples: a plan's rows per topic, and the row that holds a configuration.

Each stream topic (joint_states: q, q', Q; ~/dynamics: q, q', q'', Q and the four terms of eq.
(7)-(8); optionally the effort commands: Q in command_joints order) has a fixed CDR layout
(`cdr_stream.FixedLayout`), so a whole plan is serialized at once with numpy, unstamped: the
stream process writes each sample's stamp when it publishes it (at the offsets of
`stamp_offsets`). A plan's rows go to the stream process in shared memory (`SharedRows`).

With the effort topic, a plan also carries its G rows: the holding torque G(q) of each sample
in the effort layout, which the stream process publishes once, as the last command, when the
stream ends after that sample (`stop_command` 'hold'), so that it never computes dynamics; a
hold sample's own effort row is G(q) already. `stop_row` gives the fixed last command of 'zero'
and 'nan'.
"""
from builtin_interfaces.msg import Duration, Time
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..control.stream import STOP_COMMANDS
from ..control.stream_link import SharedRows
from ..core.errors import stop_if
from ..core.planner import holding_torque
from .cdr_stream import FixedLayout


def sample_layouts(model):
    """Return the CDR layouts of a JointState and a dynamics JointTrajectory sample."""
    n, names, base = model.n, list(model.joint_names), model.base_link

    def joint_state(values, times):
        msg = JointState(name=names, position=values[:n], velocity=values[n:2 * n],
                         effort=values[2 * n:3 * n])
        msg.header.stamp = Time(sec=times[0][0], nanosec=times[0][1])
        return msg

    def dynamics(values, times):
        msg = JointTrajectory(joint_names=names)
        msg.header.stamp = Time(sec=times[0][0], nanosec=times[0][1])
        msg.header.frame_id = base
        rel = Duration(sec=times[1][0], nanosec=times[1][1])
        state = JointTrajectoryPoint(positions=values[:n], velocities=values[n:2 * n],
                                     accelerations=values[2 * n:3 * n],
                                     effort=values[3 * n:4 * n], time_from_start=rel)
        terms = [JointTrajectoryPoint(effort=values[(4 + i) * n:(5 + i) * n],
                                      time_from_start=rel) for i in range(4)]
        msg.points = [state] + terms
        return msg

    return FixedLayout(joint_state, 3 * n, 1), FixedLayout(dynamics, 8 * n, 2)


def effort_layout(count):
    """Return the CDR layout of a std_msgs/Float64MultiArray of count efforts (no stamp)."""
    return FixedLayout(lambda values, times: Float64MultiArray(data=values), count, 0)


def stamp_offsets(layout):
    """Return the offsets of the header stamp (time group 0) of a layout's rows ([]: none)."""
    if not layout.time_offsets:
        return []
    sec_at, nanosec_at = layout.time_offsets[0]
    if [a + 4 for a in sec_at] != list(nanosec_at):
        raise RuntimeError('stamp layout: nanosec does not follow sec')
    return list(sec_at)


class StreamRows:
    """
    The rows of the stream topics of one model: joint_states, ~/dynamics [, the efforts].

    command_order: the chain indices of the effort topic's joints (None: no effort topic).
    """

    def __init__(self, model, period_ns, command_order=None):
        self.model = model
        self.period_ns = period_ns
        self.command_order = None if command_order is None else list(command_order)
        self.layouts = list(sample_layouts(model))
        if self.command_order is not None:
            self.layouts.append(effort_layout(len(self.command_order)))

    def row_sizes(self):
        """Return the bytes of one sample of each topic."""
        return [len(layout.template) for layout in self.layouts]

    def plan_layouts(self):
        """Return the layouts of a plan's rows: the topics', then (effort topic) its G rows'."""
        return self.layouts + ([self.layouts[2]] if self.command_order is not None else [])

    def bytes_per_sample(self):
        """Return the serialized bytes a plan keeps per sample: every topic's row, G rows too."""
        return sum(len(layout.template) for layout in self.plan_layouts())

    def stop_row(self, stop_command):
        """
        Return the effort row of the last command 'zero' or 'nan' (bytes), else None.

        None for 'hold' (the stream takes the G row of its last published sample) and 'none',
        and without the effort topic (no last command at all). ValueError for another word.
        """
        if stop_command not in STOP_COMMANDS:
            raise ValueError(f'stop_command {stop_command!r}: one of {", ".join(STOP_COMMANDS)}')
        if self.command_order is None or stop_command not in ('zero', 'nan'):
            return None
        return self.effort_row(np.full(self.model.n, 0.0 if stop_command == 'zero' else np.nan))

    def stamp_offsets(self):
        """Return, per topic, where in a row its stamp goes."""
        return [stamp_offsets(layout) for layout in self.layouts]

    def offsets_ns(self, count):
        """Return the times from the start (ns) of count samples on the rate grid."""
        return np.round(np.arange(count) * self.period_ns).astype(np.int64)

    def topic_values(self, q, dq, ddq, Q, inertial, coriolis, centrifugal, gravity):
        """Return the (N, width) float values of each stream topic's samples."""
        values = [np.concatenate([q, dq, Q], axis=1),
                  np.concatenate([q, dq, ddq, Q, inertial, coriolis, centrifugal, gravity],
                                 axis=1)]
        if self.command_order is not None:
            values.append(Q[:, self.command_order])
        return values

    def effort_row(self, G):
        """Return the effort topic's row (bytes) commanding G (n,), chain order, N m."""
        row = np.asarray(G, dtype=float)[None, list(self.command_order)]
        return self.layouts[2].encode(row, np.zeros((1, 0), dtype=np.int64))[0].tobytes()

    def hold_rows(self, q, G=None):
        """
        Return the bytes, per topic, of the sample that holds q: q' = 0, torque G(q).

        G (n,): the holding torque when it is known (a plan's `Motion.holding_torque`), else
        computed here.
        """
        n = self.model.n
        q = np.array(q, dtype=float)
        G = (holding_torque(self.model, q) if G is None else np.asarray(G, dtype=float))[None]
        values = self.topic_values(q[None], np.zeros((1, n)), np.zeros((1, n)), G, G * 0,
                                   G * 0, G * 0, G)
        zero = np.zeros((1, 2), dtype=np.int64)
        return [layout.encode(v, zero[:, :len(layout.time_offsets)]).tobytes()
                for layout, v in zip(self.layouts, values)]

    def plan_rows(self, plan, rel, shared=True, cancelled=None):
        """
        Return the plan's serialized samples (`SharedRows` if shared, else arrays).

        One per topic, then, with the effort topic, the G rows (G(q) of each sample in the
        effort layout: the stream's last command if it ends after that sample). Times from the
        start (rel, ns per sample) are written; header stamps are written by the stream process
        when it publishes a sample. cancelled() -> True between two topics' rows: Interrupted
        (a check's rows only: an accepted plan's are handed over whole).
        """
        T = plan.terms
        values = self.topic_values(plan.q, plan.dq, plan.ddq, T.Q, T.inertial, T.coriolis,
                                   T.centrifugal, T.gravity)
        if self.command_order is not None:
            values.append(T.gravity[:, self.command_order])
        layouts = self.plan_layouts()
        times = [np.repeat(rel[:, None], len(layout.time_offsets), axis=1) for layout in layouts]
        if not shared:
            out = []
            for layout, v, t in zip(layouts, values, times):
                stop_if(cancelled)
                out.append(layout.encode(v, t))
            return out
        out = []
        try:
            for layout, v, t in zip(layouts, values, times):
                out.append(SharedRows(len(rel), len(layout.template)))
                layout.encode(v, t, out[-1].rows)
        except BaseException:
            for rows in out:
                rows.close()
            raise
        return out
