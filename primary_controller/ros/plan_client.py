# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
plan_trajectory: call ~/plan_trajectory from the command line (for users without ros2cli).

    plan_trajectory --start X Y [Z] --goal X Y [Z] --duration D
                    [--then X Y [Z] --duration D [--dwell S]]... [--namespace /left]
    plan_trajectory --start X Y [Z] --waypoints FILE.yaml

One motion, or a sequence of them sent one after another to run back to back (queued motions,
docs/interfaces.md). The first motion is --start -> --goal in --duration D s, starting now.
Each --then opens the next motion: a line from the previous goal to its X Y [Z], in the
--duration D that follows it (required, once), after holding the previous goal still for the
--dwell S that follows it (optional, once, default 0). --waypoints FILE.yaml gives the motions
after --start instead: a YAML list of {goal: [x, y(, z)], duration: s, dwell: s}, dwell
optional (default 0; the first motion has none). Motion k + 1 starts at motion k's end stamp
(its last sample, the answer's last pose) + the dwell rounded to whole periods of the
controller's rate_hz (its ~/model_parameters), on the sample grid.

Prints one line per motion: 'accepted: N samples, t_start = ..., t_end = ...', 'rejected:
<reason>' (the controller's), and 'not sent: ...' for those after a rejection. Exit codes: 0
every motion accepted; 1 one was rejected (the first rejection stops the sequence; the motions
accepted before it stay queued); 2 no service, no answer, or a bad command line or waypoints
file (one line naming the option or field and the value).
"""
import argparse
import math
import re
import sys
import time
from dataclasses import dataclass

from nav_msgs.srv import GetPlan

from ..core.trajectory import sample_count
from ..stamps import format_ns
from .messages import stamp_ns, time_msg

SERVICE = '/primary_controller/plan_trajectory'
GLOBAL_OPTIONS = ('--namespace', '--service', '--frame', '--timeout')
FIRST_ONLY = GLOBAL_OPTIONS + ('--start', '--goal', '--waypoints')   # refused after a --then
WAYPOINT_KEYS = ('goal', 'duration', 'dwell')
MAX_SECONDS = 2.0 ** 31


class CommandLineError(Exception):
    """A bad command line or waypoints file: one line naming the option or field and value."""


@dataclass(frozen=True)
class Motion:
    """One motion of a sequence: the line to goal (m) in duration s, after dwell s."""

    goal: tuple
    duration: float
    dwell: float = 0.0


def build_request(start, goal, duration, frame_id='', start_ns=0):
    """
    Return the GetPlan request for a line start -> goal (m) in duration (s).

    start_ns = 0 means "start now"; otherwise the start time (ROS time, ns). Orientations are
    left all-zero: for chains with 6+ joints that means "the current one, kept to the goal".
    """
    request = GetPlan.Request()
    for pose, xyz in ((request.start, start), (request.goal, goal)):
        xyz = list(xyz) + [0.0] * (3 - len(xyz))
        pose.header.frame_id = frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, xyz)
        o = pose.pose.orientation
        o.x = o.y = o.z = o.w = 0.0
    goal_ns = start_ns + int(round(duration * 1e9))
    request.start.header.stamp = time_msg(start_ns)
    request.goal.header.stamp = time_msg(goal_ns)
    return request


def periods(seconds, rate_hz):
    """Return the whole number of periods of rate_hz closest to seconds, as the controller."""
    return sample_count(seconds, rate_hz) - 1


def next_start_ns(end_ns, dwell_s, rate_hz):
    """
    Return the start stamp (ns) of the motion after one ending at end_ns (its last sample).

    end_ns + the dwell rounded to whole periods: on the grid end + round(k 1e9 / rate_hz) on
    which the stream holds the previous goal (docs/interfaces.md, the seam rule).
    """
    return end_ns + int(round(periods(dwell_s, rate_hz) * 1e9 / rate_hz))


class _Once(argparse.Action):
    """Store an option's value, refusing a second one (which of two would be meant?)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if getattr(namespace, self.dest) is not None:
            raise CommandLineError(f'{option_string} given twice for {parser.what}')
        setattr(namespace, self.dest, values)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (CommandLineError), not usage and exit."""

    what = 'the first motion'
    prefix = ''

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse takes '-7.42545e-17' (as the start-up log prints positions) for an option: it
        # recognises negative numbers without exponents only. Every float is a value here.
        self._negative_number_matcher = re.compile(
            r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$', re.IGNORECASE)

    def error(self, message):
        """Raise CommandLineError(message) (argparse would print usage and exit 2)."""
        raise CommandLineError(self.prefix + message)


def build_parser():
    """Return the command line parser of plan_trajectory (the part before any --then)."""
    p = _Parser(prog='plan_trajectory', description=__doc__.split('\n\n')[0],
                epilog='Sequences: see the module docstring (pydoc '
                'primary_controller.ros.plan_client) or the README.')
    p.add_argument('--start', nargs='+', type=float, required=True, metavar='X', action=_Once,
                   help='start position X Y [Z] in the base frame, m')
    p.add_argument('--goal', nargs='+', type=float, metavar='X', action=_Once,
                   help='goal position X Y [Z] in the base frame, m')
    p.add_argument('--duration', type=float, action=_Once, help='duration t_f, s')
    p.add_argument('--dwell', type=float, action=_Once, help=argparse.SUPPRESS)
    p.add_argument('--then', nargs='+', type=float, metavar='X',
                   help='X Y [Z] --duration D [--dwell S]: one more motion, from the previous '
                   'goal, after holding it still for S s (repeat for more)')
    p.add_argument('--waypoints', metavar='FILE', action=_Once,
                   help='YAML list of {goal: [x, y(, z)], duration: s, dwell: s}: the motions '
                   'after --start (instead of --goal, --duration, --then)')
    p.add_argument('--frame', default=None, action=_Once,
                   help="frame id of every pose (default '': base)")
    p.add_argument('--namespace', default=None, action=_Once,
                   help="the controller's namespace, e.g. /left (default: the root)")
    p.add_argument('--service', default=None, action=_Once,
                   help=f'full service name (default NAMESPACE{SERVICE})')
    p.add_argument('--timeout', type=float, default=None, action=_Once,
                   help='seconds to wait for the service and each answer (default 10)')
    return p


def _then_parser(k):
    p = _Parser(prog=f'plan_trajectory --then (motion {k})', add_help=False)
    p.what = f'motion {k}'
    p.prefix = f'--then (motion {k}): '
    p.add_argument('position', nargs='+', type=float)
    p.add_argument('--duration', type=float, action=_Once)
    p.add_argument('--dwell', type=float, action=_Once)
    return p


def _check_position(what, values):
    if len(values) not in (2, 3):
        raise CommandLineError(f'{what} takes X Y [Z], got {values}')
    if not all(math.isfinite(v) for v in values):
        raise CommandLineError(f'{what} = {values}: not finite')
    return tuple(values)


def _check_seconds(what, value, zero=False):
    low = 0.0 <= value if zero else 0.0 < value
    if not (math.isfinite(value) and low and value < MAX_SECONDS):
        bounds = '[0, 2^31)' if zero else '(0, 2^31)'
        raise CommandLineError(f'{what} must be a number of seconds in {bounds}, got {value}')
    return float(value)


def parse_command_line(argv):
    """
    Return (args, motions) of plan_trajectory's own arguments; raise CommandLineError.

    args: the parsed options before the first --then (start, frame, namespace, service,
    timeout filled with their defaults); motions: the `Motion`s in order.
    """
    groups, cut = [], 0
    for i, token in enumerate(argv + ['--then']):
        if token == '--then':
            groups.append(argv[cut:i])
            cut = i + 1
    args = build_parser().parse_args(groups[0])
    if args.then is not None:   # '--then=X' or an abbreviation: not where the groups were cut
        raise CommandLineError('write --then in full, followed by its X Y [Z] with spaces')
    args.start = _check_position('--start', args.start)
    if args.dwell is not None:
        raise CommandLineError(f'--dwell {args.dwell:g} before the first --then: a dwell is '
                               'held before a --then motion; the first motion starts now')
    if args.waypoints is not None:
        given = [name for name in ('goal', 'duration') if getattr(args, name) is not None]
        if given or len(groups) > 1:
            clash = '--then' if len(groups) > 1 else f'--{given[0]}'
            raise CommandLineError(f'--waypoints {args.waypoints} gives every motion after '
                                   f'--start: no {clash} with it')
        motions = read_waypoints(args.waypoints)
    else:
        for name in ('goal', 'duration'):
            if getattr(args, name) is None:
                raise CommandLineError(f'--{name} missing (or --waypoints FILE)')
        motions = [Motion(_check_position('--goal', args.goal),
                          _check_seconds('--duration', args.duration))]
    for k, tokens in enumerate(groups[1:], start=2):
        clash = [t for t in tokens if t.split('=', 1)[0] in FIRST_ONLY]
        if clash:
            raise CommandLineError(f'{clash[0]} after --then (motion {k}): give --start, '
                                   '--goal and the options of the whole sequence (--namespace, '
                                   '--service, --frame, --timeout) before the first --then')
        if not tokens or tokens[0].startswith('--') and not _is_number(tokens[0]):
            raise CommandLineError(f'--then (motion {k}) takes X Y [Z] first, then --duration '
                                   'D [--dwell S]')
        then = _then_parser(k).parse_args(tokens)
        what = f'--then (motion {k})'
        position = _check_position(what, then.position)
        if then.duration is None:
            raise CommandLineError(f'{what} {" ".join(map(_g, position))}: --duration missing '
                                   '(each --then takes its own --duration D [--dwell S])')
        motions.append(Motion(position, _check_seconds(f'{what} --duration', then.duration),
                              _check_seconds(f'{what} --dwell', then.dwell or 0.0, zero=True)))
    args.frame = args.frame or ''
    args.namespace = args.namespace or ''
    args.timeout = 10.0 if args.timeout is None else args.timeout
    if not (math.isfinite(args.timeout) and args.timeout > 0.0):
        raise CommandLineError(f'--timeout must be a number of seconds > 0, got {args.timeout}')
    if args.namespace.strip('/'):
        _check_name('--namespace', args.namespace, '/' + args.namespace.strip('/'), 'namespace')
    if args.service is None:
        args.service = '/' + '/'.join(p for p in (args.namespace.strip('/'), SERVICE[1:]) if p)
    else:
        args.service = _check_name('--service', args.service, args.service, 'service name')
    return args, motions


def _check_name(option, given, name, kind):
    """
    Return name (a namespace, or a service name made absolute); raise CommandLineError.

    rclpy refuses a bad one when the client is made, as a traceback
    (InvalidTopicNameException): said here in one line, with the character it stops at.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    if kind == 'namespace':
        problem = _rclpy.rclpy_get_validation_error_for_namespace(name)
    else:
        problem = _rclpy.rclpy_get_validation_error_for_topic_name(name)
        try:
            if problem is None:
                name = _rclpy.rclpy_expand_topic_name(name, 'plan_trajectory_client', '/')
                problem = _rclpy.rclpy_get_validation_error_for_full_topic_name(name)
        except ValueError as err:      # a substitution ROS does not know: '{x}'
            problem = (str(err).split(', at ')[0].split(': ', 1)[-1], None)
    if problem:
        text, at = problem
        text = text.replace('topic name', kind)
        where = (f' (at {name[at]!r}, character {at + 1} of {name!r})'
                 if at is not None and at < len(name) else '')
        raise CommandLineError(f'{option} {given}: {text}{where}')
    return name


