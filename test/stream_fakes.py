# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Test helper: fake streams, a fake clock and world, for the stream scheduler's tests.

Each fake sample is 24 bytes: int64 tag (which stream), int64 k (row), then int32 sec and uint32
nanosec of its stamp, which the scheduler writes when it publishes the sample, as it does into
the controller's serialized JointState rows.
"""
import numpy as np

from primary_controller.control.stream import Stream, StreamScheduler

PERIOD = 1_000_000          # ns: 1 kHz
T0 = 1_000_000_000_000      # ns: the first tick of the first hold stream
STAMP_AT = [16]
LIMIT = 10                  # max_late_periods of the skip tests


def rows(tag, count):
    out = np.zeros((count, 24), dtype=np.uint8)
    out[:, :8] = np.frombuffer(np.int64(tag).tobytes(), np.uint8)
    out[:, 8:16] = np.arange(count, dtype='<i8').view(np.uint8).reshape(count, 8)
    return bytearray(out.tobytes())


def hold(tag, anchor=0):
    return Stream([rows(tag, 1)], [24], anchor_ns=anchor)


def plan(tag, count, after=None):
    return Stream([rows(tag, count)], [24], count, hold=after or hold(tag + 100))


def decode(message):
    tag, k = np.frombuffer(bytes(message[:16]), '<i8')
    sec = np.frombuffer(bytes(message[16:20]), '<i4')[0]
    nanosec = np.frombuffer(bytes(message[20:24]), '<u4')[0]
    return int(tag), int(k), int(sec) * 1_000_000_000 + int(nanosec)


class FakeWorld:
    """
    A clock that moves only while the scheduler waits, and the commands that arrive meanwhile.

    Each wait ends `late` ns after its deadline (a random amount up to it when rng is given), as
    real wake-ups do. commands[i]() runs during the i-th wait, halfway to its deadline, and
    actions[n]() right after the n-th sample: what the controller sends between two ticks; the
    wait then returns early, as the stream process's does after a command.
    """

    def __init__(self, now, late=0, rng=None):
        self.now = now
        self.late = late
        self.rng = rng
        self.waits = 0
        self.commands = {}
        self.samples = []
        self.until = None
        self.scheduler = None
        self.actions = {}
        self.stalls = {}    # sample count -> ns: the wait after that many samples ends so late

    def clock_ns(self):
        return self.now

    def wait_until(self, deadline):
        self.waits += 1
        action = self.actions.pop(len(self.samples), None)
        if action is not None:   # right after the sample that many: as a command between ticks
            action()
            return False
        command = self.commands.pop(self.waits, None)
        if command is not None:
            self.now = max(self.now, (self.now + deadline) // 2)
            command()
            return False
        extra = int(self.rng.integers(0, self.late + 1)) if self.rng is not None else self.late
        extra += self.stalls.pop(len(self.samples), 0)     # the process was frozen meanwhile
        self.now = max(self.now, deadline + extra)
        return True

    def publish(self, data):
        self.samples.append(decode(data))
        if len(self.samples) >= self.until:
            self.scheduler.stop()
        return True


def scheduler(until, late=0, rng=None, first=None, max_late_periods=None):
    world = FakeWorld(T0 - 300_000, late, rng)
    world.until = until
    world.holds, world.skips = [], []
    s = StreamScheduler(PERIOD, first or hold(1, anchor=T0), [STAMP_AT], [world.publish],
                        world.clock_ns, max_late_periods=max_late_periods,
                        monotonic_ns=world.clock_ns,
                        on_hold=lambda stream, t: world.holds.append((stream.generation, t)),
                        on_skip=lambda *skip: world.skips.append(skip))
    world.scheduler = s
    return s, world


def assert_grid(samples):
    stamps = np.array([stamp for _, _, stamp in samples])
    assert np.all(np.diff(stamps) == PERIOD), np.unique(np.diff(stamps))


def tags(world):
    return [tag for tag, _, _ in world.samples]


def stamps_of(world):
    return np.array([stamp for _, _, stamp in world.samples])


def queued_scheduler(until, **kwargs):
    """Return a scheduler whose released plans and hold reports are kept (world.released)."""
    s, world = scheduler(until, **kwargs)
    world.released = []
    s.released = world.released.append
    return s, world


def generation_plan(tag, count, generation):
    """Return a plan whose hold reports generation (its command id)."""
    after = hold(tag + 100)
    after.generation = generation
    return plan(tag, count, after=after)


def stop_plan(tag, count):
    """Return a plan whose stop rows (its G rows) are tagged tag + 50."""
    p = plan(tag, count)
    p.stop_rows = rows(tag + 50, count)
    p.hold.stop_rows = rows(tag + 150, 1)
    return p


def stop_scheduler(until, **kwargs):
    first = hold(1, anchor=T0)
    first.stop_rows = rows(51, 1)
    s, world = queued_scheduler(until, first=first, **kwargs)
    s.stop_topic = 0
    return s, world


def last(s):
    row = s.last_command()
    return None if row is None else decode(row)[:2]
