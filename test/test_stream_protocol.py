# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller <-> stream process protocol: every message survives the wire, a bad field does not.

Each dataclass of `control.stream_protocol` goes through encode/decode (the bytes the socket
carries) and comes back equal; one bad field of each is refused in one line naming the message,
the field and the value, when made and when decoded off the wire alike.
"""
import dataclasses
import pickle

import pytest

from primary_controller.control import stream_protocol as protocol
from primary_controller.control.stream_protocol import (Cut, CutReply, decode, encode, Held,
                                                        Plan, PlanReply, ProtocolError, Ready,
                                                        Realtime, Refused, Reset, ResetReply,
                                                        Skipped, Stop, Stopping, StreamConfig,
                                                        Topic, Withdraw, WithdrawReply)

JOINT, DYNAMICS, EFFORT = (protocol.TOPIC_TYPES[0], protocol.TOPIC_TYPES[1],
                           protocol.EFFORT_TYPE)


def config(**changes):
    """Return a valid StreamConfig of three topics (rows of 40, 60 and 20 bytes), changed."""
    values = dict(
        node_name='arm_stream', namespace='/left',
        topics=(('/left/arm/joint_states', JOINT, 1000), ('/left/arm/dynamics', DYNAMICS, 1000),
                ('/left/effort', EFFORT, 1000)),
        period_ns=1e6, row_sizes=(40, 60, 20), stamp_offsets=((4,), (4,), ()),
        hold=(b'j' * 40, b'd' * 60, b'e' * 20), q=(0.1, -0.2), max_late_periods=100,
        spin_margin_ns=200_000, max_queued_motions=16, stop_command='zero', stop_row=b'0' * 20,
        realtime=Realtime(50, True, (0, 1)), log_level='debug')
    values.update(changes)
    return StreamConfig(**values)


VALID = [
    config(),
    config(stop_command='hold', stop_row=None),
    Plan(3, 123_456_789, 401, 0, 20_000_000, (b'j' * 40, b'd' * 60, b'e' * 20), (0.5, 0.25)),
    Reset(4, 123_456_789, (b'j' * 40,), (0.0, 1.0)),
    Withdraw(5, 3),
    Stop(),
    PlanReply(3, True, 1_700_000_000_000_000_000),
    PlanReply(3, False, reason='busy with another trajectory'),
    ResetReply(4, ''),
    WithdrawReply(6, False, 'running'),
    Refused(3, 'the command came 12 ms after its deadline: not taken'),
    Stopping(),
    Ready(1234, 'SCHED_FIFO priority 50', ''),
    Held((0.5, 0.25), 3, 1_700_000_000_001_000_000),
    Skipped(600, 620_000_000, 1_700_000_000_000_000_000, 1_700_000_000_599_000_000),
    Cut(7, 123_456_789, 501, 1_700_000_000_012_000_000, 1_700_000_000_000_000_000,
        (b'j' * 40,), (0.5, 0.25)),
    CutReply(7, 1_700_000_000_012_000_000, 2),
    Cut(8, 123_456_789, 0, 0, 0, (), ()),
    CutReply(8, reason='too late: the sample at 1.0 s is out already'),
]


@pytest.mark.parametrize('message', VALID, ids=lambda m: type(m).__name__)
def test_each_message_comes_back_equal_from_the_wire(message):
    back = decode(encode(message))
    assert type(back) is type(message) and back == message
    assert {type(m) for m in VALID} == set(protocol.MESSAGES.values())


def test_a_config_takes_sequences_and_keeps_tuples_of_its_nested_types():
    made = config(topics=[['/a/joint_states', JOINT, 10]], row_sizes=[40], stamp_offsets=[[4]],
                  hold=[bytearray(40)], q=[1, 2], stop_command='none', stop_row=None,
                  realtime=[0, False, []])
    assert made.topics == (Topic('/a/joint_states', JOINT, 10),)
    assert made.q == (1.0, 2.0) and made.hold == (bytes(40),)
    assert made.realtime == Realtime() and made.stop_topic() is None
    assert config().stop_topic() == 2
    hash(decode(encode(made)))                    # frozen all the way down


# (message, field, bad value, what the line says besides the names and the value)
BAD = [
    (config, 'node_name', '', 'a node name'),
    (config, 'namespace', 'left', 'starting with /'),
    (config, 'topics', (('joint_states', JOINT, 10),), 'Topic.name'),
    (config, 'topics', (('/a/x', 'std_msgs/msg/String', 10),), 'Topic.type_name'),
    (config, 'topics', (('/a/x', JOINT, 0),), 'Topic.depth'),
    (config, 'period_ns', 0.0, 'a period > 0 ns'),
    (config, 'period_ns', float('nan'), 'a period > 0 ns'),
    (config, 'row_sizes', (40, 60), '3 row sizes'),
    (config, 'stamp_offsets', ((4,), (56,), ()), 'within its row'),
    (config, 'hold', (b'j' * 40, b'd' * 60, b'e' * 19), '[40, 60, 20] bytes'),
    (config, 'q', (0.1, float('inf')), 'finite numbers'),
    (config, 'max_late_periods', 0, 'periods > 0'),
    (config, 'spin_margin_ns', 2_000_000, '0 to the period'),
    (config, 'max_queued_motions', 0, '>= 1'),
    (config, 'stop_command', 'brake', 'one of hold, zero, nan, none'),
    (config, 'stop_row', None, 'the zero row of the effort topic (20 bytes)'),
    (config, 'realtime', {'priority': 0}, 'a Realtime'),
    (config, 'log_level', 'verbose', 'one of debug'),
    (lambda **c: Realtime(**dict(dict(priority=0), **c)), 'priority', 100, '0-99'),
    (lambda **c: Realtime(**c), 'lock_memory', 1, 'true or false'),
    (lambda **c: Realtime(**c), 'cpu_affinity', (0, -1), 'CPU numbers'),
    (lambda **c: dataclasses.replace(VALID[2], **c), 'id', 0, 'a command id > 0'),
    (lambda **c: dataclasses.replace(VALID[2], **c), 'deadline_ns', -5, 'CLOCK_MONOTONIC'),
    (lambda **c: dataclasses.replace(VALID[2], **c), 'count', 0, 'samples >= 1'),
    (lambda **c: dataclasses.replace(VALID[2], **c), 'requested_start', -1, 'or 0 for now'),
    (lambda **c: dataclasses.replace(VALID[2], **c), 'lead_ns', 1.5, 'ns >= 0'),
    (lambda **c: dataclasses.replace(VALID[3], **c), 'hold', ('text',), 'byte rows'),
    (lambda **c: dataclasses.replace(VALID[3], **c), 'q', ('1',), 'finite numbers'),
    (lambda **c: dataclasses.replace(VALID[4], **c), 'target', None, 'a command id > 0'),
    (lambda **c: Stop(**c), 'id', 7, '0'),
    (lambda **c: dataclasses.replace(VALID[6], **c), 't_start', 0, 'start stamp'),
    (lambda **c: dataclasses.replace(VALID[7], **c), 'reason', '', 'why a refused plan'),
    (lambda **c: dataclasses.replace(VALID[8], **c), 'reason', None, 'a string'),
    (lambda **c: dataclasses.replace(VALID[9], **c), 'state', 'withdrawn', 'running, in effect'),
    (lambda **c: dataclasses.replace(VALID[10], **c), 'reason', '', 'a reason'),
    (lambda **c: Stopping(**c), 'id', 1, '0'),
    (lambda **c: dataclasses.replace(VALID[12], **c), 'pid', 0, 'a process id'),
    (lambda **c: dataclasses.replace(VALID[13], **c), 'generation', -1, 'a command id >= 0'),
    (lambda **c: dataclasses.replace(VALID[14], **c), 'samples', 0, 'samples >= 1'),
    (lambda **c: dataclasses.replace(VALID[14], **c), 'last_ns', 1, 'at or after first_ns'),
    (lambda **c: dataclasses.replace(VALID[15], **c), 'count', -1, 'samples >= 0'),
    (lambda **c: dataclasses.replace(VALID[15], **c), 'at_ns', 0, 'a stamp (ns) > 0 with a stop'),
    (lambda **c: dataclasses.replace(VALID[17], **c), 'target_start', 5, 'else 0'),
    (lambda **c: dataclasses.replace(VALID[16], **c), 'reason', 'busy', 'why it was refused'),
    (lambda **c: dataclasses.replace(VALID[16], **c), 'withdrawn', -1, 'plans >= 0'),
]


@pytest.mark.parametrize('make, name, value, says', BAD,
                         ids=[f'{i}-{name}' for i, (_, name, _, _) in enumerate(BAD)])
def test_a_bad_field_is_one_line_naming_it_and_its_value(make, name, value, says):
    with pytest.raises(ProtocolError) as made:
        make(**{name: value})
    text = str(made.value)
    assert '\n' not in text and says in text, text
    if says.startswith('Topic.'):
        assert text.startswith('StreamConfig.topics: Topic.'), text
    else:
        assert f'.{name} {value!r}' in text, text


WIRE = [bad for bad in BAD if type(bad[0]()) in protocol.MESSAGES.values()][::3]


@pytest.mark.parametrize('make, name, value, says', WIRE, ids=[name for _, name, _, _ in WIRE])
def test_a_bad_field_off_the_wire_is_refused_as_when_made(make, name, value, says):
    good = make()
    kind, values = pickle.loads(encode(good))
    values[name] = value
    with pytest.raises(ProtocolError, match='^[^\n]*' + name):
        decode(pickle.dumps((kind, values)))


def test_what_is_not_a_message_is_refused_in_one_line():
    for data, says in ((b'', 'not a stream protocol message'),
                       (pickle.dumps(('Launch', {})), "kind 'Launch'"),
                       (pickle.dumps(('Stop', {'id': 0, 'extra': 1})), "unknown field 'extra'"),
                       (pickle.dumps(('Withdraw', {'id': 2})), 'target'),
                       # a class to call is never unpickled: only builtins travel
                       (pickle.dumps(('Stop', {'id': Topic('/a', JOINT, 1)})),
                        'not a builtin of the protocol')):
        with pytest.raises(ProtocolError, match=says) as refused:
            decode(data)
        assert '\n' not in str(refused.value)
    with pytest.raises(ProtocolError, match='not a stream protocol message: dict'):
        encode({'cmd': 'stop'})
