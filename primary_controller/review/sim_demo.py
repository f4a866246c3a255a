# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The paper's case end to end through the MuJoCo plant: controller + plant + request, tracked.

    python -m primary_controller.review.sim_demo [--robot paper|puma560] [--out out/sim]
                                                 [--kp K ...] [--kd K ...] [--hold linear|zero]
                                                 [--offline]

Starts `controller_node` and `plant_node` as processes on localhost DDS (the PUMA 560 with
config/puma560.yaml), waits until the plant publishes, sends the request (paper: (0.5, 0.3) ->
(0.5, 0.5) m in 1.15 s; PUMA 560: 10 cm along each axis from the initial pose in 3 s, constant
orientation), collects /primary_controller/planned_path, /primary_controller/joint_states (the
planned q), the plant's /plant/joint_states and /plant/tip_pose up to the last planned stamp,
stops both nodes (SIGINT, both must exit 0), prints the tracking table (`review.tracking`) and
writes tracking.png and tracking.txt. Exit 0 when every planned sample was simulated and the max
tip deviation from the line is within the bound (paper 0.05 mm, PUMA 560 0.5 mm: issue 14), else 1.

--offline (`offline`): no DDS, no node: the same request planned by `core.planner.plan_line`
and its Q simulated by `sim.simulate` on the plant the node would build (what `make bench`
reports).
"""
import argparse
import os
import sys
import threading
import time
from pathlib import Path

from .demo_run import localhost_dds, run_steps, start_node, StepFailed, stop_nodes

ROBOTS = {
    # name: (controller params file in config/ or None (the defaults), bound m)
    'paper': (None, 0.05e-3),
    'puma560': ('puma560.yaml', 0.5e-3),
}


def robot_config(robot):
    """Return the controller's `Config` of a demo robot (its params file; paper: the defaults)."""
    from ..paths import config_file
    from ..control.controller_config import config_from_file
    params_file = ROBOTS[robot][0]
    return config_from_file(params_file and config_file(params_file))


def request_for(robot):
    """Return (start (3,), goal (3,), duration s) of the demo request of a robot."""
    if robot == 'paper':
        return (0.5, 0.3, 0.0), (0.5, 0.5, 0.0), 1.15
    from ..core.planner import tip_pose
    config = robot_config(robot)
    x0, _ = tip_pose(config.model, config.initial_positions)
    return tuple(x0), tuple(x0 + [0.1, 0.1, -0.1]), 3.0


def offline(robot='paper', hold='linear', kp=None, kd=None):
    """
    Return (Tracking, bound m) of the demo request of a robot, without DDS or nodes.

    The request planned by `core.planner.plan_line` from the initial positions (orientation
    kept for 6+ joints), its Q applied open loop (or with the joint PD kp, kd around the plan)
    to the plant `plant_node` builds from the URDF and ~/model_parameters (motor inertias,
    gravity, rate_hz), stamps t_k = k / rate_hz; `hold` as `sim.simulate`.
    """
    import numpy as np
    from ..core.planner import plan_line, PlannerSettings, tip_pose
    from ..recording.model_parameters import model_parameters_yaml, read_model_parameters
    from ..sim.plant import plant_from_parameters
    from ..sim.simulate import simulate
    from . import tracking
    config = robot_config(robot)
    model, q0 = config.model, config.initial_positions
    start, goal, duration = request_for(robot)
    _, R0 = tip_pose(model, q0)
    plan = plan_line(model, q0, start, goal, duration, PlannerSettings(rate_hz=config.rate_hz),
                     R0, R0)
    # What plant_node receives on ~/model_parameters, from the same functions.
    plant = plant_from_parameters(config.urdf, read_model_parameters(model_parameters_yaml(
        model, config.rate_hz)))
    t_ns = np.round(plan.t * 1e9).astype(np.int64)
    run = simulate(plant, t_ns, plan.terms.Q, plan.q[0], plan.dq[0], hold, kp, kd,
                   q_ref=plan.q, dq_ref=plan.dq)
    six = model.task_dim == 6
    report = tracking.tracking(t_ns, plan.x, plan.q, run.t_ns, run.q, run.tip_x,
                               model.joint_names, plan_R=plan.R if six else None,
                               plant_R=run.tip_R if six else None)
    return report, ROBOTS[robot][1]


