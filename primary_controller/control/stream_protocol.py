# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller <-> stream process protocol: the start-up configuration, commands, answers, events.

One frozen dataclass per message, checked when it is made (`__post_init__`), on either side: a
bad field is a `ProtocolError` of one line naming the message, the field and the value. What
goes over the socket (`stream_link`) is `encode(message)`: the message's kind and its fields
as builtins (ints, floats, strings, bytes, tuples), pickled; `decode` makes the dataclass
again, so a message off the wire is checked as one made here. File descriptors (a plan's
rows, the status block) ride beside a message (SCM_RIGHTS), not in it.

Every command but `Stop` carries an id and a deadline (CLOCK_MONOTONIC ns): the stream refuses
one handled after its deadline (`Refused`), so a command the controller gave up on cannot take
effect later (see `stream_link.StreamLink.request`).
"""
from dataclasses import astuple, dataclass, field, fields
import io
import math
import pickle

from .stream import STOP_COMMANDS

LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal')
EFFORT_TYPE = 'std_msgs/msg/Float64MultiArray'   # the effort command topic's type
TOPIC_TYPES = ('sensor_msgs/msg/JointState', 'trajectory_msgs/msg/JointTrajectory', EFFORT_TYPE)
STAMP_BYTES = 8                                  # builtin_interfaces/Time in CDR


class ProtocolError(ValueError):
    """A message of the stream protocol with a bad field (one line: message, field, value)."""


def _is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value):
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)


def _bad(message, name, value, expected):
    raise ProtocolError(f'{type(message).__name__}.{name} {value!r}: expected {expected}')


def _need(message, name, ok, expected):
    """Raise ProtocolError naming field `name` of message unless ok."""
    if not ok:
        _bad(message, name, getattr(message, name), expected)


def _tuple(message, name, convert=None):
    """Make field `name` a tuple (from a list or tuple), each item through convert."""
    value = getattr(message, name)
    _need(message, name, isinstance(value, (list, tuple)), 'a sequence')
    if convert is not None:
        value = [convert(v) for v in value]
    object.__setattr__(message, name, tuple(value))


def _floats(message, name):
    """Make field `name` a tuple of finite floats."""
    value = getattr(message, name)
    _need(message, name, isinstance(value, (list, tuple)) and all(_is_number(v) for v in value),
          'a sequence of finite numbers')
    object.__setattr__(message, name, tuple(float(v) for v in value))


def _rows(message, name, sizes=None):
    """Make field `name` a tuple of bytes (one row per topic, sizes[t] bytes each if given)."""
    value = getattr(message, name)
    _need(message, name, isinstance(value, (list, tuple))
          and all(isinstance(v, (bytes, bytearray, memoryview)) for v in value),
          'a sequence of byte rows')
    object.__setattr__(message, name, tuple(bytes(v) for v in value))
    if sizes is not None:
        _need(message, name, [len(v) for v in getattr(message, name)] == list(sizes),
              f'one row per topic of {list(sizes)} bytes')


def _command(message):
    """Check the id and deadline every command but Stop carries."""
    _need(message, 'id', _is_int(message.id) and message.id > 0, 'a command id > 0')
    _need(message, 'deadline_ns', message.deadline_ns is None
          or (_is_int(message.deadline_ns) and message.deadline_ns > 0),
          'a CLOCK_MONOTONIC time (ns) > 0, or None')


def _nested(message, name, cls, values):
    """Return cls(*values), a bad field of it named as field `name` of message's."""
    try:
        return cls(*values)
    except ProtocolError as exc:
        raise ProtocolError(f'{type(message).__name__}.{name}: {exc}') from None


# ------------------------------------------------------------------ start-up configuration
@dataclass(frozen=True)
class Topic:
    """A stream topic: its resolved name, its message type and its publisher's history depth."""

    name: str
    type_name: str
    depth: int

    def __post_init__(self):
        _need(self, 'name', isinstance(self.name, str) and self.name.startswith('/'),
              'a resolved topic name (starting with /)')
        _need(self, 'type_name', self.type_name in TOPIC_TYPES, f'one of {", ".join(TOPIC_TYPES)}')
        _need(self, 'depth', _is_int(self.depth) and self.depth >= 1, 'an integer >= 1')


