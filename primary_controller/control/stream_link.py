# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The controller's side of the stream process: start it, hand it plans, notice when it is gone.

The stream runs in a process of its own (`stream_process`), so that planning, answering a
service and rclpy's message conversions in the controller never hold the interpreter lock the
tick thread needs. The two talk over a Unix SOCK_SEQPACKET socket pair, one message of
`stream_protocol` per packet (its `encode`; file descriptors ride along with SCM_RIGHTS): a
plan's serialized rows are written by the controller into memfd files, one per topic, whose
descriptors are sent, so the stream maps the very pages the controller wrote (no copy, no name
to clean up; the memory is freed when the stream unmaps it). Counters and histograms come back
through a shared `StreamStatus` block, and events (what the stream holds, samples it skipped)
as messages on the same socket.

A command cannot outlive its answer: it carries an id and a deadline, the stream refuses it
after the deadline, and when no answer came the controller withdraws it (the withdrawal is
handled before the stream's next tick) and reports what the stream says of it; if the stream
says nothing, it is frozen, and will refuse or withdraw the command before it ticks again.

Stopping is bounded: a stream that does not answer the stop within STOP_ANSWER_S (frozen by
SIGSTOP, or starved) is resumed with SIGCONT, so that it takes the stop, drops the samples that
came due meanwhile (`StreamScheduler`'s lateness check before each write) and publishes its last
effort command; one that has not exited STOP_EXIT_S after that is killed. `stop_note` says so.

Python's multiprocessing offers none of this as one piece (its shared_memory needs names and a
resource tracker, its Connection no descriptor passing), hence these lines.
"""
import mmap
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np

from ..core.errors import PlanRejected
from .idle_effort import IdleEffortSlot
from .loopback import checked_stream_environment
from .stream import StreamStatus
from .stream_protocol import (Cut, CutReply, decode, encode, EVENTS, Plan, PlanReply,
                              ProtocolError, Ready, Refused, Reset, Stop, Stopping, Withdraw)

MAX_MESSAGE = 1 << 20
MAX_FDS = 8
READY_TIMEOUT_S = 60.0
REPLY_TIMEOUT_S = 2.0      # a command's deadline: the stream refuses it after that
REPLY_GRACE_S = 0.2        # then its answer (it was being handled) may still come this long
WITHDRAW_WAIT_S = 1.0      # the stream's answer to a withdrawal, if it runs at all
STOP_ANSWER_S = 0.1        # a stream that has not answered a stop by then is not answering
STOP_EXIT_S = 1.0          # it exits this long after its answer (or SIGCONT), or is killed


class StreamLost(RuntimeError):
    """The stream process is gone or does not answer."""


def send(sock, message, fds=()):
    """Send one `stream_protocol` message and the file descriptors fds over the socket."""
    socket.send_fds(sock, [encode(message)], list(fds))


def receive(sock):
    """
    Return (message, fds) of the next message; EOFError when the other side is gone.

    ProtocolError (its descriptors closed) when the packet is not a valid message.
    """
    data, fds, _, _ = socket.recv_fds(sock, MAX_MESSAGE, MAX_FDS)
    if not data:
        for fd in fds:
            os.close(fd)
        raise EOFError('the other end of the stream socket is closed')
    try:
        return decode(data), fds
    except ProtocolError:
        for fd in fds:
            os.close(fd)
        raise


class SharedRows:
    """
    count rows of size bytes in a memfd file: the controller writes `rows`, the stream maps it.

    close() once the descriptor was sent (the stream's mapping keeps the pages).
    """

    def __init__(self, count, size):
        self.count, self.size = count, size
        self.fd = os.memfd_create('primary_controller_plan', os.MFD_CLOEXEC)
        try:
            os.ftruncate(self.fd, max(count * size, 1))
            self._map = mmap.mmap(self.fd, max(count * size, 1))
        except OSError:
            os.close(self.fd)
            raise
        self.rows = np.frombuffer(self._map, np.uint8, count * size).reshape(count, size)

    def close(self):
        """Unmap and close the descriptor."""
        self.rows = None
        self._map.close()
        os.close(self.fd)


def _describe_exit(code):
    if code is None:
        return 'is not answering'
    if code < 0:
        import signal
        return f'was killed by {signal.Signals(-code).name}'
    return f'exited with code {code}'


class StreamLink:
    """
    Starts the stream process with config (a `StreamConfig`), then offers it plans and resets.

    on_lost(reason) is called once, from the reader thread, when the process ends unasked;
    on_event(event) for each event the stream sends (`stream_protocol.Held`, `Skipped`), from
    the reader thread. ready: the stream's start-up report as a dict (pid, realtime, warning).
    """

    def __init__(self, config, on_lost, on_event=None):
        self.on_lost = on_lost
        self.on_event = on_event or (lambda event: None)
        self.stopping = False
        self.stop_note = ''        # after stop(): what it had to do with a stream not answering
        self._last_command = config.stop_topic() is not None and config.stop_command != 'none'
        self._replies = {}
        self._next_id = 0
        self._cond = threading.Condition()
        self._commands = threading.Lock()   # one command (and its withdrawal) at a time
        self._gone = None
        self._stop_answered = False
        self.closed = False        # the stream's end of the socket closed: it ended or died
        # DDS on loopback only (control.loopback): a profile that could reach further is refused
        # before the process starts; cwd '/': no DEFAULT_FASTRTPS_PROFILES.xml of a working
        # directory is loaded beside it.
        env, refusal = checked_stream_environment(os.environ)
        if refusal:
            raise StreamLost(f'refusing to stream: {refusal}')
        self.sock, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        status_fd = os.memfd_create('primary_controller_status', os.MFD_CLOEXEC)
        os.ftruncate(status_fd, StreamStatus.size())
        self.status = StreamStatus(mmap.mmap(status_fd, StreamStatus.size()))
        blocks = [status_fd]
        self.idle_effort = None          # idle_effort measured_gravity: its `IdleEffortSlot`
        if config.idle_effort:
            row_size = config.row_sizes[config.stop_topic()]
            blocks.append(os.memfd_create('primary_controller_idle_effort', os.MFD_CLOEXEC))
            os.ftruncate(blocks[1], IdleEffortSlot.size(row_size))
            self.idle_effort = IdleEffortSlot(
                mmap.mmap(blocks[1], IdleEffortSlot.size(row_size)), row_size)
        try:
            self.process = subprocess.Popen(
                [sys.executable, '-m', 'primary_controller.ros.stream_process',
                 '--socket-fd', str(child.fileno())], pass_fds=[child.fileno()],
                env=env, cwd='/')
        finally:
            child.close()
        try:
            send(self.sock, config, blocks)
        finally:
            for fd in blocks:
                os.close(fd)
        self.sock.settimeout(READY_TIMEOUT_S)
        try:
            ready, _ = receive(self.sock)
            if isinstance(ready, Refused):       # it would not stream (DDS not on loopback)
                self.process.wait(READY_TIMEOUT_S)
                raise StreamLost(ready.reason)
            if not isinstance(ready, Ready):
                raise ProtocolError(f'{type(ready).__name__} instead of Ready')
        except (EOFError, OSError, ProtocolError) as exc:
            self.process.kill()
            code = self.process.wait()
            raise StreamLost(f'the stream process {_describe_exit(code)} while starting '
                             f'({exc})') from None
        self.ready = {'pid': ready.pid, 'realtime': ready.realtime, 'warning': ready.warning}
        self.sock.settimeout(None)
        self.pid = self.process.pid
        self._reader = threading.Thread(target=self._read, name='stream_link', daemon=True)
        self._reader.start()

    def _read(self):
        bad = None
        while True:
            try:
                message, fds = receive(self.sock)
            except (EOFError, OSError):
                self.closed = True
                break
            except ProtocolError as exc:      # a defect: the stream cannot be trusted
                bad = f'sent a bad message ({exc}): killed'
                self.process.kill()
                continue
            for fd in fds:
                os.close(fd)
            if isinstance(message, EVENTS):
                self.on_event(message)
                continue
            with self._cond:
                if isinstance(message, Stopping):
                    self._stop_answered = True
                else:
                    self._replies[message.id] = message
                self._cond.notify_all()
        try:
            code = self.process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            code = None
        with self._cond:
            self._gone = f'the stream process (pid {self.pid}) {bad or _describe_exit(code)}'
            self._cond.notify_all()
        if not self.stopping:
            self.on_lost(self._gone)

    def _send(self, kind, fds=(), deadline_s=None, **values):
        """Send a command of class kind (an id and, with deadline_s, a deadline); its id."""
        with self._cond:
            if self._gone:
                raise StreamLost(self._gone)
            self._next_id += 1
            deadline = (None if deadline_s is None
                        else time.monotonic_ns() + int(deadline_s * 1e9))
            send(self.sock, kind(id=self._next_id, deadline_ns=deadline, **values), fds)
            return self._next_id

    def _reply(self, command_id, timeout_s):
        """Return the reply to a command within timeout_s, or None; StreamLost if gone."""
        with self._cond:
            self._cond.wait_for(lambda: command_id in self._replies or self._gone, timeout_s)
            if command_id in self._replies:
                return self._replies.pop(command_id)
            if self._gone:
                raise StreamLost(self._gone)
            return None

    def request(self, kind, fds=(), timeout_s=REPLY_TIMEOUT_S, **values):
        """
        Send a command (class kind of `stream_protocol`, its fields) and return its reply.

        StreamLost when the process is gone or silent. No reply by the deadline: the command
        is withdrawn. The stream's answer to that decides: withdrawn, StreamLost; it took effect
        all the same ('running' or 'in effect'), the reply with `late` saying so; no answer
        either, StreamLost says that it was withdrawn. timeout_s: the command's deadline (and
        the longest wait for the withdrawal's answer).
        """
        with self._commands:
            command_id = self._send(kind, fds, timeout_s, **values)
            reply = self._reply(command_id, timeout_s + REPLY_GRACE_S)
            if reply is not None and not isinstance(reply, Refused):
                return reply
            if reply is not None:
                raise StreamLost(f'the stream process (pid {self.pid}) took the command too '
                                 f'late ({reply.reason})')
            withdrawal = self._send(Withdraw, target=command_id)
            answer = self._reply(withdrawal, min(WITHDRAW_WAIT_S, timeout_s))
            with self._cond:     # its own reply, sent before the stream read the withdrawal
                reply = self._replies.pop(command_id, None)
            silence = (f'the stream process (pid {self.pid}) did not answer in '
                       f'{timeout_s:g} s')
            if answer is None:
                raise StreamLost(f'{silence}; the command was withdrawn: the stream refuses or '
                                 'drops it before it ticks again')
            if answer.withdrawn or reply is None or isinstance(reply, Refused):
                raise StreamLost(f'{silence} ({answer.state}): withdrawn, no effect')
            return replace(reply, late=f'{silence}; it took effect ({answer.state})')

    def offer(self, rows, requested_start, lead_ns, hold, q_end):
        """
        Hand a plan over; return (its t_start ns, its command id) or raise PlanRejected.

        rows: `StreamRows.plan_rows`: rows[t] the `SharedRows` of topic t (unstamped), then,
        with the effort topic, the plan's G rows (the last command if the stream ends after a
        sample); all closed here. hold[t]: the bytes of the hold sample after the plan, which
        holds q_end (n,): the stream reports it (`Held`, with the command id as generation)
        once its first sample is out. requested_start: 0 ("start now", only when nothing is
        queued or running) or the start stamp (ns), at or after the end of the last accepted
        plan to be queued behind it (`stream.StreamScheduler.offer`). Several plans may be
        queued at once: each one's shared memory is freed when it is over (or withdrawn).
        """
        reply = self._rows_request(Plan, PlanReply, 'a plan', rows, count=rows[0].count,
                                   requested_start=int(requested_start), lead_ns=int(lead_ns),
                                   hold=tuple(hold), q=tuple(float(v) for v in q_end))
        if not reply.accepted:
            raise PlanRejected(reply.reason)
        return reply.t_start, reply.id

    def _rows_request(self, kind, answer, what, rows, timeout_s=REPLY_TIMEOUT_S, **values):
        """Send a command with rows (all closed here); its reply of class answer, PlanRejected."""
        try:
            reply = self.request(kind, [r.fd for r in rows], timeout_s, **values)
        except StreamLost as exc:
            raise PlanRejected(f'no stream: {exc}') from None
        finally:
            for r in rows:
                r.close()
        if not isinstance(reply, answer):
            raise PlanRejected(f'internal error: the stream answered {what} with {reply}')
        return reply

    def cut(self, rows, at_ns, target_start, hold, q_rest, timeout_s=REPLY_TIMEOUT_S):
        """
        Stop (`StreamScheduler.cut`); return (at ns or 0, plans withdrawn, command id).

        rows: the stop's `StreamRows.plan_rows` (all closed here), or None to withdraw every
        queued plan when nothing runs; hold[t] the sample holding q_rest after it; timeout_s:
        the command's deadline. PlanRejected with the stream's reason.
        """
        rows = rows or []
        reply = self._rows_request(Cut, CutReply, 'a stop', rows, timeout_s,
                                   count=rows[0].count if rows else 0, at_ns=int(at_ns),
                                   target_start=int(target_start), hold=tuple(hold),
                                   q=tuple(float(v) for v in q_rest))
        if reply.reason:
            raise PlanRejected(reply.reason)
        return reply.at, reply.withdrawn, reply.id

    def reset(self, hold, q, enable_effort=False, disable_effort=False):
        """
        Hold q (its sample's bytes hold[t]) from the next tick; return ('' or why not, id).

        enable_effort: the effort commands start with this hold (`StreamConfig.effort_enabled`);
        disable_effort: its first sample sends the last command instead, and they stop.
        """
        try:
            reply = self.request(Reset, hold=tuple(hold), q=tuple(float(v) for v in q),
                                 enable_effort=bool(enable_effort),
                                 disable_effort=bool(disable_effort))
        except StreamLost as exc:
            return f'no stream: {exc}', None
        return reply.reason, reply.id

    def stop(self, timeout=STOP_EXIT_S):
        """
        Stop the stream process and wait for it; return its exit code (bounded, see below).

        It answers the stop within STOP_ANSWER_S, else it is not answering: resumed (SIGCONT)
        so that it takes the stop; either way it is killed when it has not exited timeout s
        later. stop_note then says what was done ('' when it answered).
        """
        self.stopping = True
        try:
            send(self.sock, Stop())
        except OSError:
            pass
        with self._cond:
            answered = self._cond.wait_for(lambda: self._stop_answered or self.closed
                                           or self.process.poll() is not None, STOP_ANSWER_S)
        silent = None
        if not answered:
            last = self.status.last_tick_ns()
            silent = (f'the stream process (pid {self.pid}) was not answering the stop '
                      f'({STOP_ANSWER_S * 1e3:.0f} ms; its last tick '
                      f'{(time.monotonic_ns() - last) * 1e-6:.0f} ms ago)' if last else
                      f'the stream process (pid {self.pid}) was not answering the stop')
            try:
                os.kill(self.pid, signal.SIGCONT)   # stopped (SIGSTOP): take the stop now
            except ProcessLookupError:
                pass
        resumed = time.monotonic()
        try:
            self.process.wait(timeout=timeout)
            if silent:
                self.stop_note = (f'{silent}: resumed it (SIGCONT); it stopped '
                                  f'{(time.monotonic() - resumed) * 1e3:.0f} ms later'
                                  + (', its last effort command sent as it stopped'
                                     if self._last_command else ''))
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            what = silent or f'the stream process (pid {self.pid}) answered the stop'
            self.stop_note = (f'{what} and had not exited {timeout:g} s later: killed '
                              '(SIGKILL); its last effort command may not have gone out')
        self._reader.join(timeout=timeout)
        self.sock.close()
        return self.process.returncode
