# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Subscriptions that a thread of the node takes from, not an executor: the group and the loop.

A node that takes its data in batches on a thread of its own (the recorder, the plant) puts
those subscriptions, and their QoS event handlers, in a `TakenGroup`: no executor waits on
them or runs them. The events must stay out too: rmw_fastrtps reports a subscription's event
as ready whenever data is queued on its reader, so an executor that waited on them would
return at once with nothing to take and spin (the recorder spent 97 % of a core so at the
1 kHz stream). `TakeLoop` is that thread, one for both nodes: it wakes every period (at once
again while a backlog remains), runs the node's step (which takes with `take_queued`), and
polls the subscriptions' event handlers itself once a second (`poll_events`: message lost,
incompatible QoS, ... whose callbacks would never run otherwise).
"""
import threading
import time

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle

EVENTS_PERIOD_S = 1.0   # the QoS events are polled this often (their counts add up meanwhile)


class TakenGroup(CallbackGroup):
    """Callback group that no executor waits on or runs: a thread of the node takes."""

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def take_queued(subscription, max_count, raw=False, last=None):
    """
    Take up to max_count queued messages of a subscription: [(message, info)], oldest first.

    raw: the serialized bytes (else messages of its type); info: rmw's message info (a dict:
    received_timestamp, source_timestamp, publication_sequence_number, ...); last(info) -> True
    ends the take after that message. None when the subscription is being destroyed.
    """
    handle, cls = subscription.handle, subscription.msg_type
    take = handle.take_message
    taken = []
    try:
        with handle:   # as rclpy's executor takes messages
            while len(taken) < max_count:
                item = take(cls, raw)
                if item is None:
                    break
                taken.append(item)
                if last is not None and last(item[1]):
                    break
    except InvalidHandle:
        return None
    return taken


def _changed(status):
    """Return True if an rmw event status reports a change (a *_change count not zero)."""
    return any(getattr(status, name) for name in dir(status) if name.endswith('_change'))


def poll_events(subscriptions):
    """
    Take the QoS events of the subscriptions; call each handler whose status changed.

    rclpy's EventHandler takes only after a wait set said it is ready, and no wait set holds a
    `TakenGroup`'s handlers: it is told so. A status whose counts did not change
    (total_count_change, current_count_change, ... all 0) calls nothing.
    """
    for subscription in subscriptions:
        for handler in subscription.event_handlers:
            handler._ready_to_take_data = True
            try:
                status = handler.take_data()
            except InvalidHandle:   # the subscription is being destroyed
                continue
            if status is not None and _changed(status):
                handler.callback(status)


class QueueLag:
    """
    How long taken samples waited since they were sent: a WARN above warn_s, an INFO under half.

    The INFO says the longest wait of the episode. A node whose take thread does not get the
    CPU it needs falls behind its input: what it publishes is right but late, and once the
    queue (the subscription's depth) overflows, samples are lost. update() gets the oldest
    sample of a batch's send time (rmw's source_timestamp, ns, the publisher's system clock: the
    wait includes the time the whole process was held, which received_timestamp does not) and
    now (ns, this machine's system clock).
    """

    def __init__(self, what, warn_s=0.1):
        self.what, self.warn_ns = what, int(warn_s * 1e9)
        self.behind, self.longest_ns = False, 0

    def update(self, sent_ns, now_ns):
        """Return ('warn' | 'info', text) when the wait crosses a bound, else None."""
        lag_ns = now_ns - sent_ns
        if self.behind:
            self.longest_ns = max(self.longest_ns, lag_ns)
            if lag_ns < self.warn_ns // 2:
                self.behind = False
                return 'info', (f'{self.what} caught up (the longest wait was '
                                f'{self.longest_ns * 1e-9:.3f} s)')
        elif lag_ns > self.warn_ns:
            self.behind, self.longest_ns = True, lag_ns
            return 'warn', (f'{self.what} fell behind: samples waited {lag_ns * 1e-9:.3f} s '
                            'since they were sent (the node does not get the CPU it needs); '
                            'what it publishes is late, and samples are lost once its queue is '
                            'full')
        return None


class TakeLoop:
    """
    The take thread: step() every period_s, at once again while it returns True (a backlog).

    Every events_period_s the QoS events of subscriptions() are polled (`poll_events`, on this
    thread). An exception of a step or an event callback ends the thread and is handed to
    failed(exc). stop() ends it after the step under way; finish() (called by a step) ends it
    after that step.
    """

    def __init__(self, name, period_s, step, failed, subscriptions=tuple,
                 events_period_s=EVENTS_PERIOD_S, monotonic=time.monotonic):
        self.period_s = period_s
        self._step, self._failed, self._subscriptions = step, failed, subscriptions
        self._events_period_s = events_period_s
        self._monotonic = monotonic
        self._wake = threading.Event()
        self.stop_requested = False
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        """Start the thread."""
        self.thread.start()

    def wake(self):
        """Make the thread step now instead of at the end of its period."""
        self._wake.set()

    def finish(self):
        """End the thread after the step under way (called from a step)."""
        self.stop_requested = True

    def stop(self, timeout=5.0):
        """End the thread after the step under way; wait up to timeout s; True if it ended."""
        self.stop_requested = True
        self._wake.set()
        return self.join(timeout)

    def join(self, timeout):
        """Wait up to timeout s for the thread to end (not from itself); True if it ended."""
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.thread.join(timeout)
        return not self.thread.is_alive()

    def _run(self):
        next_events = self._monotonic() + self._events_period_s
        try:
            while not self.stop_requested:
                more = self._step()
                now = self._monotonic()
                if now >= next_events:
                    poll_events(self._subscriptions())
                    next_events = now + self._events_period_s
                if not more and not self.stop_requested:
                    self._wake.wait(self.period_s)
                    self._wake.clear()
        except Exception as exc:  # noqa: B902 -- the node says it (and ends, or not at a stop)
            self._failed(exc)