@dataclass(frozen=True)
class Realtime:
    """What the stream process asks of the OS: SCHED_FIFO priority, mlockall, its CPUs."""

    priority: int = 0
    lock_memory: bool = False
    cpu_affinity: tuple = ()

    def __post_init__(self):
        _need(self, 'priority', _is_int(self.priority) and 0 <= self.priority <= 99,
              'an integer 0-99')
        _need(self, 'lock_memory', isinstance(self.lock_memory, bool), 'true or false')
        _need(self, 'cpu_affinity', isinstance(self.cpu_affinity, (list, tuple))
              and all(_is_int(c) and c >= 0 for c in self.cpu_affinity),
              'a sequence of CPU numbers (integers >= 0)')
        _tuple(self, 'cpu_affinity')


@dataclass(frozen=True)
class StreamConfig:
    """
    The stream process's start-up configuration, sent once by the controller (`StreamLink`).

    topics: the stream topics (joint_states, ~/dynamics [, the efforts]); row_sizes[t] the
    bytes of one sample of topic t, stamp_offsets[t] where its stamp goes; hold[t] the sample
    that holds q (rad or m) at start; period_ns (ns, float); max_late_periods: a sample due
    longer ago than this many periods is skipped; stop_command: the last effort command
    (`stream.STOP_COMMANDS`), stop_row its row for 'zero' and 'nan' (with an effort topic);
    effort_enabled: False publishes no effort command (nor a last one) until a `Reset` with
    enable_effort's hold goes out (a measured state held first); idle_effort: the idle effort
    command comes from the `idle_effort.IdleEffortSlot` whose block rides beside, after the
    status block (idle_effort measured_gravity; needs the effort topic).
    """

    node_name: str
    namespace: str
    topics: tuple
    period_ns: float
    row_sizes: tuple
    stamp_offsets: tuple
    hold: tuple
    q: tuple
    max_late_periods: float
    spin_margin_ns: int
    max_queued_motions: int = 16
    stop_command: str = 'hold'
    stop_row: bytes = None
    realtime: Realtime = field(default_factory=Realtime)
    log_level: str = 'info'
    effort_enabled: bool = True
    idle_effort: bool = False

    def __post_init__(self):
        _need(self, 'effort_enabled', isinstance(self.effort_enabled, bool), 'true or false')
        _need(self, 'node_name', isinstance(self.node_name, str) and self.node_name != '',
              'a node name')
        _need(self, 'namespace', isinstance(self.namespace, str)
              and self.namespace.startswith('/'), 'a namespace starting with /')
        _tuple(self, 'topics', lambda t: t if isinstance(t, Topic) else (
            _nested(self, 'topics', Topic, t) if isinstance(t, (list, tuple)) and len(t) == 3
            else _bad(self, 'topics', t, 'a (name, type, depth) per topic')))
        _need(self, 'topics', len(self.topics) >= 1, 'at least one topic')
        count = len(self.topics)
        _need(self, 'period_ns', _is_number(self.period_ns) and self.period_ns > 0,
              'a period > 0 ns')
        object.__setattr__(self, 'period_ns', float(self.period_ns))
        _need(self, 'row_sizes', isinstance(self.row_sizes, (list, tuple))
              and len(self.row_sizes) == count
              and all(_is_int(s) and s > 0 for s in self.row_sizes),
              f'{count} row sizes (bytes > 0), one per topic')
        _tuple(self, 'row_sizes')
        _need(self, 'stamp_offsets', isinstance(self.stamp_offsets, (list, tuple))
              and len(self.stamp_offsets) == count
              and all(isinstance(o, (list, tuple)) and all(
                  _is_int(a) and 0 <= a <= size - STAMP_BYTES for a in o)
                  for o, size in zip(self.stamp_offsets, self.row_sizes)),
              f'{count} lists of stamp offsets, each within its row')
        _tuple(self, 'stamp_offsets', tuple)
        _rows(self, 'hold', self.row_sizes)
        _floats(self, 'q')
        _need(self, 'max_late_periods', _is_number(self.max_late_periods)
              and self.max_late_periods > 0, 'a number of periods > 0')
        _need(self, 'spin_margin_ns', _is_int(self.spin_margin_ns)
              and 0 <= self.spin_margin_ns <= self.period_ns, 'ns, 0 to the period')
        _need(self, 'max_queued_motions', _is_int(self.max_queued_motions)
              and self.max_queued_motions >= 1, 'an integer >= 1')
        _need(self, 'stop_command', self.stop_command in STOP_COMMANDS,
              f'one of {", ".join(STOP_COMMANDS)}')
        stop = self.stop_topic()
        if stop is not None and self.stop_command in ('zero', 'nan'):
            _need(self, 'stop_row', isinstance(self.stop_row, bytes)
                  and len(self.stop_row) == self.row_sizes[stop],
                  f'the {self.stop_command} row of the effort topic '
                  f'({self.row_sizes[stop]} bytes)')
        else:
            _need(self, 'stop_row', self.stop_row is None,
                  f'None (stop_command {self.stop_command!r}'
                  f'{"" if stop is not None else ", no effort topic"})')
        if isinstance(self.realtime, (list, tuple)) and len(self.realtime) == 3:
            object.__setattr__(self, 'realtime', _nested(self, 'realtime', Realtime,
                                                         self.realtime))
        _need(self, 'realtime', isinstance(self.realtime, Realtime), 'a Realtime')
        _need(self, 'log_level', self.log_level in LOG_LEVELS, f'one of {", ".join(LOG_LEVELS)}')
        _need(self, 'idle_effort', self.idle_effort is False or (
            self.idle_effort is True and stop is not None), 'false, or true with an effort topic')

    def stop_topic(self):
        """Return the index of the effort command topic (the last command's), None without."""
        types = [t.type_name for t in self.topics]
        return types.index(EFFORT_TYPE) if EFFORT_TYPE in types else None


