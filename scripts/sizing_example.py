# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The paper's duty cycle, recorded and sized: the line there and back, dwells, a payload change.

    python scripts/sizing_example.py --out out/sizing [--update-docs docs/figures]
        [--dwell 1.0] [--payload-mass 1.0] [RUN ...]

Records the cycle on this machine (localhost DDS, a domain of its own): controller_node and
recorder_node (split: continuous, one bag for the cycle) as processes; the paper's line
(0.5, 0.3) -> (0.5, 0.5) m in 1.15 s at a scheduled start T carrying the paper's object (m_s in
the URDF, payload.mass 0); once it is accepted, payload.mass is set to --payload-mass kg
(a point mass at O_s, taken through rclpy's parameter service, AsyncParameterClient: it takes
effect at the next request) and the line back is queued behind the first, at its end stamp +
--dwell on the sample grid (docs/interfaces.md, queued motions); the nodes stop once the
second dwell is over. Then, or on the RUN files given, `size_motors` (the console script) with
config/motors_paper_2dof.yaml over the cycle (--cycle 2 x (1.15 s + dwell)): its report printed
and kept in OUT/size_motors.txt, its figures in OUT/figures, OUT/sizing.json. --update-docs DIR
copies the torque-speed figures there as sizing_torque_speed_JOINT.png (with
sizing_torque_time_JOINT.png) and writes the table as sizing_table.txt.

Exit codes: size_motors' (0 every joint within its ratings, 1 one is not, 2 bad input); 1 also
when a step of the recording fails (one line naming it).
"""
import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from primary_controller.review import demo_run  # noqa: E402

MOTORS = REPO / 'config' / 'motors_paper_2dof.yaml'
THERE, BACK, DURATION = (0.5, 0.3), (0.5, 0.5), 1.15     # m, m, s: the paper's line
LEAD_S = 1.5            # the first start, s after the nodes are ready
CONTROLLER = '/primary_controller'
TABLE_START = 'joint       RMS |tau|'    # size_motors' table header


class _Client:
    """The example's node: ~/plan_trajectory and the controller's parameter service."""

    def __init__(self, timeout):
        import rclpy
        from nav_msgs.srv import GetPlan
        from rclpy.parameter_client import AsyncParameterClient
        self.rclpy, self.timeout = rclpy, timeout
        rclpy.init()
        self.node = rclpy.create_node('sizing_example')
        self.plan_client = self.node.create_client(GetPlan, CONTROLLER + '/plan_trajectory')
        self.parameters = AsyncParameterClient(self.node, CONTROLLER)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def wait_ready(self):
        """Wait for the plan and parameter services and the recorder's subscriptions."""
        deadline = time.monotonic() + self.timeout
        topics = [CONTROLLER + t for t in ('/joint_states', '/planned_path', '/dynamics',
                                           '/model_parameters')]
        while not (self.plan_client.service_is_ready()
                   and self.parameters.services_are_ready()
                   and all(self.node.count_subscribers(t) >= 1 for t in topics)):
            if time.monotonic() > deadline:
                raise demo_run.StepFailed(f'nodes not connected after {self.timeout:g} s')
            self.rclpy.spin_once(self.node, timeout_sec=0.1)
        time.sleep(1.0)   # the stream writers' side of the recorder's matching

    def _wait(self, future, what):
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout)
        if not future.done():
            raise demo_run.StepFailed(f'{what}: no answer within {self.timeout:g} s')
        return future.result()

    def plan(self, start, goal, start_ns):
        """Ask ~/plan_trajectory for start -> goal at start_ns (ROS time); (t_start, t_end, n)."""
        from primary_controller.ros.messages import stamp_ns
        from primary_controller.ros.plan_client import build_request
        what = f'plan {start} -> {goal}'
        poses = self._wait(self.plan_client.call_async(
            build_request(start, goal, DURATION, start_ns=start_ns)), what).plan.poses
        if not poses:
            raise demo_run.StepFailed(f'{what}: rejected (see controller_node.log)')
        return stamp_ns(poses[0].header.stamp), stamp_ns(poses[-1].header.stamp), len(poses)

    def set_payload_mass(self, mass):
        """Set payload.mass (kg) on the controller; its reason if it refuses."""
        from rclpy.parameter import Parameter
        response = self._wait(self.parameters.set_parameters(
            [Parameter('payload.mass', value=float(mass))]), 'set payload.mass')
        (result,) = response.results
        if not result.successful:
            raise demo_run.StepFailed(f'set payload.mass={mass:g}: refused: {result.reason}')

    def now_ns(self):
        return self.node.get_clock().now().nanoseconds

    def wait_until(self, t_ns):
        """Spin until the clock (ROS time) reaches t_ns."""
        while self.now_ns() < t_ns:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)