def _is_number(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


def _g(value):
    return f'{value:g}'


def read_waypoints(path):
    """Return the `Motion`s of a waypoints file; raise CommandLineError naming the field."""
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            entries = yaml.safe_load(f)
    except OSError as exc:
        raise CommandLineError(f'cannot read --waypoints {path}: {exc.strerror or exc}') from None
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0]
        raise CommandLineError(f'--waypoints {path}: not YAML ({first})') from None
    if not isinstance(entries, list) or not entries:
        raise CommandLineError(f'--waypoints {path}: expected a non-empty YAML list of '
                               '{goal: [x, y(, z)], duration: s, dwell: s}, got '
                               f'{_short(entries)}')
    motions = []
    for k, entry in enumerate(entries):
        where = f'--waypoints {path}: waypoints[{k}]'
        if not isinstance(entry, dict):
            raise CommandLineError(f'{where}={_short(entry)}: expected a mapping {{goal: [x, y'
                                   '(, z)], duration: s, dwell: s}')
        unknown = [str(key) for key in entry if key not in WAYPOINT_KEYS]
        if unknown:
            raise CommandLineError(f'{where}.{unknown[0]}: unknown key (keys: '
                                   f'{", ".join(WAYPOINT_KEYS)})')
        for key in ('goal', 'duration'):
            if key not in entry:
                raise CommandLineError(f'{where}.{key} missing')
        goal = entry['goal']
        if not (isinstance(goal, list) and len(goal) in (2, 3) and all(map(_is_real, goal))
                and all(math.isfinite(v) for v in goal)):
            raise CommandLineError(f'{where}.goal={_short(goal)}: expected [x, y] or [x, y, z] '
                                   '(m, finite numbers)')
        numbers = {}
        for key in ('duration', 'dwell'):
            value = entry.get(key, 0.0)
            if not _is_real(value) or not (math.isfinite(value) and value < MAX_SECONDS and (
                    value > 0.0 if key == 'duration' else value >= 0.0)):
                bounds = '(0, 2^31)' if key == 'duration' else '[0, 2^31)'
                raise CommandLineError(f'{where}.{key}={_short(value)}: expected a number of '
                                       f'seconds in {bounds}')
            numbers[key] = float(value)
        if k == 0 and numbers['dwell']:
            raise CommandLineError(f'{where}.dwell={numbers["dwell"]:g}: the first motion starts '
                                   'now (a dwell is held before each later one)')
        motions.append(Motion(tuple(float(v) for v in goal), numbers['duration'],
                              numbers['dwell']))
    return motions


