# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
idle_effort measured_gravity: the idle effort command G(q_measured) of the newest measured state.

With `idle_effort: measured_gravity` (and a measured topic), while the stream holds (idle, not
moving) its effort command each tick is the holding torque of eq. (13), G(q), at the newest
measured state instead of at the held q: gravity compensation of the arm as it is. The
controller computes G when a measured state arrives (`IdleGravity.take`, fresh and well
stamped as a plan's start must be; inactive too, so that an activation finds it fresh) and
writes the serialized effort row into a shared block (`IdleEffortSlot`, a memfd both processes
map, as the stream's status block), stamped with the state's arrival (CLOCK_MONOTONIC, which
both processes share and no clock step moves); the stream reads it at each hold tick
(`IdleEffortSlot.row`, the row copied only when a new one was written) and publishes it when
the state arrived at most measured_state_max_age_s ago, else the hold's own row: the fallback.
The stream writes which it used (`state`), and the controller's watchdog says each change
(`IdleGravity.change`: one WARN when it falls back, one INFO when it is back).

The block is a sequence lock (the controller the only writer of the row, the stream of the
state): the sequence word is odd while the row is written, and a row read between two equal,
even sequence words is whole. No rclpy, no dynamics in the stream: it publishes bytes.
Units: ns; the row is the effort topic's std_msgs/Float64MultiArray in command_joints order.
"""
import time

from ..core.errors import PlanRejected
from ..core.planner import holding_torque

IDLE_EFFORTS = ('hold', 'measured_gravity')
NONE_YET, MEASURED, FALLBACK = 0, 1, 2      # what the stream published last (`state`)


class IdleEffortSlot:
    """The newest G(q_measured) effort row between the controller and the stream (seqlock)."""

    SEQUENCE, ARRIVAL_NS, MAX_AGE_NS, STATE, STATE_SINCE_NS = range(5)
    HEADER = 5          # int64 words, then the row

    def __init__(self, buffer, row_size):
        self.buffer, self.row_size = buffer, row_size
        self.words = memoryview(buffer).cast('B')[:8 * self.HEADER].cast('q')
        self._row_at = 8 * self.HEADER
        self._last = None            # the last whole row read (a torn read takes it)
        self._sequence = 0           # the sequence word of _last

    @classmethod
    def size(cls, row_size):
        """Return the bytes of the block for rows of row_size bytes."""
        return 8 * cls.HEADER + row_size

    def write(self, row, arrival_ns, max_age_ns):
        """Make row (bytes) the idle command, measured at arrival_ns ns (the controller writes)."""
        words = self.words
        words[self.SEQUENCE] += 1                   # odd: being written
        self.buffer[self._row_at:self._row_at + self.row_size] = row
        words[self.ARRIVAL_NS] = arrival_ns
        words[self.MAX_AGE_NS] = max_age_ns
        words[self.SEQUENCE] += 1                   # even: whole

    def row(self, now_ns):
        """Return the row to publish at now_ns ns (the stream reads), None: the hold's own."""
        words = self.words
        for _ in range(3):
            sequence = words[self.SEQUENCE]
            if sequence == self._sequence or sequence & 1:
                break                        # nothing new (no copy), or being written
            arrival, max_age = words[self.ARRIVAL_NS], words[self.MAX_AGE_NS]
            row = self.buffer[self._row_at:self._row_at + self.row_size]
            if words[self.SEQUENCE] == sequence:
                self._last, self._sequence = (row, arrival, max_age), sequence
                break
        if self._last is None:
            return self._mark(NONE_YET, now_ns, None)
        row, arrival, max_age = self._last
        if now_ns - arrival > max_age:
            return self._mark(FALLBACK, now_ns, None)
        return self._mark(MEASURED, now_ns, row)

    def _mark(self, state, now_ns, row):
        if self.words[self.STATE] != state:
            self.words[self.STATE_SINCE_NS] = now_ns
            self.words[self.STATE] = state
        return row

    def state(self):
        """Return (what the stream published last: NONE_YET, MEASURED or FALLBACK, since ns)."""
        return self.words[self.STATE], self.words[self.STATE_SINCE_NS]


class IdleGravity:
    """The controller's side: G(q_measured) into the slot, and what the stream did with it."""

    def __init__(self, slot, measured, model, effort_row, parameter):
        self.slot, self.measured = slot, measured
        self.model = model              # () -> the model in use (a payload changes it)
        self.effort_row = effort_row    # G (n,) -> the effort row, bytes
        self.parameter = parameter      # name -> value (the measured-state checks)
        self._said = NONE_YET

    def take(self, clock_ns=time.time_ns):
        """After a measured state arrived: write G(q_measured) when it is fresh, well stamped."""
        p = self.parameter
        max_age_s = p('measured_state_max_age_s')
        with self.measured.lock:
            received = self.measured.received        # monotonic s of the last state taken
        try:
            q = self.measured.positions(max_age_s, clock_ns(), p('measured_stamp_tolerance_s'))
        except PlanRejected:
            return                       # not written: the stream falls back when it is old
        model = self.model()
        self.slot.write(self.effort_row(holding_torque(model, q)), int(received * 1e9),
                        int(max_age_s * 1e9))

    def change(self):
        """Return (level 'warn' or 'info', text) when the stream changed what it uses, or None."""
        state, since = self.slot.state()
        said, self._said = self._said, state
        if state == said or state == NONE_YET or (state == MEASURED and said == NONE_YET):
            return None                  # no change, or the first use: nothing came back
        if state == FALLBACK:
            return 'warn', (f'idle_effort measured_gravity: no fresh measured state on '
                            f'{self.measured.topic} (measured_state_max_age_s '
                            f'{self.parameter("measured_state_max_age_s"):g} s): the idle effort '
                            'command falls back to the hold, G of the held q')
        return 'info', ('idle_effort measured_gravity: the idle effort command is G of the '
                        f'measured state on {self.measured.topic} again')

    def falling_back(self):
        """Return True while the stream publishes the hold's G for want of a measured state."""
        return self.slot.state()[0] == FALLBACK

    def status(self):
        """Return the idle effort's status value: 'measured_gravity' or its fallback."""
        state = self.slot.state()[0]
        return {NONE_YET: 'measured_gravity (no measured state used yet)',
                MEASURED: 'measured_gravity',
                FALLBACK: 'hold (measured_gravity fallback: no fresh measured state)'}[state]