# ------------------------------------------------------------------ commands
@dataclass(frozen=True)
class Plan:
    """
    Queue a plan of `count` samples (its rows ride beside: one fd per topic, then the G rows).

    requested_start: 0 (start now, lead_ns ahead) or the start stamp (ns); hold[t] the sample
    holding q (the plan's last configuration) after it.
    """

    id: int
    deadline_ns: int
    count: int
    requested_start: int
    lead_ns: int
    hold: tuple
    q: tuple

    def __post_init__(self):
        _command(self)
        _need(self, 'count', _is_int(self.count) and self.count >= 1, 'samples >= 1')
        _need(self, 'requested_start', _is_int(self.requested_start)
              and self.requested_start >= 0, 'a stamp (ns) > 0, or 0 for now')
        _need(self, 'lead_ns', _is_int(self.lead_ns) and self.lead_ns >= 0, 'ns >= 0')
        _rows(self, 'hold')
        _floats(self, 'q')


@dataclass(frozen=True)
class Reset:
    """
    Hold q (its sample hold[t] per topic) from the next tick on, when idle.

    enable_effort: the effort commands (off, `StreamConfig.effort_enabled`) start with this
    hold's first sample; disable_effort: that sample sends the last command (stop_command) on
    the effort topic instead, and the effort commands stop.
    """

    id: int
    deadline_ns: int
    hold: tuple
    q: tuple
    enable_effort: bool = False
    disable_effort: bool = False

    def __post_init__(self):
        _command(self)
        _need(self, 'enable_effort', isinstance(self.enable_effort, bool), 'true or false')
        _need(self, 'disable_effort', isinstance(self.disable_effort, bool)
              and not (self.disable_effort and self.enable_effort),
              'true or false, not with enable_effort')
        _rows(self, 'hold')
        _floats(self, 'q')


@dataclass(frozen=True)
class Cut:
    """
    Stop: the motion that started at target_start ends at its sample at_ns, where a stop runs.

    The stop's `count` samples ride beside as a plan's rows (its first sample: that motion's
    state at at_ns); every plan queued after it is withdrawn. count 0 (no rows, at_ns and
    target_start 0): nothing runs, withdraw every queued plan. hold[t]: the hold at rest, q.
    """

    id: int
    deadline_ns: int
    count: int
    at_ns: int
    target_start: int
    hold: tuple
    q: tuple

    def __post_init__(self):
        _command(self)
        _need(self, 'count', _is_int(self.count) and self.count >= 0, 'samples >= 0')
        for name in ('at_ns', 'target_start'):
            value = getattr(self, name)
            _need(self, name, _is_int(value) and (value > 0 if self.count else value == 0),
                  'a stamp (ns) > 0 with a stop, else 0')
        _rows(self, 'hold')
        _floats(self, 'q')


