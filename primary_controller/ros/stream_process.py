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

When it stops, it publishes one last command on the effort command topic (the stream topic of
type std_msgs/Float64MultiArray, when configured), chosen by the config's `stop_command`:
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

from ..control.stream import DEFAULT_MAX_QUEUED_MOTIONS, Stream, StreamScheduler, StreamStatus
from ..control.stream_link import receive, send
from ..core.errors import PlanRejected
from ..stamps import format_ns
from .realtime import configure_realtime

EFFORT_TYPE = 'std_msgs/msg/Float64MultiArray'   # the effort command topic's type
LAST_COMMAND_ACK_S = 0.5    # how long the last command waits for its readers' acknowledgement


def _anonymous(data):
    """Return an anonymous mmap holding data (so that a slice of it is bytes)."""
    out = mmap.mmap(-1, max(len(data), 1))
    out[:len(data)] = data
    return out


def _hold_stream(message, sizes, stop_topic=None):
    """
    Return the hold Stream of a command's 'hold' rows, 'q' and id (its generation).

    Its stop row is its own effort row (the holding torque G(q)).
    """
    buffers = [_anonymous(r) for r in message['hold']]
    return Stream(buffers, list(sizes), q=tuple(message.get('q', ())),
                  generation=message.get('id') or 0,
                  stop_rows=None if stop_topic is None else buffers[stop_topic])


def _plan_stream(message, fds, sizes, stop_topic=None):
    """Return the plan Stream of a command: its topics' rows, then (effort topic) its G rows."""
    buffers = []
    try:
        for fd, size in zip(fds, list(sizes) + ([sizes[stop_topic]] if stop_topic is not None
                                                else [])):
            buffers.append(mmap.mmap(fd, max(message['count'] * size, 1)))
    finally:
        for fd in fds:
            os.close(fd)
    return Stream(buffers[:len(sizes)], list(sizes), message['count'], generation=message['id'],
                  hold=_hold_stream(message, sizes, stop_topic),
                  stop_rows=buffers[len(sizes)] if stop_topic is not None else None)


def _release(stream):
    """Unmap a plan's rows (its G rows too)."""
    for buffer in stream.buffers:
        buffer.close()
    if stream.stop_rows is not None:
        stream.stop_rows.close()


class Commands:
    """
    Waits for a deadline or a command of the controller; handles the command.

    Every command carries an id and a deadline (CLOCK_MONOTONIC ns): one handled after its
    deadline is refused and changes nothing, so a command the controller gave up on cannot
    take effect later (the process was frozen with it in the socket). A plan or a reset the
    controller gave up on while it was being handled is withdrawn by a 'withdraw' command,
    which comes before any later tick: commands are always handled before the next tick.
    """

    def __init__(self, sock, scheduler, sizes, spin_margin_ns, logger, stop_topic=None):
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
            message, fds = receive(self.sock)
        except (EOFError, OSError):
            self.logger.warning('the controller is gone: stopping the stream')
            self.scheduler.stop()
            return
        command, reply = message.get('cmd'), {'id': message.get('id')}
        if command == 'stop':
            self.scheduler.stop()
            return
        late_ns = time.monotonic_ns() - message.get('deadline_ns', float('inf'))
        if late_ns > 0:
            for fd in fds:
                os.close(fd)
            reply.update(expired=True, reason=f'the command came {late_ns * 1e-6:.0f} ms after '
                                              'its deadline: not taken')
        elif command == 'plan':
            self._plan(message, fds, reply)
        elif command == 'reset':
            hold = _hold_stream(message, self.sizes, self.stop_topic)
            reply['reason'] = self.scheduler.reset(hold)
            if not reply['reason']:
                self.taken = {message['id']: hold}
        elif command == 'withdraw':
            reply['withdrawn'], reply['state'] = self._withdraw(message['target'])
        else:
            reply['error'] = f'unknown command {command!r}'
        send(self.sock, reply)

    def _plan(self, message, fds, reply):
        expected = len(self.sizes) + (self.stop_topic is not None)
        if len(fds) != expected:      # the controller's bug: say it, take nothing
            for fd in fds:
                os.close(fd)
            what = 'one per topic' + (', then the G rows' if self.stop_topic is not None else '')
            reply.update(accepted=False, reason=f'internal error: the plan came with {len(fds)} '
                                                f'row buffers, not {expected} ({what})')
            return
        plan = _plan_stream(message, fds, self.sizes, self.stop_topic)
        try:
            reply['t_start'] = self.scheduler.offer(plan, message['requested_start'],
                                                    message['lead_ns'])
            reply['accepted'] = True
            self.taken = {message['id']: plan}
        except PlanRejected as exc:
            _release(plan)
            reply.update(accepted=False, reason=str(exc))

    def _withdraw(self, target):
        """Withdraw command target; return (True if it will have no effect, what it is now)."""
        taken = self.taken.pop(target, None)
        if taken is None:
            return True, 'not taken'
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
        tell({'event': 'held', 'q': list(stream.q), 'generation': stream.generation,
              'stamp_ns': stamp_ns})

    def on_skip(samples, late_ns, first_ns, last_ns):
        logger.warning(f'skipped {samples} samples after a stall of {late_ns * 1e-6:.0f} ms '
                       f'(stamps {format_ns(first_ns)} to {format_ns(last_ns)} s)')
        tell({'event': 'skipped', 'samples': samples, 'late_ns': late_ns, 'first_ns': first_ns,
              'last_ns': last_ns})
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


