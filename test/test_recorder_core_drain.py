# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The recorder's core without DDS (recorder_rig.Rig): backlogs in order, the stop drain."""
from recorder_rig import JOINT_STATE, joint_state, MS, PREFIX, read_bag, Rig, STRING, string, T0


def test_backlogs_are_written_in_received_order_across_batches(tmp_path):
    rig = Rig(tmp_path, per_run=False, take_batch=100)
    a, b = rig.add('/joint_states', JOINT_STATE), rig.add('/robot_description', STRING)
    for k in range(600):        # uneven backlogs: a has 400, b 200, interleaved in time
        rig.now = T0 + k * 10_000
        rig.receive(a if k % 3 else b, joint_state(rig.now))
    rig.now += 10 * MS
    steps = 1
    while rig.recorder.step():
        steps += 1
    rig.recorder.close_all('the recorder was stopped')
    messages, _ = read_bag(tmp_path / rig.closed[0])
    assert steps >= 4
    assert [log for _, log, _ in messages] == sorted(log for _, log, _ in messages)
    assert len(messages) == 600 and len({log for _, log, _ in messages}) == 600


def test_the_stop_drain_writes_what_came_before_it_and_counts_what_it_could_not(tmp_path):
    # Caught up: what was received before the stop is written, nothing after it.
    (tmp_path / 'a').mkdir()
    rig = Rig(tmp_path / 'a', per_run=False)
    js = rig.add('/joint_states', JOINT_STATE)
    stop_ns = rig.now + 50 * MS
    for k in range(100):
        rig.receive(js, joint_state(0), T0 + k * MS)
    rig.recorder.drain(stop_ns)
    rig.recorder.close_all('the recorder was stopped')
    messages, custom = read_bag(tmp_path / 'a' / rig.closed[0])
    assert len(messages) == 50 and rig.recorder.drain_cut_short is None
    assert PREFIX + 'messages_not_written_at_stop' not in custom
    # A second signal: nothing more is written; the carried and queued ones are counted.
    (tmp_path / 'b').mkdir()
    rig = Rig(tmp_path / 'b', per_run=False)
    js, desc = rig.add('/joint_states', JOINT_STATE), rig.add('/robot_description', STRING)
    rig.receive(js, joint_state(0), T0 - MS)
    rig.receive(js, joint_state(0), T0 + 5 * MS)      # later than the step's limit: carried
    rig.receive(js, joint_state(0), T0 + 6 * MS)
    rig.receive(desc, string('x'), T0 + 7 * MS)
    rig.receive(desc, string('x'), T0 + 90 * MS)       # after the stop
    rig.now = T0 + 3 * MS              # the step's limit: T0 + 1 ms
    rig.recorder.step()
    rig.recorder.give_up()
    rig.recorder.drain(T0 + 50 * MS)
    assert rig.recorder.drain_cut_short == 3 and not rig.said('ERROR', '')
    rig.recorder.close_all('the recorder was stopped')
    messages, custom = read_bag(tmp_path / 'b' / rig.closed[0])
    assert len(messages) == 1 and custom[PREFIX + 'messages_not_written_at_stop'] == '3'
    # Queues that are not worked off within DRAIN_TIMEOUT_S: counted and logged.
    (tmp_path / 'c').mkdir()
    rig = Rig(tmp_path / 'c', per_run=False, queue_depth=50, take_batch=10)
    js = rig.add('/joint_states', JOINT_STATE)
    rig.queues[js] = Endless(js, T0)     # ever more messages received before the stop
    rig.tick_s = 0.1                     # each look at the clock: 0.1 s later
    rig.recorder.drain(T0 + 10**12)
    assert rig.recorder.drain_cut_short == 51     # a queue_depth + 1 are taken to count them
    (line,) = rig.said('ERROR', 'received before the stop were not written')
    assert line == ('51 messages received before the stop were not written: the queues were '
                    'not worked off within 2 s')
    assert 2.0 <= rig.monotonic < 2.5


class Endless:
    """A queue that always holds one more message (received 1 us after the last)."""

    def __init__(self, topic, t_ns):
        self.topic, self.t_ns, self.sequence = topic, t_ns, 0

    def __bool__(self):
        return True

    def popleft(self):
        self.t_ns += 1000
        self.sequence += 1
        return (self.t_ns, self.topic, joint_state(self.t_ns), self.t_ns, self.sequence)
