"""
plan_trajectory: call ~/plan_trajectory from the command line (for users without ros2cli).

    plan_trajectory --start 0.5 0.3 --goal 0.5 0.5 --duration 1.15 [--namespace /left]

Prints 'accepted: N samples ...' or 'rejected: <reason>' and exits 0 / 1 (2: no service).
"""
import argparse
import math
import re
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan
from rclpy.qos import QoSProfile, ReliabilityPolicy

from .messages import stamp_ns, time_msg

SERVICE = '/primary_controller/plan_trajectory'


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


def build_parser():
    """Return the command line parser of plan_trajectory."""
    p = argparse.ArgumentParser(prog='plan_trajectory', description=__doc__.split('\n\n')[0])
    # argparse takes '-7.42545e-17' (as the start-up log prints positions) for an option: it
    # recognises negative numbers without exponents only. Every float is a value here.
    p._negative_number_matcher = re.compile(
        r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$', re.IGNORECASE)
    p.add_argument('--start', nargs='+', type=float, required=True, metavar='X',
                   help='start position X Y [Z] in the base frame, m')
    p.add_argument('--goal', nargs='+', type=float, required=True, metavar='X',
                   help='goal position X Y [Z] in the base frame, m')
    p.add_argument('--duration', type=float, required=True, help='duration t_f, s')
    p.add_argument('--frame', default='', help="frame id of both poses (default '': base)")
    p.add_argument('--namespace', default='',
                   help="the controller's namespace, e.g. /left (default: the root)")
    p.add_argument('--service', default=None,
                   help=f'full service name (default NAMESPACE{SERVICE})')
    p.add_argument('--timeout', type=float, default=10.0,
                   help='seconds to wait for the service and its answer (default 10)')
    return p


def main(argv=None):
    """Call the service once and report the outcome."""
    argv = sys.argv[1:] if argv is None else argv
    own = rclpy.utilities.remove_ros_args(['plan_trajectory'] + argv)[1:]
    args = build_parser().parse_args(own)
    for name in ('start', 'goal'):
        if len(getattr(args, name)) not in (2, 3):
            print(f'plan_trajectory: --{name} takes X Y [Z], got {getattr(args, name)}',
                  file=sys.stderr)
            return 2
    if not (math.isfinite(args.duration) and 0.0 < args.duration < 2.0 ** 31):
        print(f'plan_trajectory: --duration must be a number of seconds in (0, 2^31), got '
              f'{args.duration}', file=sys.stderr)
        return 2
    if args.service is None:
        args.service = '/' + '/'.join(p for p in (args.namespace.strip('/'), SERVICE[1:]) if p)
    # The controller's rejection statuses on /diagnostics are named '<node, no leading />: ...'.
    status_name = args.service.rsplit('/', 1)[0].lstrip('/') + ': plan_trajectory'
    rclpy.init(args=['plan_trajectory'] + argv)
    node = rclpy.create_node('plan_trajectory_client')
    reasons = []

    def on_diagnostics(msg):
        stamp = stamp_ns(msg.header.stamp)
        reasons.extend((stamp, s.message) for s in msg.status if s.name == status_name)

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    try:
        client = node.create_client(GetPlan, args.service)
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f'plan_trajectory: service {args.service} not available after '
                  f'{args.timeout:g} s', file=sys.stderr)
            return 2
        # /diagnostics is volatile: be matched with its publisher before asking.
        deadline = time.monotonic() + 2.0
        while node.count_publishers('/diagnostics') < 1 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        rclpy.spin_once(node, timeout_sec=0.2)
        asked = node.get_clock().now().nanoseconds
        future = client.call_async(build_request(args.start, args.goal, args.duration,
                                                 args.frame))
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        if not future.done():
            print(f'plan_trajectory: no answer from {args.service} within {args.timeout:g} s',
                  file=sys.stderr)
            return 2
        plan = future.result().plan
        if plan.poses:
            first, last = plan.poses[0].header.stamp, plan.poses[-1].header.stamp
            print(f'accepted: {len(plan.poses)} samples, t_start = {first.sec}.{first.nanosec:09d}'
                  f' s, t_end = {last.sec}.{last.nanosec:09d} s (ROS time), frame '
                  f'{plan.header.frame_id!r}')
            return 0
        # The reason is on /diagnostics, published before the response.
        mine = []
        for _ in range(40):
            mine = [text for stamp, text in reasons if stamp >= asked]
            if mine:
                break
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'rejected: {mine[0] if mine else "(reason not received: see the node log)"}')
        return 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
