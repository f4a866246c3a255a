# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench plan figures: what computing a plan costs, in the engine and through the node.

- `throughput_rows`: ns per sample of the engine's torques on whole trajectories (the paper's
  2-DOF arm at 1 and 10 kHz, the PUMA 560) against pin.rnea per sample, and the paper's closed
  form eq. (20)-(24) (scripts/bench_core.py); offline, no node.
- `bench_check_latency_puma`: ~/check_trajectory call to response, a 10 s PUMA 560 line.
- `bench_arm_plans`: ~/check_trajectory of a 2 s line on the Panda and the UR5 (real files of
  example-robot-data): planning and answer times from the node's log, call to response.
"""
import re

import numpy as np

from bench_figures import percentiles
from bench_nodes import BIN, Client, REPO, start, stop


def _puma_request(build_request):
    """Return the PUMA 560's 10 s line request of bench_core, at its start orientation."""
    import bench_core
    from primary_controller.core.trajectory import matrix_quaternion
    _, _, line = bench_core.puma560()
    x0, R0 = line['start'], line['start_R']
    request = build_request(x0, line['goal'], line['duration'])
    x, y, z, w = matrix_quaternion(R0)[0]
    for pose in (request.start.pose, request.goal.pose):
        pose.orientation.w, pose.orientation.x = w, x
        pose.orientation.y, pose.orientation.z = y, z
    return request


def _check_times(client, request, calls, timeout, rejected):
    """Return the call-to-response times (s) of calls ~/check_trajectory calls of request."""
    times = []
    for _ in range(calls):
        response, dt = client.call(client.check, request, timeout=timeout)
        if not response.plan.poses:
            raise RuntimeError(rejected)
        times.append(dt)
    return times


def bench_check_latency_puma(out, calls):
    """~/check_trajectory on the PUMA 560: a 10 s line at 1 kHz (10001 samples)."""
    from primary_controller.ros.plan_client import build_request
    logs = out / 'bench_logs'
    ctrl = start([str(BIN / 'controller_node'), '--ros-args', '--params-file',
                  str(REPO / 'config' / 'puma560.yaml')], open(logs / 'controller_puma.log', 'w'))
    client = Client()
    try:
        client.wait_service(client.check)
        request = _puma_request(build_request)
        times = _check_times(client, request, calls, 120.0,
                             'the PUMA check request was rejected: see '
                             f'{logs / "controller_puma.log"}')
    finally:
        client.close()
        stop(ctrl)
    fig = percentiles(np.array(times) * 1e3)
    fig['calls'] = len(times)
    fig['samples'] = 10001
    return fig


def _arm_params_file(out, name, chain, model, q0):
    """Write and return the controller's parameter file of one catalogue arm."""
    import yaml
    params = {'robot_description_file': str(chain.path()), 'base_link': chain.base_link,
              'tip_link': chain.tip_link, 'motor_inertias': [0.0] * model.n,
              'gravity': [0.0, 0.0, -9.81], 'initial_positions': [float(v) for v in q0]}
    params_file = out / f'bench_{name}.yaml'
    params_file.write_text(yaml.safe_dump(
        {'primary_controller': {'ros__parameters': params}}), encoding='utf-8')
    return params_file


def _arm_plans(out, logs, name, chain, q0, calls):
    """Return the figures of calls ~/check_trajectory calls of one arm's line."""
    import bench_core
    from primary_controller.ros.plan_client import build_request
    model, _, line = bench_core.arm_request(name)
    params_file = _arm_params_file(out, name, chain, model, q0)
    log = logs / f'controller_{name}.log'
    ctrl = start([str(BIN / 'controller_node'), '--ros-args', '--params-file',
                  str(params_file)], open(log, 'w'))
    client = Client()
    try:
        client.wait_service(client.check)
        request = build_request(line['start'], line['goal'], line['duration'])
        times = _check_times(client, request, calls, 60.0,
                             f'the {name} check request was rejected: see {log}')
    finally:
        client.close()
        stop(ctrl)
    text = log.read_text()
    planned = [float(v) for v in re.findall(r'check passed.*planned in ([0-9.]+) ms', text)]
    answered = [float(v) for v in re.findall(r'check passed.*answered after ([0-9.]+) ms',
                                             text)]
    return {'joints': model.n, 'samples': 2001,
            'planned_ms': percentiles(planned), 'answered_ms': percentiles(answered),
            'call_ms': percentiles(np.array(times) * 1e3), 'calls': len(times)}


def bench_arm_plans(out, calls):
    """
    Return ~/check_trajectory times of a 2 s line at 1 kHz on the Panda and the UR5.

    The Panda (7 joints, redundant, hand locked) and the UR5 (6), real files of example-robot-data,
    one node after the other in this run: the callback's planning and answer times from the node
    log, and call to response.
    """
    import bench_core
    from robot_catalogue import CATALOGUE
    chains = {c.name: c for c in CATALOGUE}
    logs = out / 'bench_logs'
    logs.mkdir(parents=True, exist_ok=True)
    result = {}
    for name, q0 in bench_core.ARM_STARTS.items():
        result[name] = _arm_plans(out, logs, name, chains[name], q0, calls)
    result['panda_over_ur5'] = (result['panda']['answered_ms']['p50']
                                / result['ur5']['answered_ms']['p50'])
    return result


def throughput_rows():
    """Torque throughput on whole trajectories: the paper's 2-DOF arm and the PUMA 560."""
    import bench_core
    from primary_controller.core import paper_2dof
    rows = []
    paper, paper_urdf = bench_core.paper_model()
    for rate in (1000.0, 10000.0):
        t, q, dq, ddq, _ = paper_2dof.paper_case(rate)
        r = bench_core.torque_throughput(paper, paper_urdf, q, dq, ddq)
        closed = bench_core.best_time(lambda: paper_2dof.motor_torques(q, dq, ddq), 20) / len(q)
        rows.append({'robot': 'paper 2-DOF', 'samples': len(q),
                     'ours_ns': r['ours_ns_per_sample'], 'pin_ns': r['pin_ns_per_sample'],
                     'ratio': r['ratio'], 'target': 10, 'closed_form_ns': closed * 1e9,
                     'max_abs_diff_vs_pin': r['max_abs_diff_vs_pin']})
    puma, urdf, request = bench_core.puma560()
    plan = bench_core.plan_request(puma, request)
    r = bench_core.torque_throughput(puma, urdf, plan.q, plan.dq, plan.ddq)
    rows.append({'robot': 'PUMA 560 (6R)', 'samples': len(plan.q),
                 'ours_ns': r['ours_ns_per_sample'], 'pin_ns': r['pin_ns_per_sample'],
                 'ratio': r['ratio'], 'target': 1,
                 'max_abs_diff_vs_pin': r['max_abs_diff_vs_pin']})
    return rows