def _run_cycle(dwell, payload_mass, timeout=30.0):
    """There (the paper's object), payload.mass set, back queued after a dwell; the cycle's s."""
    from primary_controller.ros.plan_client import next_start_ns
    client = _Client(timeout)
    try:
        client.wait_ready()
        t0, t_end, n = client.plan(THERE, BACK, client.now_ns() + int(LEAD_S * 1e9))
        rate_hz = (n - 1) * 1e9 / (t_end - t0)   # the answer's grid (rate_hz 1000: exact)
        print(f'there: accepted, {n} samples, t_start = {t0} ns')
        client.set_payload_mass(payload_mass)
        print(f'payload.mass = {payload_mass:g} kg from the next request on')
        back, back_end, _ = client.plan(BACK, THERE, next_start_ns(t_end, dwell, rate_hz))
        print(f'back: queued, t_start = {back} ns (t_end of there + {(back - t_end) / 1e9:g} s)')
        cycle_end = next_start_ns(back_end, dwell, rate_hz)
        client.wait_until(cycle_end + 500_000_000)   # the last dwell, and the recorder's batch
        print(f'cycle over: {(cycle_end - t0) / 1e9:g} s from t_start')
    finally:
        client.close()
    return (cycle_end - t0) / 1e9


def record(out, dwell, payload_mass):
    """Record the cycle into out/bags (one continuous bag); return (its .mcap, cycle s)."""
    out.mkdir(parents=True, exist_ok=True)
    demo_run.localhost_dds()
    controller, clog = demo_run.start_node('controller_node', [], out / 'controller_node.log')
    recorder, rlog = demo_run.start_node(
        'recorder_node', ['--ros-args', '-p', f'output_dir:={out / "bags"}', '-p',
                          'split:=continuous'], out / 'recorder_node.log')
    try:
        cycle_s = _run_cycle(dwell, payload_mass)
    finally:
        errors = demo_run.stop_nodes([(recorder, 'recorder_node'),
                                      (controller, 'controller_node')])
        clog.close()
        rlog.close()
    if errors:
        raise demo_run.StepFailed('; '.join(errors))
    bags = sorted((out / 'bags').glob('*/*.mcap'))
    if not bags:
        raise demo_run.StepFailed(f'record: no bag in {out / "bags"}')
    return bags[-1], cycle_s


def size(runs, out, cycle):
    """Run the size_motors console script on runs; return (exit code, its stdout)."""
    exe = Path(sys.executable).parent / 'size_motors'
    command = [str(exe)] if exe.exists() else [sys.executable, '-m',
                                               'primary_controller.review.size_motors']
    command += [str(r) for r in runs]
    command += ['--motors', str(MOTORS), '--plots', str(out / 'figures'), '--json',
                str(out / 'sizing.json')]
    if cycle:
        command += ['--cycle', f'{cycle:.9g}']
    call = subprocess.run(command, capture_output=True, text=True)
    sys.stdout.write(call.stdout)
    sys.stderr.write(call.stderr)
    (out / 'size_motors.txt').write_text(call.stdout)
    return call.returncode, call.stdout


def table_text(report):
    """Return size_motors' table (its two header lines and a line per joint) and verdict."""
    lines = report.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith(TABLE_START)), None)
    if start is None:
        return ''
    end = start + 2
    while end < len(lines) and lines[end].strip() and lines[end].split()[0].startswith('joint'):
        end += 1
    return '\n'.join(lines[start:end] + lines[-1:]) + '\n'


def update_docs(out, docs, report):
    """Copy the figures as sizing_*_JOINT.png into docs and write sizing_table.txt there."""
    docs.mkdir(parents=True, exist_ok=True)
    written = []
    for kind in ('torque_speed', 'torque_time'):
        for figure in sorted((out / 'figures').glob(f'{kind}_*.png')):
            target = docs / f'sizing_{figure.name}'
            shutil.copyfile(figure, target)
            written.append(target)
    table = docs / 'sizing_table.txt'
    table.write_text(table_text(report))
    written.append(table)
    for path in written:
        print(f'docs: {path}')


def main(argv=None):
    """Record the cycle (or take the runs given), size it; size_motors' exit code."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('runs', nargs='*', help='run files of a cycle to size instead of recording')
    p.add_argument('--out', default='out/sizing', type=Path,
                   help='logs, bags, figures, sizing.json, size_motors.txt (default out/sizing)')
    p.add_argument('--update-docs', metavar='DIR', type=Path,
                   help='copy the figures and the table into DIR (e.g. docs/figures)')
    p.add_argument('--dwell', type=float, default=1.0, help='each dwell, s (default 1)')
    p.add_argument('--payload-mass', type=float, default=1.0,
                   help='payload.mass for the way back, kg (default 1; the way there: 0)')
    args = p.parse_args(argv)
    if not (args.dwell >= 0.0 and args.payload_mass >= 0.0):
        p.error(f'--dwell {args.dwell:g} and --payload-mass {args.payload_mass:g} must be '
                '>= 0')
    runs, cycle = list(args.runs), None
    if not runs:
        try:
            bag, cycle = record(args.out, args.dwell, args.payload_mass)
        except (demo_run.StepFailed, OSError, subprocess.SubprocessError) as exc:
            print(f'sizing_example: recording failed: {exc}', file=sys.stderr)
            return 1
        runs.append(bag)
    args.out.mkdir(parents=True, exist_ok=True)
    code, report = size(runs, args.out, cycle)
    if args.update_docs is not None and code in (0, 1):
        update_docs(args.out, args.update_docs, report)
    return code


if __name__ == '__main__':
    sys.exit(main())
