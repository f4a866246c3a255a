# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The stream process: waits for deadlines and publishes pre-serialized samples, nothing else.

Started by the controller (`stream_link.StreamLink`) as
``python -m primary_controller.ros.stream_process --socket-fd N``; it is the ROS node
``<controller>_stream`` (``/primary_controller_stream`` by default) in the controller's
namespace and publishes the controller's stream topics under the names the controller resolved
(remappings included). One thread: it waits in select() on the controller's socket until the
next deadline (commands are handled between ticks), spins the last spin_margin_us, writes the
stamp into the row and publishes it (`stream.StreamScheduler`). SCHED_FIFO, mlockall and the
CPU set are asked for once (`realtime`). The process ignores SIGINT and SIGTERM, which the
controller receives too: it stops on the controller's "stop" or when the controller's end of
the socket closes (the controller died).

Everything it receives and sends is a message of `control.stream_protocol` (the start-up
`StreamConfig`, the commands, their answers and its events), checked on either side.

By default (PRIMARY_CONTROLLER_STREAM_TRANSPORT unset or udp_loopback; Fast DDS, discovery on
localhost as the project's rule asks; `shm` keeps rmw_fastrtps' own set-up) it runs with the
package's Fast DDS profile, UDPv4 on 127.0.0.1 without the shared-memory transport whose port open
held the stream when a reader joined (`control.loopback`, config/fastdds_stream_loopback.xml), and
proves it before its first sample: a socket of the process on any other address, and it refuses to
stream (one ERROR line; the controller says it and exits 1).