def _is_real(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _label(k, motions, note=''):
    if len(motions) == 1:
        return ''
    return f' (motion {k + 1} of {len(motions)}{note})'


class _Caller:
    """The client's node: the service, the rejection reasons on /diagnostics, rate_hz."""

    def __init__(self, args):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        self.rclpy, self.args = rclpy, args
        self.node = rclpy.create_node('plan_trajectory_client')
        # The controller's rejection statuses on /diagnostics are '<node, no leading />: ...'.
        node_path = args.service.rsplit('/', 1)[0]
        self.status_name = node_path.lstrip('/') + ': plan_trajectory'
        self.reasons = []
        self.rate_hz = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, node_path + '/model_parameters',
                                      self._on_model_parameters, latched)
        self.client = self.node.create_client(GetPlan, args.service)

    def _on_diagnostics(self, msg):
        stamp = stamp_ns(msg.header.stamp)
        self.reasons.extend((stamp, s.message) for s in msg.status if s.name == self.status_name)

    def _on_model_parameters(self, msg):
        from ..recording.model_parameters import read_model_parameters
        try:
            self.rate_hz = read_model_parameters(msg.data).rate_hz
        except ValueError:
            pass

    def connect(self):
        """Wait for the service and /diagnostics' publisher; False if no service."""
        if not self.client.wait_for_service(timeout_sec=self.args.timeout):
            return False
        # /diagnostics is volatile: be matched with its publisher before asking.
        deadline = time.monotonic() + 2.0
        while self.node.count_publishers('/diagnostics') < 1 and time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        self.rclpy.spin_once(self.node, timeout_sec=0.2)
        return True

    def ask(self, request):
        """Return (the plan's poses, or None if no answer in time; the asking time ns)."""
        asked = self.node.get_clock().now().nanoseconds
        future = self.client.call_async(request)
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.args.timeout)
        if not future.done():
            return None, asked
        return future.result().plan, asked

    def reason(self, asked):
        """Return the rejection reason published on /diagnostics after asked (ns)."""
        mine = []
        for _ in range(40):
            mine = [text for stamp, text in self.reasons if stamp >= asked]
            if mine:
                break
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return mine[0] if mine else '(reason not received: see the node log)'

    def rate(self, plan):
        """Return rate_hz: the controller's ~/model_parameters, else the plan's own stamps."""
        deadline = time.monotonic() + 1.0
        while self.rate_hz is None and time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        if self.rate_hz is not None:
            return self.rate_hz
        first, last = (stamp_ns(plan.poses[i].header.stamp) for i in (0, -1))
        return (len(plan.poses) - 1) * 1e9 / (last - first)