@dataclass(frozen=True)
class Withdraw:
    """Withdraw command `target` (the controller got no answer in time)."""

    id: int
    target: int
    deadline_ns: int = None

    def __post_init__(self):
        _command(self)
        _need(self, 'target', _is_int(self.target) and self.target > 0, 'a command id > 0')


@dataclass(frozen=True)
class Stop:
    """End the stream: its last effort command, then exit (answered by `Stopping` first)."""

    id: int = 0

    def __post_init__(self):
        _need(self, 'id', self.id == 0, '0 (a stop has no answer to wait for but Stopping)')


# ------------------------------------------------------------------ answers (id: the command's)
@dataclass(frozen=True)
class PlanReply:
    """A plan queued (its start stamp t_start, ns) or refused (reason)."""

    id: int
    accepted: bool
    t_start: int = 0
    reason: str = ''
    late: str = ''        # set by the controller: the answer came after a withdrawal

    def __post_init__(self):
        _need(self, 'id', _is_int(self.id), 'a command id')
        _need(self, 'accepted', isinstance(self.accepted, bool), 'true or false')
        _need(self, 't_start', _is_int(self.t_start)
              and (self.t_start > 0 if self.accepted else self.t_start == 0),
              'the start stamp (ns) of an accepted plan, else 0')
        _need(self, 'reason', isinstance(self.reason, str)
              and (self.reason == '') == self.accepted, 'why a refused plan is refused, only')
        _need(self, 'late', isinstance(self.late, str), 'a string')


@dataclass(frozen=True)
class ResetReply:
    """A reset taken (reason '') or refused (why)."""

    id: int
    reason: str
    late: str = ''

    def __post_init__(self):
        _need(self, 'id', _is_int(self.id), 'a command id')
        _need(self, 'reason', isinstance(self.reason, str), 'a string')
        _need(self, 'late', isinstance(self.late, str), 'a string')


@dataclass(frozen=True)
class CutReply:
    """A stop taken (at: its first sample's stamp, 0 when nothing ran) or refused (reason)."""

    id: int
    at: int = 0
    withdrawn: int = 0    # the queued plans withdrawn
    reason: str = ''
    late: str = ''

    def __post_init__(self):
        _need(self, 'id', _is_int(self.id), 'a command id')
        _need(self, 'at', _is_int(self.at) and self.at >= 0, 'a stamp (ns), or 0')
        _need(self, 'withdrawn', _is_int(self.withdrawn) and self.withdrawn >= 0, 'plans >= 0')
        _need(self, 'reason', isinstance(self.reason, str)
              and not (self.reason and (self.at or self.withdrawn)), 'why it was refused, only')
        _need(self, 'late', isinstance(self.late, str), 'a string')


@dataclass(frozen=True)
class WithdrawReply:
    """What a withdrawn command is now: withdrawn (no effect), or running / in effect."""

    id: int
    withdrawn: bool
    state: str

    def __post_init__(self):
        _need(self, 'id', _is_int(self.id), 'a command id')
        _need(self, 'withdrawn', isinstance(self.withdrawn, bool), 'true or false')
        states = ('not taken', 'withdrawn') if self.withdrawn else ('running', 'in effect')
        _need(self, 'state', self.state in states, f'one of {", ".join(states)}')


@dataclass(frozen=True)
class Refused:
    """A command not taken: after its deadline (expired), or not one this stream takes."""

    id: int
    reason: str
    expired: bool = True

    def __post_init__(self):
        _need(self, 'id', self.id is None or _is_int(self.id), 'a command id, or None')
        _need(self, 'reason', isinstance(self.reason, str) and self.reason != '', 'a reason')
        _need(self, 'expired', isinstance(self.expired, bool), 'true or false')