class Collector:
    """Raw subscriptions to the plan, the planned stream and the plant outputs."""

    def __init__(self, context):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        from nav_msgs.srv import GetPlan
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from ..ros.messages import RawTopics
        self.node = rclpy.create_node('sim_demo_collector', context=context)
        topics = (('plan_js', JointState, '/primary_controller/joint_states'),
                  ('plant_js', JointState, '/plant/joint_states'),
                  ('tip', PoseStamped, '/plant/tip_pose'))
        self.topics = RawTopics(self.node, topics,
                                QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE))
        self.paths = []
        self.node.create_subscription(
            PathMsg, '/primary_controller/planned_path', self.paths.append,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.client = self.node.create_client(GetPlan, '/primary_controller/plan_trajectory')


def _wait(condition, timeout, what, procs):
    """Wait until condition() (timeout s); StepFailed if one of procs exits or time is up."""
    deadline = time.monotonic() + timeout
    while not condition():
        for proc, name, log in procs:
            if proc.poll() is not None:
                raise StepFailed(f'{name} exited with code {proc.returncode} (see {log})')
        if time.monotonic() > deadline:
            raise StepFailed(f'{what}: not within {timeout:g} s')
        time.sleep(0.02)


def _arrays(collector, plan_response):
    """Return the planned and plant arrays for `tracking.tracking` (`arrays.tracking_input`)."""
    import numpy as np
    from .arrays import header_stamps, in_window, path_arrays, tracking_input
    plan_t, plan_x, plan_R = path_arrays(plan_response.plan.poses)
    js, plant, tips = (in_window(collector.topics.messages(key), plan_t[0], plan_t[-1])
                       for key in ('plan_js', 'plant_js', 'tip'))
    for samples, key, topic in ((js, 'plan_js', '/primary_controller/joint_states'),
                                (plant, 'plant_js', '/plant/joint_states'),
                                (tips, 'tip', '/plant/tip_pose')):
        if not samples:
            raise StepFailed(f'no {topic} sample of the plan reached the demo '
                             f'({collector.topics.count(key)} outside it; DDS on this machine, '
                             f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}; see the node logs)')
    names = list(plant[0].name)
    index = [list(js[0].name).index(name) for name in names]
    # Orientation is tracked (and planned) for 6+ joints only.
    return tracking_input(plan_t, plan_x, plan_R if len(names) >= 6 else None,
                          np.array([np.array(m.position)[index] for m in js]).reshape(len(js), -1),
                          header_stamps(js), plant, tips, names)


def run(robot='paper', out_dir='out/sim', timeout=60.0, plant_args=()):
    """Run every step; return (exit code, Tracking). Raises StepFailed."""
    import rclpy
    from . import tracking
    params_file, bound = ROBOTS[robot]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    localhost_dds()
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, discovery '
          f'{os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; robot {robot}; output in {out}')
    start, goal, duration = request_for(robot)
    logs = {name: out / f'{name}.log' for name in ('controller_node', 'plant_node')}
    context = rclpy.Context()
    rclpy.init(context=context)
    procs, log_files = _start_nodes(params_file, plant_args, logs)
    collector, executor = _start_collector(context)
    try:
        response = _plan_and_follow(collector, start, goal, duration, timeout, procs, logs)
    finally:
        errors = stop_nodes((proc, name) for proc, name, _ in procs)
        for log in log_files:
            log.close()
        executor.shutdown(timeout_sec=2.0)
        collector.node.destroy_node()
        rclpy.try_shutdown(context=context)
    if errors:
        raise StepFailed('; '.join(errors))
    report = tracking.tracking(**_arrays(collector, response))
    return _report(report, robot, bound, out, logs, plant_args), report


def _start_nodes(params_file, plant_args, logs):
    """Start controller_node (params_file in config/, or its defaults) and plant_node."""
    controller_args = []
    if params_file:
        from ..paths import config_file
        controller_args = ['--ros-args', '--params-file', str(config_file(params_file))]
    controller, clog = start_node('controller_node', controller_args, logs['controller_node'])
    plant, plog = start_node('plant_node', ['--ros-args'] + list(plant_args) if plant_args else [],
                             logs['plant_node'])
    procs = [(controller, 'controller_node', logs['controller_node']),
             (plant, 'plant_node', logs['plant_node'])]
    return procs, (clog, plog)


