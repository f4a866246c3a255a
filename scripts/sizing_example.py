"""
The paper's sizing case: the line there and back with dwells, recorded, then size_motors.

    .venv/bin/python scripts/sizing_example.py [--record out/sizing] [--dwell 1.0]
        [--payload-command CMD] [--out out/sizing/figures] [RUN ...]

--record DIR runs the cycle on this machine (localhost DDS, a domain of its own) and records it:
controller_node and recorder_node (split: continuous, one bag for the cycle) as processes, the
paper's line (0.5, 0.3) -> (0.5, 0.5) m in 1.15 s at a scheduled start T, a dwell, the line back
at T + 1.15 s + dwell exactly (scheduled once the first is over: the controller serves one
motion at a time), and the dwell again before the nodes stop. --payload-command CMD is run (a
shell command) at the start of the first dwell: the payload change, once the controller takes
one at run time (not there yet: without it the cycle has the paper's payload throughout). Then,
or on the RUN files given, size_motors with config/motors_paper_2dof.yaml over the cycle
(--cycle 2 x (1.15 s + dwell)), its figures into --out and its report printed. Exit codes:
size_motors' (0 every joint within its ratings, 1 one is not, 2 bad input); 1 also when a step
of the recording fails (named).
"""
import argparse
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from primary_controller.review import demo_run, size_motors  # noqa: E402
from primary_controller.review.run_file import PLAN, robot_topics  # noqa: E402

MOTORS = REPO / 'config' / 'motors_paper_2dof.yaml'
THERE, BACK, DURATION = (0.5, 0.3), (0.5, 0.5), 1.15     # m, m, s: the paper's line
LEAD_S = 1.5            # the first start, s after the nodes are ready


def _call(node, client, start, goal, start_ns, timeout=10.0):
    """Ask ~/plan_trajectory for start -> goal at start_ns (ROS time); return t_end ns."""
    import rclpy
    from primary_controller.ros.messages import stamp_ns
    from primary_controller.ros.plan_client import build_request
    future = client.call_async(build_request(start, goal, DURATION, start_ns=start_ns))
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done() or not future.result().plan.poses:
        raise demo_run.StepFailed(f'plan {start} -> {goal}: rejected or no answer (see the '
                                  'controller_node log)')
    return stamp_ns(future.result().plan.poses[-1].header.stamp)


def _wait_until(node, t_ns):
    """Spin node until its clock (ROS time) reaches t_ns."""
    import rclpy
    while node.get_clock().now().nanoseconds < t_ns:
        rclpy.spin_once(node, timeout_sec=0.05)


def _run_cycle(dwell, payload_command, timeout=30.0):
    """Send the two motions on their exact schedule; return the cycle's length, s."""
    import rclpy
    from nav_msgs.srv import GetPlan
    rclpy.init()
    node = rclpy.create_node('sizing_example')
    try:
        client = node.create_client(GetPlan, '/primary_controller/plan_trajectory')
        plan_topic = robot_topics('/')[PLAN]
        deadline = time.monotonic() + timeout
        while not (client.service_is_ready() and node.count_subscribers(plan_topic) >= 1):
            if time.monotonic() > deadline:
                raise demo_run.StepFailed(f'nodes not connected after {timeout:g} s')
            rclpy.spin_once(node, timeout_sec=0.1)
        t0 = node.get_clock().now().nanoseconds + int(LEAD_S * 1e9)
        t_end = _call(node, client, THERE, BACK, t0)
        print(f'there: accepted, t_start = {t0} ns')
        _wait_until(node, t_end)
        if payload_command:
            print(f'payload: {payload_command}')
            subprocess.run(payload_command, shell=True, check=True, timeout=timeout)
        back = t0 + int(round((DURATION + dwell) * 1e9))
        _wait_until(node, _call(node, client, BACK, THERE, back) + int(dwell * 1e9))
        print(f'back: done, cycle over at t_start + {2 * (DURATION + dwell):g} s')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 2 * (DURATION + dwell)


def record(out_dir, dwell, payload_command):
    """Record the cycle into out_dir (one continuous bag); return (its .mcap, cycle s)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    demo_run.localhost_dds()
    controller, clog = demo_run.start_node('controller_node', [], out / 'controller_node.log')
    recorder, rlog = demo_run.start_node(
        'recorder_node', ['--ros-args', '-p', f'output_dir:={out / "bags"}', '-p',
                          'split:=continuous'], out / 'recorder_node.log')
    try:
        cycle_s = _run_cycle(dwell, payload_command)
    finally:
        errors = demo_run.stop_nodes([(recorder, 'recorder_node'),
                                      (controller, 'controller_node')])
        clog.close()
        rlog.close()
    if errors:
        raise demo_run.StepFailed('; '.join(errors))
    (bag,) = sorted((out / 'bags').glob('*/*.mcap'))[-1:]
    return bag, cycle_s


def main(argv=None):
    """Record (--record) or take the runs given, then size them; size_motors' exit code."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('runs', nargs='*', help='run files of the cycle (default: --record)')
    p.add_argument('--record', metavar='DIR', help='record the cycle into DIR first')
    p.add_argument('--dwell', type=float, default=1.0, help='each dwell, s (default 1)')
    p.add_argument('--payload-command', metavar='CMD', help='shell command run at the first '
                   'dwell (the payload change)')
    p.add_argument('--out', default='out/sizing/figures', help='figures and sizing.json')
    args = p.parse_args(argv)
    runs, cycle = list(args.runs), None
    if args.record:
        try:
            bag, cycle = record(args.record, args.dwell, args.payload_command)
        except (demo_run.StepFailed, OSError, subprocess.SubprocessError) as exc:
            print(f'sizing_example: recording failed: {exc}', file=sys.stderr)
            return 1
        runs.append(str(bag))
    if not runs:
        p.error('give run files or --record DIR')
    extra = ['--cycle', f'{cycle:.9g}'] if cycle else []
    Path(args.out).mkdir(parents=True, exist_ok=True)
    return size_motors.main(runs + ['--motors', str(MOTORS), '--plots', args.out, '--json',
                                    str(Path(args.out) / 'sizing.json')] + extra)


if __name__ == '__main__':
    sys.exit(main())