When it stops, it first answers the stop (`Stopping`: the controller that gets no answer in
time resumes a frozen stream with SIGCONT, then kills one that does not exit), then publishes
one last command on the effort command topic (the stream topic of type
std_msgs/Float64MultiArray, when configured), chosen by the config's `stop_command`:
'hold' (default) the holding torque G(q) of the last published sample, from the G rows each
plan carries (this process computes no dynamics); 'zero'; 'nan' (the config's `stop_row`);
'none' nothing. Joint states and dynamics get no extra sample.
"""
import argparse
import gc
import mmap
import os
import select
import signal
import socket
import sys
import time

from ..control.idle_effort import IdleEffortSlot
from ..control.loopback import loopback_refusal, PROVE_VARIABLE
from ..control.stream import Stream, StreamScheduler, StreamStatus
from ..control.stream_link import receive, send
from ..control.stream_protocol import (Cut, CutReply, Held, Plan, PlanReply, ProtocolError,
                                       Ready, Refused, Reset, ResetReply, Skipped, Stop,
                                       StreamConfig, Stopping, Withdraw, WithdrawReply)
from ..core.errors import PlanRejected
from ..stamps import format_ns
from .realtime import configure_realtime

LAST_COMMAND_ACK_S = 0.5    # how long the last command waits for its readers' acknowledgement


def _anonymous(data):
    """Return an anonymous mmap holding data (so that a slice of it is bytes)."""
    out = mmap.mmap(-1, max(len(data), 1))
    out[:len(data)] = data
    return out


def _hold_stream(hold, q, generation, sizes, stop_topic=None):
    """
    Return the hold Stream of rows hold[t] holding q, made by command generation.

    Its stop row is its own effort row (the holding torque G(q)).
    """
    buffers = [_anonymous(r) for r in hold]
    return Stream(buffers, list(sizes), q=tuple(q), generation=generation,
                  stop_rows=None if stop_topic is None else buffers[stop_topic])


def _plan_stream(plan, fds, sizes, stop_topic=None):
    """Return the Stream of a `Plan`: its topics' rows (fds), then (effort topic) its G rows."""
    buffers = []
    try:
        for fd, size in zip(fds, list(sizes) + ([sizes[stop_topic]] if stop_topic is not None
                                                else [])):
            buffers.append(mmap.mmap(fd, max(plan.count * size, 1)))
    finally:
        for fd in fds:
            os.close(fd)
    return Stream(buffers[:len(sizes)], list(sizes), plan.count, generation=plan.id,
                  hold=_hold_stream(plan.hold, plan.q, plan.id, sizes, stop_topic),
                  stop_rows=buffers[len(sizes)] if stop_topic is not None else None)


def _release(stream):
    """Unmap a plan's rows (its G rows too)."""
    for buffer in stream.buffers:
        buffer.close()
    if stream.stop_rows is not None:
        stream.stop_rows.close()


class EffortGate:
    """
    Whether the effort commands are published (an effort topic's publish, wrapped).

    On from the start (effort_enabled), or from the first sample of the hold a `Reset` with
    enable_effort made (`enabling`); off from the first sample of a hold a `Reset` with
    disable_effort made (`disabling`), which sends the last command instead (stop_command).
    With idle_effort measured_gravity, a hold sample's effort row is the slot's G(q_measured)
    while it is fresh (`control.idle_effort`), else the hold's own.
    """

    def __init__(self, on, publish, idle=None):
        self.on, self.enabling, self.disabling = on, None, None
        self.publish, self.scheduler = publish, None
        self.idle = idle        # idle_effort measured_gravity: the `IdleEffortSlot`, else None

    def __call__(self, row):
        """Publish an effort row when on (or it is the enabling hold's); True otherwise."""
        scheduler = self.scheduler
        if self.on and self.disabling is not None and scheduler.stream is self.disabling:
            self.on, self.disabling = False, None
            if scheduler.stop_command == 'none':
                return True
            return self.publish(row if scheduler.stop_command == 'hold' else scheduler.stop_row)
        if not self.on:
            if self.enabling is None or self.scheduler.stream is not self.enabling:
                return True
            self.on, self.enabling = True, None
        if self.idle is not None and scheduler.stream.is_hold:
            row = self.idle.row(time.monotonic_ns()) or row   # stale: the hold's own G row
        return self.publish(row)


class Commands:
    """
    Waits for a deadline or a command of the controller; handles the command.

    Every command carries an id and a deadline (CLOCK_MONOTONIC ns): one handled after its
    deadline is refused and changes nothing, so a command the controller gave up on cannot
    take effect later (the process was frozen with it in the socket). A plan or a reset the
    controller gave up on while it was being handled is withdrawn by a 'withdraw' command,
    which comes before any later tick: commands are always handled before the next tick.
    """

    def __init__(self, sock, scheduler, sizes, spin_margin_ns, logger, stop_topic=None,
                 gate=None):
        self.gate = gate                  # the effort commands' `EffortGate` (None: always on)
        self.sock = sock
        self.scheduler = scheduler
        self.sizes = sizes
        self.stop_topic = stop_topic      # the effort topic: a plan carries its G rows too
        self.spin_margin_ns = spin_margin_ns
        self.logger = logger
        self.taken = {}      # id -> the plan or reset hold a command queued (for a withdrawal)

    def wait_until(self, deadline):
        """Return True at the deadline, False after handling a command."""
        clock = time.time_ns
        while True:
            left = deadline - self.spin_margin_ns - clock()
            # Polled even when late, so that a stream behind its deadlines still takes commands.
            if select.select((self.sock,), (), (), max(left, 0) * 1e-9)[0]:
                self.handle()
                return False
            if left <= 0:
                break
        while clock() < deadline:   # the spin margin: a wake-up may come late
            pass
        return True

    def handle(self):
        """Handle one command: plan, reset, withdraw, stop; stop when the controller is gone."""
        try:
            command, fds = receive(self.sock)
        except (EOFError, OSError):
            self.logger.warning('the controller is gone: stopping the stream')
            self.scheduler.stop()
            return
        except ProtocolError as exc:      # the controller's bug: say it, take nothing
            self.logger.error(f'refused a command: {exc}')
            send(self.sock, Refused(None, f'internal error: {exc}', expired=False))
            return
        if isinstance(command, Stop):
            send(self.sock, Stopping())
            self.scheduler.stop()
            return
        if not isinstance(command, (Plan, Reset, Cut, Withdraw)):
            for fd in fds:
                os.close(fd)
            send(self.sock, Refused(getattr(command, 'id', None), 'internal error: '
                                    f'{type(command).__name__} is not a command', expired=False))
            return
        deadline = float('inf') if command.deadline_ns is None else command.deadline_ns
        late_ns = time.monotonic_ns() - deadline
        if late_ns > 0:
            for fd in fds:
                os.close(fd)
            reply = Refused(command.id, f'the command came {late_ns * 1e-6:.0f} ms after its '
                                        'deadline: not taken')
        elif isinstance(command, Plan):
            reply = self._plan(command, fds)
        elif isinstance(command, Cut):
            reply = self._cut(command, fds)
        elif isinstance(command, Reset):
            hold = _hold_stream(command.hold, command.q, command.id, self.sizes, self.stop_topic)
            reply = ResetReply(command.id, self.scheduler.reset(hold))
            if not reply.reason:
                self.taken = {command.id: hold}
                if self.gate is not None and command.enable_effort and not self.gate.on:
                    self.gate.enabling, self.gate.disabling = hold, None
                elif self.gate is not None and command.disable_effort and self.gate.on:
                    self.gate.disabling, self.gate.enabling = hold, None
        else:
            reply = WithdrawReply(command.id, *self._withdraw(command.target))
        send(self.sock, reply)

    def _plan(self, command, fds):
        """Queue a `Plan`; return its `PlanReply`."""
        expected = len(self.sizes) + (self.stop_topic is not None)
        if len(fds) != expected:      # the controller's bug: say it, take nothing
            for fd in fds:
                os.close(fd)
            what = 'one per topic' + (', then the G rows' if self.stop_topic is not None else '')
            return PlanReply(command.id, False, reason=f'internal error: the plan came with '
                                                       f'{len(fds)} row buffers, not {expected} '
                                                       f'({what})')
        plan = _plan_stream(command, fds, self.sizes, self.stop_topic)
        try:
            t_start = self.scheduler.offer(plan, command.requested_start, command.lead_ns)
        except PlanRejected as exc:
            _release(plan)
            return PlanReply(command.id, False, reason=str(exc))
        self.taken = {command.id: plan}
        return PlanReply(command.id, True, t_start)

    def _cut(self, command, fds):
        """Take a `Cut` (a stop); return its `CutReply`. A stop is not withdrawn once taken."""
        expected = (len(self.sizes) + (self.stop_topic is not None)) if command.count else 0
        if len(fds) != expected:      # the controller's bug: say it, take nothing
            for fd in fds:
                os.close(fd)
            return CutReply(command.id, reason=f'internal error: the stop came with {len(fds)} '
                                               f'row buffers, not {expected}')
        plan = _plan_stream(command, fds, self.sizes, self.stop_topic) if command.count else None
        try:
            at, withdrawn = self.scheduler.cut(plan, command.at_ns, command.target_start)
        except PlanRejected as exc:
            if plan is not None:
                _release(plan)
            return CutReply(command.id, reason=str(exc))
        self.taken = {command.id: 'cut'}
        return CutReply(command.id, at, withdrawn)

    def _withdraw(self, target):
        """Withdraw command target; return (True if it will have no effect, what it is now)."""
        taken = self.taken.pop(target, None)
        if taken is None:
            return True, 'not taken'
        if taken == 'cut':
            return False, 'in effect'
        if taken.is_hold:
            return (True, 'withdrawn') if self.scheduler.withdraw_reset(taken) else (
                False, 'in effect')
        if self.scheduler.withdraw(taken):
            return True, 'withdrawn'
        return False, 'running'


def _events(sock, logger):
    """Return on_hold, on_skip: tell the controller what the stream holds and what it skipped."""
    def tell(event):
        try:
            send(sock, event)
        except OSError:        # the controller is gone: the next command read ends the stream
            pass

    def on_hold(stream, stamp_ns):
        tell(Held(stream.q, stream.generation, stamp_ns))

    def on_skip(samples, late_ns, first_ns, last_ns):
        logger.warning(f'skipped {samples} samples after a stall of {late_ns * 1e-6:.0f} ms '
                       f'(stamps {format_ns(first_ns)} to {format_ns(last_ns)} s)')
        tell(Skipped(samples, late_ns, first_ns, last_ns))
    return on_hold, on_skip


def _publish_last_command(scheduler, publisher, topic, logger):
    """Publish the stream's last command on the effort topic (if any) and wait for its acks."""
    from rclpy.duration import Duration
    row = scheduler.last_command()
    if row is None:
        return
    what = {'hold': 'G(q) of the last published sample', 'zero': 'zeros',
            'nan': 'NaN'}[scheduler.stop_command]
    try:
        publisher.publish(row)
        publisher.wait_for_all_acked(Duration(seconds=LAST_COMMAND_ACK_S))
    except Exception as exc:  # noqa: B902 -- the context went down: nothing more to do
        logger.warning(f'the last command on {topic} ({what}) could not be sent: {exc}')
        return
    logger.info(f'stream stopped: last command on {topic}: {what} (stop_command '
                f'{scheduler.stop_command}; the last sample was stamped '
                f'{format_ns(scheduler.last_published_ns)} s)')


def run(sock, config, status_buffer, idle_fd=None):
    """Create the node and publishers of a `StreamConfig`, go real-time, tick until stopped."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from .messages import message_class
    rclpy.init(args=['--ros-args', '--log-level', config.log_level],
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(config.node_name, namespace=config.namespace,
                             start_parameter_services=False, use_global_arguments=False)
    logger = node.get_logger()
    try:
        publishers = []
        for topic in config.topics:
            qos = QoSProfile(depth=topic.depth, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST)
            publishers.append(node.create_publisher(message_class(topic.type_name), topic.name,
                                                    qos))
        if os.environ.get(PROVE_VARIABLE) == '1':     # the loopback profile: prove what it bound
            refusal = loopback_refusal()
            if refusal:
                logger.error(refusal)
                send(sock, Refused(None, refusal, expired=False))
                return
        stop_topic = config.stop_topic()
        sizes = config.row_sizes
        period_ns = config.period_ns
        hold = _hold_stream(config.hold, config.q, 0, sizes, stop_topic)
        on_hold, on_skip = _events(sock, logger)
        publish = [p.publish for p in publishers]
        gate = None
        if stop_topic is not None:
            idle = None
            if config.idle_effort:
                size = IdleEffortSlot.size(sizes[stop_topic])
                idle = IdleEffortSlot(mmap.mmap(idle_fd, size), sizes[stop_topic])
                os.close(idle_fd)
            gate = EffortGate(config.effort_enabled, publish[stop_topic], idle)
            publish[stop_topic] = gate
        scheduler = StreamScheduler(
            period_ns, hold, config.stamp_offsets, publish,
            released=_release, status=StreamStatus(status_buffer),
            max_late_periods=config.max_late_periods, on_hold=on_hold, on_skip=on_skip,
            max_queued_motions=config.max_queued_motions, stop_topic=stop_topic,
            stop_command=config.stop_command, stop_row=config.stop_row)
        realtime = config.realtime
        held, warning = configure_realtime(realtime.priority, realtime.lock_memory,
                                           list(realtime.cpu_affinity))
        if warning:
            logger.warning(warning)
        if gate is not None:
            gate.scheduler = scheduler
        commands = Commands(sock, scheduler, sizes, config.spin_margin_ns, logger, stop_topic,
                            gate)
        logger.info(f'streaming {", ".join(t.name for t in config.topics)} at '
                    f'{1e9 / period_ns:g} Hz ({held})')
        gc.collect()
        gc.freeze()      # nothing made from here on is cyclic: no collector pauses between ticks
        gc.disable()
        hold.anchor_ns = time.time_ns() + int(period_ns)
        send(sock, Ready(os.getpid(), held, warning or ''))
        try:
            scheduler.run(commands.wait_until)
        finally:       # stopped, or the controller went away (a reply's broken pipe)
            if gate is not None and not gate.on:
                logger.info('stream stopped: the effort commands were off (not active): no '
                            'last command')
            elif stop_topic is not None:
                _publish_last_command(scheduler, publishers[stop_topic],
                                      config.topics[stop_topic].name, logger)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    """Run the stream of the controller that started this process; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--socket-fd', type=int, required=True,
                        help='descriptor of the SOCK_SEQPACKET socket to the controller')
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sock = socket.socket(fileno=args.socket_fd)
    try:
        config, fds = receive(sock)
        if not isinstance(config, StreamConfig):
            raise ProtocolError(f'{type(config).__name__} instead of StreamConfig')
        if len(fds) != 1 + config.idle_effort:
            blocks = 'status' + ', idle effort' * config.idle_effort
            raise ProtocolError(f'{len(fds)} blocks beside StreamConfig, not '
                                f'{1 + config.idle_effort} ({blocks})')
    except (EOFError, OSError):
        return 1
    except ProtocolError as exc:      # one line: the controller reads the stream's stderr
        print(f'[stream_process] bad start-up configuration: {exc}', file=sys.stderr)
        return 2
    status_buffer = mmap.mmap(fds[0], StreamStatus.size())
    os.close(fds[0])
    try:
        run(sock, config, status_buffer, fds[1] if config.idle_effort else None)
    except (BrokenPipeError, ConnectionResetError):
        pass        # the controller is gone (e.g. Ctrl-C during start-up): as on end of file
    return 0


if __name__ == '__main__':
    sys.exit(main())