def _start_collector(context):
    """Return the `Collector` of context and the executor that spins it (in a thread)."""
    from rclpy.executors import SingleThreadedExecutor
    collector = Collector(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(collector.node)
    threading.Thread(target=executor.spin, daemon=True).start()
    return collector, executor


def _plan_and_follow(collector, start, goal, duration, timeout, procs, logs):
    """Send the request once the plant follows the stream; wait for t_end; the response."""
    from ..ros.messages import stamp_ns
    from ..ros.plan_client import build_request
    _wait(lambda: min(collector.topics.count(k) for k in ('plan_js', 'plant_js', 'tip')) >= 50,
          timeout, 'the plant publishing its state', procs)
    print('step 1/3: controller_node and plant_node running, the plant follows the stream')
    if not collector.client.wait_for_service(timeout_sec=timeout):
        raise StepFailed('plan_trajectory: no service')
    time.sleep(0.5)     # a fresh client's response reader needs to match (ros_harness)
    future = collector.client.call_async(build_request(start, goal, duration))
    _wait(future.done, timeout, 'plan_trajectory response', procs)
    response = future.result()
    if not response.plan.poses:
        raise StepFailed('plan_trajectory rejected the request '
                         f'(see {logs["controller_node"]})')
    t_end = stamp_ns(response.plan.poses[-1].header.stamp)
    print(f'step 2/3: accepted, {len(response.plan.poses)} samples, '
          f'{duration:g} s; waiting for the plant to reach t_end')

    def reached():
        last = collector.topics.last('tip')
        return last is not None and stamp_ns(last.header.stamp) >= t_end
    _wait(reached, duration + timeout, 'the plant reaching t_end', procs)
    time.sleep(0.2)
    return response


def _report(report, robot, bound, out, logs, plant_args):
    """Print and write (tracking.txt, tracking.png) the `Tracking`; 0 within bound (m), else 1."""
    from . import tracking
    text = tracking.format_tracking(report, bound)
    (out / 'tracking.txt').write_text(text + '\n', encoding='utf-8')
    feedback = any(a.startswith(('kp:=', 'kd:=')) for a in plant_args)
    figure = tracking.write_tracking_figure(report, out / 'tracking.png',
                                            robot + (', joint PD' if feedback else ', open loop'))
    print('step 3/3: nodes stopped cleanly; tracking (plant vs plan):')
    print(text)
    print(f'\nfigure: {figure}\ntable:  {out / "tracking.txt"}\n'
          f'logs:   {logs["controller_node"]}, {logs["plant_node"]}')
    return 0 if tracking.tracking_ok(report, bound) else 1


def main(argv=None):
    """Run the demo; exit 0 when the plant tracks the plan within the bound, else 1."""
    p = argparse.ArgumentParser(prog='sim_demo', description=__doc__.split('\n\n')[0])
    p.add_argument('--robot', choices=sorted(ROBOTS), default='paper')
    p.add_argument('--out', default='out/sim', help='output directory (default out/sim)')
    p.add_argument('--timeout', type=float, default=60.0, help='per-step timeout, s')
    p.add_argument('--kp', type=float, nargs='+', help='plant joint PD gains (default none)')
    p.add_argument('--kd', type=float, nargs='+', help='plant joint PD gains (default none)')
    p.add_argument('--hold', choices=('linear', 'zero'), help='plant effort hold rule')
    p.add_argument('--offline', action='store_true',
                   help='no DDS: plan_line and sim.simulate in this process')
    args = p.parse_args(argv)
    if args.offline:
        from . import tracking
        report, bound = offline(args.robot, args.hold or 'linear', args.kp, args.kd)
        print(f'{args.robot}, offline (plan_line -> sim.simulate), '
              f'{"open loop" if not (args.kp or args.kd) else "joint PD"}:')
        print(tracking.format_tracking(report, bound))
        return 0 if tracking.tracking_ok(report, bound) else 1
    plant_args = []
    for name in ('kp', 'kd'):
        if getattr(args, name):
            plant_args += ['-p', f'{name}:={[float(v) for v in getattr(args, name)]}']
    if args.hold:
        plant_args += ['-p', f'hold:={args.hold}']
    return run_steps('sim_demo', 'FAILED',
                     lambda: run(args.robot, args.out, args.timeout, plant_args)[0])


if __name__ == '__main__':
    sys.exit(main())