def run(sock, config, status_buffer):
    """Create the node and publishers, apply the real-time settings, tick until stopped."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from .messages import message_class
    rclpy.init(args=['--ros-args', '--log-level', config.get('log_level', 'info')],
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(config['node_name'], namespace=config['namespace'],
                             start_parameter_services=False, use_global_arguments=False)
    logger = node.get_logger()
    try:
        publishers = []
        for name, type_name, depth in config['topics']:
            qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST)
            publishers.append(node.create_publisher(message_class(type_name), name, qos))
        types = [type_name for _, type_name, _ in config['topics']]
        stop_topic = types.index(EFFORT_TYPE) if EFFORT_TYPE in types else None
        sizes = config['row_sizes']
        period_ns = config['period_ns']
        hold = _hold_stream({'hold': config['hold'], 'q': config['q'], 'id': 0}, sizes,
                            stop_topic)
        on_hold, on_skip = _events(sock, logger)
        scheduler = StreamScheduler(
            period_ns, hold, config['stamp_offsets'], [p.publish for p in publishers],
            released=_release, status=StreamStatus(status_buffer),
            max_late_periods=config['max_late_periods'], on_hold=on_hold, on_skip=on_skip,
            max_queued_motions=config.get('max_queued_motions', DEFAULT_MAX_QUEUED_MOTIONS),
            stop_topic=stop_topic, stop_command=config.get('stop_command', 'hold'),
            stop_row=config.get('stop_row'))
        realtime = config['realtime']
        held, warning = configure_realtime(realtime['priority'], realtime['lock_memory'],
                                           realtime['cpu_affinity'])
        if warning:
            logger.warning(warning)
        commands = Commands(sock, scheduler, sizes, config['spin_margin_ns'], logger,
                            stop_topic)
        logger.info(f'streaming {", ".join(n for n, _, _ in config["topics"])} at '
                    f'{1e9 / period_ns:g} Hz ({held})')
        gc.collect()
        gc.freeze()      # nothing made from here on is cyclic: no collector pauses between ticks
        gc.disable()
        hold.anchor_ns = time.time_ns() + int(period_ns)
        send(sock, {'id': None, 'ready': True, 'pid': os.getpid(), 'realtime': held,
                    'warning': warning})
        try:
            scheduler.run(commands.wait_until)
        finally:       # stopped, or the controller went away (a reply's broken pipe)
            if stop_topic is not None:
                _publish_last_command(scheduler, publishers[stop_topic],
                                      config['topics'][stop_topic][0], logger)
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
    except (EOFError, OSError):
        return 1
    status_buffer = mmap.mmap(fds[0], StreamStatus.size())
    os.close(fds[0])
    try:
        run(sock, config, status_buffer)
    except (BrokenPipeError, ConnectionResetError):
        pass        # the controller is gone (e.g. Ctrl-C during start-up): as on end of file
    return 0


if __name__ == '__main__':
    sys.exit(main())
