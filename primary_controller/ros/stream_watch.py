# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's watch on its stream process: its end, its events, its stalls (a mixin).

Mixed into `controller_node.PrimaryController`, whose logger, /diagnostics publisher, stream
link (`stream`), `StreamHealth` (`health`), model and `stopping` event it uses: the watchdog
thread reads the stream's last tick every WATCH_PERIOD_S; no tick for longer than
stream_stall_s is an ERROR `<node>: stream` status at once, repeated every STALL_REPEAT_S while
it lasts, and a WARN with the stall count and the longest stall when ticks come back. The
stream process's events (what it holds, samples it skipped) and its unasked end are said here.
"""
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..control.stream_protocol import Held, Skipped
from ..stamps import format_ns
from .node_main import try_shutdown

WATCH_PERIOD_S = 0.01           # the watchdog reads the stream's last tick this often
STALL_REPEAT_S = 1.0            # while a stall lasts, its ERROR is repeated this often


class StreamWatch:
    """The stream-watching half of the controller node (see the module docstring)."""

    def _on_stream_lost(self, reason):
        """Report the unasked end of the stream process on /diagnostics and stop (exit 1)."""
        self.stream_failure = reason
        self.stopping.set()      # the watchdog: no stall to report of a process that is gone
        message = f'{reason}: no torque stream; the controller stops'
        self.get_logger().error(message)
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=f'{self.status_name}: stream',
                                  message=message, hardware_id=self.model.name)
        if self._publish_diag(status):
            try:
                self.pub_diag.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
            except Exception:  # noqa: B902 -- the context is shutting down already
                pass
        try_shutdown(self.context)

    def _publish_diag(self, *statuses):
        """
        Publish statuses on /diagnostics; return False when the context is down already.

        From the executor, the watchdog and the stream link's threads alike: once the stream
        process is lost the context goes down under them ("publisher's context is invalid"
        came out of the status timer as a task exception nobody retrieved).
        """
        if not self.context.ok():
            return False
        try:
            self.pub_diag.publish(DiagnosticArray(header=self._header_now(),
                                                  status=list(statuses)))
        except Exception:  # noqa: B902 -- RCLError, InvalidHandle: the context went down
            return False
        return True

    def _on_stream_event(self, event):
        """Take an event of the stream process (its reader thread): `Held`, `Skipped`."""
        if isinstance(event, Held):
            self.health.on_held(event.q, event.generation)
        elif isinstance(event, Skipped):
            self.health.on_skipped(event.samples)
            text = (f'skipped {event.samples} samples after a stall of '
                    f'{event.late_ns * 1e-6:.0f} ms (stamps {format_ns(event.first_ns)} to '
                    f'{format_ns(event.last_ns)})')
            self.get_logger().warning(text)
            self._stream_status(DiagnosticStatus.WARN, text, {
                'skipped_samples': event.samples, 'stall_ms': event.late_ns * 1e-6,
                'first_skipped_ns': event.first_ns, 'last_skipped_ns': event.last_ns})

    def _stream_status(self, level, message, values=None):
        """Publish a `<node>: stream` status on /diagnostics (no-op once the context is down)."""
        figures = dict(self.health.figures(), **(values or {}))
        status = DiagnosticStatus(
            level=level, name=f'{self.status_name}: stream', message=message,
            hardware_id=self.model.name,
            values=[KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                    for k, v in figures.items()])
        self._publish_diag(status)

    def _watch(self):
        """Watch the stream: a stall starts (ERROR at once, then every second) and ends (WARN)."""
        said = 0.0
        while not self.stopping.wait(WATCH_PERIOD_S):
            if self.stream.closed:      # gone, not stalled: _on_stream_lost says it
                return
            self.health.stall_ns = int(self.get_parameter('stream_stall_s').value * 1e9)
            now = time.monotonic_ns()
            report = self.health.check(now, self.stream.status.last_tick_ns())
            if report is not None and not report.started:
                text = (f'stream recovered after a stall of {report.duration_ns * 1e-6:.0f} ms '
                        f'({report.stalls} stalls so far, the longest '
                        f'{report.longest_ns * 1e-6:.0f} ms)')
                self.get_logger().warning(text)
                self._stream_status(DiagnosticStatus.WARN, text,
                                    {'stall_ms': report.duration_ns * 1e-6})
            try:
                self._say_changes()
            except Exception as exc:  # noqa: B902 -- the watchdog must go on (stalls)
                self.get_logger().error(f'watchdog: {exc}', throttle_duration_sec=1.0)
            stalled = self.stall_reason(now)
            if stalled and (report is not None or time.monotonic() - said >= STALL_REPEAT_S):
                said = time.monotonic()
                if report is not None:
                    self.get_logger().error(stalled)
                self._stream_status(DiagnosticStatus.ERROR, stalled)

    def _say_changes(self):
        """Say each change (WARN; INFO when back) of the idle effort and the measured state."""
        changes = (
            ('idle effort', self.idle_gravity and self.idle_gravity.change()),
            ('measured state', self.stale_watch and self.stale_watch.change(self.session.active)))
        for what, change in changes:
            if not change:
                continue
            level, text = change
            if level == 'warn':
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
            self._status(DiagnosticStatus.WARN if level == 'warn' else DiagnosticStatus.OK,
                         what, text)

    def stall_reason(self, now_ns=None):
        """Return 'stream stalled for N ms since T' while the stream stalls, else ''."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        stalled = self.health.stalled(now_ns)
        if not stalled:
            return ''
        since = time.time_ns() - (time.monotonic_ns() - now_ns) - stalled
        return (f'stream stalled for {stalled * 1e-6:.0f} ms since {format_ns(since)} s (no '
                f'tick for longer than stream_stall_s '
                f'{self.get_parameter("stream_stall_s").value:g} s)')