@dataclass(frozen=True)
class Stopping:
    """The stream took the stop: its last effort command goes out, then it exits."""

    id: int = 0

    def __post_init__(self):
        _need(self, 'id', self.id == 0, '0')


# ------------------------------------------------------------------ events (unasked)
@dataclass(frozen=True)
class Ready:
    """The stream process started: its pid, its scheduling (as said), a real-time warning."""

    pid: int
    realtime: str
    warning: str = ''

    def __post_init__(self):
        _need(self, 'pid', _is_int(self.pid) and self.pid > 0, 'a process id')
        _need(self, 'realtime', isinstance(self.realtime, str), 'a string')
        _need(self, 'warning', isinstance(self.warning, str), 'a string')


@dataclass(frozen=True)
class Held:
    """The stream holds q since stamp_ns (its first sample out), made by command generation."""

    q: tuple
    generation: int
    stamp_ns: int

    def __post_init__(self):
        _floats(self, 'q')
        _need(self, 'generation', _is_int(self.generation) and self.generation >= 0,
              'a command id >= 0')
        _need(self, 'stamp_ns', _is_int(self.stamp_ns) and self.stamp_ns > 0, 'a stamp (ns)')


@dataclass(frozen=True)
class Skipped:
    """The stream skipped `samples` samples stamped first_ns to last_ns, late_ns late."""

    samples: int
    late_ns: int
    first_ns: int
    last_ns: int

    def __post_init__(self):
        _need(self, 'samples', _is_int(self.samples) and self.samples >= 1, 'samples >= 1')
        _need(self, 'late_ns', _is_int(self.late_ns) and self.late_ns > 0, 'ns > 0')
        _need(self, 'first_ns', _is_int(self.first_ns) and self.first_ns > 0, 'a stamp (ns)')
        _need(self, 'last_ns', _is_int(self.last_ns) and self.last_ns >= self.first_ns,
              'a stamp (ns) at or after first_ns')


MESSAGES = {cls.__name__: cls for cls in (
    StreamConfig, Plan, Reset, Cut, Withdraw, Stop, PlanReply, ResetReply, CutReply,
    WithdrawReply, Refused, Stopping, Ready, Held, Skipped)}
COMMANDS = (Plan, Reset, Cut, Withdraw, Stop)
REPLIES = (PlanReply, ResetReply, CutReply, WithdrawReply, Refused, Stopping)
EVENTS = (Ready, Held, Skipped)


class _Builtins(pickle.Unpickler):
    """Unpickles builtins only: a message is never a class or a function to call."""

    def find_class(self, module, name):
        raise pickle.UnpicklingError(f'{module}.{name} is not a builtin of the protocol')


def _builtins(message):
    """Return a message's fields as builtins (a StreamConfig's topics and realtime as tuples)."""
    values = {f.name: getattr(message, f.name) for f in fields(message)}
    if isinstance(message, StreamConfig):
        values['topics'] = tuple(astuple(t) for t in message.topics)
        values['realtime'] = astuple(message.realtime)
    return values


def encode(message):
    """Return the bytes that carry message (one of MESSAGES) over the socket."""
    if type(message) not in MESSAGES.values():
        raise ProtocolError(f'not a stream protocol message: {type(message).__name__}')
    return pickle.dumps((type(message).__name__, _builtins(message)),
                        protocol=pickle.HIGHEST_PROTOCOL)


def decode(data):
    """Return the message data carries, checked; ProtocolError for anything else."""
    try:
        kind, values = _Builtins(io.BytesIO(data)).load()
    except Exception as exc:  # noqa: B902 -- whatever unpickling raises: not a message
        raise ProtocolError(f'not a stream protocol message ({type(exc).__name__}: '
                            f'{str(exc)[:200]})') from None
    cls = MESSAGES.get(kind) if isinstance(kind, str) else None
    if cls is None or not isinstance(values, dict):
        raise ProtocolError(f'not a stream protocol message: kind {kind!r}')
    names = {f.name for f in fields(cls)}
    if set(values) - names:
        raise ProtocolError(f'{kind}: unknown field {sorted(set(values) - names)[0]!r}')
    try:
        return cls(**values)
    except TypeError as exc:      # a field missing
        raise ProtocolError(f'{kind}: {exc}') from None
