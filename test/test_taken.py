# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The shared take thread (ros/taken.py) without DDS: its steps, its event polling, its failures.

`TakeLoop` runs a step every period and at once again while the step says a backlog remains,
polls the QoS event handlers of the subscriptions it is given (a callback only when a count
changed), hands an exception to its failure callback and stops on request.
"""
import threading
import time
from types import SimpleNamespace

from primary_controller.ros.taken import poll_events, TakeLoop


class Handler:
    """An rclpy EventHandler's surface: take_data only once told it is ready."""

    def __init__(self, statuses):
        self.statuses = list(statuses)
        self.called = []
        self._ready_to_take_data = False

    def take_data(self):
        """Return the next status if ready (as rclpy's), else None."""
        if not self._ready_to_take_data or not self.statuses:
            return None
        self._ready_to_take_data = False
        return self.statuses.pop(0)

    def callback(self, status):
        """Record the status."""
        self.called.append(status)


def status(**counts):
    return SimpleNamespace(**counts)


def test_poll_events_calls_back_only_when_a_count_changed():
    lost = Handler([status(total_count=3, total_count_change=3),
                    status(total_count=3, total_count_change=0)])
    matched = Handler([status(current_count=1, current_count_change=1, total_count=1,
                              total_count_change=0)])
    subscription = SimpleNamespace(event_handlers=[lost, matched])
    for _ in range(3):
        poll_events([subscription])
    assert [s.total_count_change for s in lost.called] == [3]
    assert [s.current_count_change for s in matched.called] == [1]


def test_the_loop_steps_at_once_while_a_backlog_remains_and_stops_on_request():
    steps, backlog = [], [3]
    done = threading.Event()

    def step():
        steps.append(time.monotonic())
        if len(steps) == 6:
            done.set()
        if backlog[0]:
            backlog[0] -= 1
            return True
        return False
    events = Handler([status(total_count=1, total_count_change=1)])
    loop = TakeLoop('test_take', 0.05, step, failed=None,
                    subscriptions=lambda: [SimpleNamespace(event_handlers=[events])],
                    events_period_s=0.0)
    loop.start()
    assert done.wait(5.0)
    assert loop.stop(5.0) and not loop.thread.is_alive()
    gaps = [b - a for a, b in zip(steps, steps[1:])]
    assert max(gaps[:3]) < 0.04 <= min(gaps[3:5])   # a backlog at once, then every period
    assert len(events.called) == 1


def test_an_exception_of_a_step_is_a_failure_and_ends_the_thread():
    failures = []

    def step():
        raise RuntimeError('broken')
    loop = TakeLoop('test_take', 0.01, step, failures.append)
    loop.start()
    assert loop.join(5.0)
    assert [str(f) for f in failures] == ['broken']


def test_finish_from_a_step_ends_the_thread_after_it():
    calls = []
    loop = None

    def step():
        calls.append(1)
        loop.finish()
        return True
    loop = TakeLoop('test_take', 0.01, step, failed=None)
    loop.start()
    assert loop.join(5.0) and calls == [1]


def test_queue_lag_warns_once_when_behind_and_says_when_caught_up():
    """One WARN above warn_s, nothing while it lasts, one INFO under half with the longest."""
    from primary_controller.ros.taken import QueueLag
    lag = QueueLag('the plant', warn_s=0.1)
    ms = 1_000_000
    nows = (50 * ms, 100 * ms, 101 * ms, 400 * ms, 60 * ms, 49 * ms, 49 * ms, 150 * ms)
    said = [lag.update(0, now) for now in nows]
    assert said[0] is None and said[1] is None        # at the bound: not yet
    assert said[2][0] == 'warn' and said[2][1].startswith(
        'the plant fell behind: samples waited 0.101 s since they were sent'), said[2]
    assert said[3] is None and said[4] is None        # behind, still above half the bound
    assert said[5] == ('info', 'the plant caught up (the longest wait was 0.400 s)')
    assert said[6] is None                            # caught up: said once
    assert said[7][0] == 'warn'                       # a new episode