def send(caller, args, motions, out=print):
    """Send the motions one after another; print a line each; return the exit code."""
    start, start_ns, plan, end_ns = args.start, 0, None, None
    for k, motion in enumerate(motions):
        note = ''
        if k:
            rate = caller.rate(plan)
            start_ns = next_start_ns(end_ns, motion.dwell, rate)
            taken = periods(motion.dwell, rate) / rate
            note = (f', after a dwell of {taken:g} s' if taken
                    else f', at the end of motion {k}')
            if abs(taken - motion.dwell) > 0.5e-9:
                note += f' ({motion.dwell:g} s rounded to whole periods of {rate:g} Hz)'
        plan, asked = caller.ask(build_request(start, motion.goal, motion.duration,
                                               args.frame, start_ns))
        if plan is None:
            print(f'plan_trajectory: no answer from {args.service} within {args.timeout:g} s'
                  + _label(k, motions), file=sys.stderr)
            return 2
        if not plan.poses:
            out(f'rejected: {caller.reason(asked)}{_label(k, motions, note)}')
            for later in range(k + 1, len(motions)):
                out(f'not sent: motion {later + 1} of {len(motions)} (motion {k + 1} was '
                    'rejected)')
            return 1
        first, last = (stamp_ns(pose.header.stamp) for pose in (plan.poses[0], plan.poses[-1]))
        out(f'accepted: {len(plan.poses)} samples, t_start = {format_ns(first)} s, t_end = '
            f'{format_ns(last)} s (ROS time), frame {plan.header.frame_id!r}'
            + _label(k, motions, note))
        start, end_ns = motion.goal, last
    return 0


def main(argv=None):
    """Send the motion(s) and report the outcome; see the module docstring for exit codes."""
    from .node_main import init_ros, non_ros_arguments, try_shutdown
    argv = sys.argv[1:] if argv is None else argv
    own, problem = non_ros_arguments(['plan_trajectory'] + argv)
    if problem:
        print(f'plan_trajectory: {problem}', file=sys.stderr)
        return 2
    try:
        args, motions = parse_command_line(own[1:])
    except CommandLineError as exc:
        print(f'plan_trajectory: {exc}', file=sys.stderr)
        return 2
    problem = init_ros(['plan_trajectory'] + argv)
    if problem:
        print(f'plan_trajectory: {problem}', file=sys.stderr)
        return 2
    caller = None
    try:
        caller = _Caller(args)
        if not caller.connect():
            print(f'plan_trajectory: service {args.service} not available after '
                  f'{args.timeout:g} s', file=sys.stderr)
            return 2
        return send(caller, args, motions, lambda line: print(line, flush=True))
    except KeyboardInterrupt:
        return 130
    finally:
        if caller is not None:
            caller.node.destroy_node()
        try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
