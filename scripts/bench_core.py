#!/usr/bin/env python3
# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark of the math core: torque throughput against Pinocchio, and plan latency.

Figures (each function returns a dict, `main` prints them):
- `torque_throughput`: ns per sample of `dynamics.generalized_forces` on a whole trajectory
  (N samples in one call) and of `pin.rnea` called once per sample from Python; their ratio.
- `plan_latency`: ms of `planner.plan_line` over repeated calls (p50, p99, min).
- `paper_figures`: both on the paper's 2-DOF arm (config/paper_2dof.urdf, tip `payload`, motor
  inertias [1.8e-2, 4.7605e-2]), the plan being the paper's request (1151 samples).
- `six_r_figures`: both on the 6R chain of test/chains.py, the plan being a 10 s line at 1 kHz
  (10001 samples) with a turning orientation; `puma560_figures` the same on config/puma560.urdf.
- `catalogue_throughput`: Q alone (`generalized_forces_Q`) and Q with its four terms
  (`generalized_forces`) against pin.rnea on every 6- and 7-joint chain of the robot catalogue
  (test/robot_catalogue.py: real files of example-robot-data, Pinocchio's model of the whole
  file with the same joints locked), 10 000 random states.
- `arm_plan_latency`: plan_line of a 2 s line at 1 kHz on the Panda and the UR5.

Timings take the minimum over repeats for throughput (the machine is shared) and percentiles
over calls for latency. The first call of a model compiles its kernels; it is reported apart.

Usage: scripts/bench_core.py [--calls 50] [--repeats 20] [--json]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'test'):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from primary_controller.core import planner  # noqa: E402
from primary_controller.core.fast import dynamics  # noqa: E402
from primary_controller.core.kinematics import rotation_about_axis, tip_frame  # noqa: E402
from primary_controller.core.urdf import load_chain  # noqa: E402

PAPER_REQUEST = dict(q_now=[0.0, np.pi / 2], start=[0.5, 0.3, 0.0], goal=[0.5, 0.5, 0.0],
                     duration=1.15, rank=2)


def paper_model():
    """Return the paper's ChainModel (URDF + paper_2dof.yaml, as the node builds it) and URDF."""
    from primary_controller.control.controller_config import config_from_file
    config = config_from_file()
    return config.model, config.urdf


def six_r_model():
    """Return the 6R ChainModel of test/chains.py (gravity on) and its URDF text."""
    from chains import six_r_chain
    chain = six_r_chain()
    return chain.model(), chain.urdf


def six_r_request(model, duration=10.0):
    """
    Return plan_line keyword arguments of a line of `duration` s at 1 kHz on the 6R.

    5-7 cm and a 0.4 rad turn of the tool, from a generic configuration.
    """
    q0 = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.6])
    T0 = tip_frame(model, q0[None])[0]
    turn = rotation_about_axis(np.array([0.0, 0.6, 0.8]), np.array([0.4]))[0]
    return dict(q_now=q0, start=T0[:3, 3], goal=T0[:3, 3] + [0.05, -0.04, 0.03],
                duration=duration, start_R=T0[:3, :3], goal_R=T0[:3, :3] @ turn, rank=6)


def plan_request(model, request):
    """Return planner.plan_line of a request dict (q_now, start, goal, duration, ...)."""
    request = dict(request)
    return planner.plan_line(model, request.pop('q_now'), request.pop('start'),
                             request.pop('goal'), request.pop('duration'), **request)


def best_time(fn, repeats, min_time=2e-3):
    """Return the smallest mean time (s) of fn over `repeats` batches of >= min_time each."""
    t0 = time.perf_counter()
    fn()
    number = max(1, int(min_time / max(time.perf_counter() - t0, 1e-9)))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def torque_throughput(model, urdf, q, dq, ddq, repeats=20):
    """
    Return ns/sample of generalized_forces and of pin.rnea, and their ratios.

    generalized_forces on (N, n) arrays in one call, pin.rnea called once per sample from Python
    (None without pinocchio), two ways: `pin_ns_per_sample` indexing the samples in the loop
    (pin.rnea(m, d, q[k], dq[k], ddq[k]), as the tests do) and `pin_call_ns_per_sample` on rows
    sliced beforehand (the call alone); the ratios pin / ours, and the largest
    |Q - I_m q'' - rnea| (N m).
    """
    N = len(q)
    ours = best_time(lambda: dynamics.generalized_forces(model, q, dq, ddq), repeats) / N * 1e9
    out = {'samples': N, 'joints': model.n, 'ours_ns_per_sample': ours}
    try:
        import pinocchio as pin
    except ImportError:                                   # pragma: no cover
        return dict(out, pin_ns_per_sample=None, pin_call_ns_per_sample=None, ratio=None,
                    ratio_call=None, max_abs_diff_vs_pin=None)
    pm = pin.buildModelFromXML(urdf)
    pm.gravity.linear = np.asarray(model.gravity, dtype=float)
    pd = pm.createData()
    rows = list(zip(q, dq, ddq))

    def indexed():
        for k in range(N):
            pin.rnea(pm, pd, q[k], dq[k], ddq[k])

    def sliced():
        for a, b, c in rows:
            pin.rnea(pm, pd, a, b, c)

    pin_ns = best_time(indexed, max(3, repeats // 4)) / N * 1e9
    pin_call_ns = best_time(sliced, max(3, repeats // 4)) / N * 1e9
    ref = np.array([pin.rnea(pm, pd, a, b, c) for a, b, c in rows])
    Q = dynamics.generalized_forces(model, q, dq, ddq).Q - model.motor_inertias * ddq
    return dict(out, pin_ns_per_sample=pin_ns, pin_call_ns_per_sample=pin_call_ns,
                ratio=pin_ns / ours, ratio_call=pin_call_ns / ours,
                max_abs_diff_vs_pin=float(np.max(np.abs(Q - ref))))


def plan_latency(model, request, calls=50):
    """
    Return the plan_line latency in ms over `calls` calls, after one warm-up call.

    The warm-up call's time is reported as first_call_ms: it compiles the model's kernels on a
    fresh model.
    """
    t0 = time.perf_counter()
    plan = plan_request(model, request)
    first = time.perf_counter() - t0
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        plan_request(model, request)
        times.append(time.perf_counter() - t0)
    times = np.array(times) * 1e3
    return {'samples': len(plan.t), 'calls': calls, 'p50_ms': float(np.percentile(times, 50)),
            'p99_ms': float(np.percentile(times, 99)), 'min_ms': float(np.min(times)),
            'first_call_ms': first * 1e3}


def paper_figures(calls=50, repeats=20):
    """Return {'torques': ..., 'plan': ...} of the paper's arm (its planned 1151 samples)."""
    model, urdf = paper_model()
    plan_stats = plan_latency(model, PAPER_REQUEST, calls)
    plan = plan_request(model, PAPER_REQUEST)
    torques = torque_throughput(model, urdf, plan.q, plan.dq, plan.ddq, repeats)
    return {'torques': torques, 'plan': plan_stats}


def _figures(model, urdf, request, calls, repeats):
    """Return plan latency and torque throughput (whole plan and its first 1151 samples)."""
    plan_stats = plan_latency(model, request, calls)
    plan = plan_request(model, request)
    torques = torque_throughput(model, urdf, plan.q, plan.dq, plan.ddq, repeats)
    short = torque_throughput(model, urdf, plan.q[:1151], plan.dq[:1151], plan.ddq[:1151],
                              repeats)
    return {'torques': torques, 'torques_1151': short, 'plan': plan_stats}


def six_r_figures(calls=50, repeats=10, duration=10.0):
    """
    Return {'torques': ..., 'torques_1151': ..., 'plan': ...} of the 6R chain.

    Torques on the planned 10 s trajectory (10001 samples) and on its first 1151 samples.
    """
    model, urdf = six_r_model()
    return _figures(model, urdf, six_r_request(model, duration), calls, repeats)


def puma560(duration=10.0):
    """
    Return (model, urdf, request) of config/puma560.urdf, or None without the files.

    With the motor inertias, gravity and initial positions of config/puma560.yaml. The request: 10
    cm along each axis at constant orientation, in `duration` s.
    """
    urdf_path, yaml_path = REPO / 'config' / 'puma560.urdf', REPO / 'config' / 'puma560.yaml'
    if not urdf_path.exists() or not yaml_path.exists():
        return None
    from primary_controller.control.controller_config import config_from_file
    config = config_from_file(yaml_path)
    model, urdf, q0 = config.model, config.urdf, config.initial_positions
    T0 = tip_frame(model, q0[None])[0]
    request = dict(q_now=q0, start=T0[:3, 3], goal=T0[:3, 3] + [0.1, 0.1, -0.1],
                   duration=duration, start_R=T0[:3, :3], goal_R=T0[:3, :3], rank=6)
    return model, urdf, request


def puma560_figures(calls=50, repeats=10, duration=10.0):
    """Return the figures of `six_r_figures` for the PUMA 560 (see `puma560`), or None."""
    found = puma560(duration)
    return None if found is None else _figures(*found, calls, repeats)


def catalogue_throughput(samples=10000, repeats=5):
    """
    Return one row per 6- and 7-joint chain of the catalogue.

    Ns/sample of Q alone, of Q with its four terms, of pin.rnea per sample on the reduced model,
    and the ratios.
    """
    import pinocchio as pin
    from chains import random_states
    from robot_catalogue import CATALOGUE, pinocchio_reference
    rows = []
    for chain in CATALOGUE:
        urdf = chain.urdf()
        model = load_chain(urdf, chain.base_link, chain.tip_link)
        if model.n not in (6, 7) or chain.file.startswith('data/'):
            continue
        ref = pinocchio_reference(urdf, model)
        model = model.with_extras(gravity=ref.gravity_in_base)
        q, dq, ddq = random_states(model, samples, seed=1)
        q_only = best_time(lambda: dynamics.generalized_forces_Q(model, q, dq, ddq), repeats)
        terms = best_time(lambda: dynamics.generalized_forces(model, q, dq, ddq), repeats)
        rows_pin = [(ref.configuration(a), b, c) for a, b, c in zip(q, dq, ddq)]

        def loop():
            for a, b, c in rows_pin:
                pin.rnea(ref.model, ref.data, a, b, c)
        pin_time = best_time(loop, max(2, repeats // 2))
        error = np.max(np.abs(dynamics.generalized_forces_Q(model, q[:200], dq[:200], ddq[:200])
                              - ref.rnea(q[:200], dq[:200], ddq[:200])))
        rows.append({'robot': chain.name, 'joints': model.n, 'samples': samples,
                     'q_ns': q_only / samples * 1e9, 'terms_ns': terms / samples * 1e9,
                     'pin_ns': pin_time / samples * 1e9, 'ratio_q': pin_time / q_only,
                     'ratio_terms': pin_time / terms, 'max_abs_diff_vs_pin': float(error)})
    return rows


ARM_STARTS = {'panda': [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785],
              'ur5': [0.0, -1.2, 1.5, -1.8, -1.57, 0.0]}
ARM_LINE = [0.1, -0.1, 0.05]      # m, from the start pose, orientation kept


def arm_request(name, duration=2.0):
    """Return (model, urdf, plan_line request) of a 2 s line on a catalogue arm (gravity on)."""
    from robot_catalogue import CATALOGUE
    chain = {c.name: c for c in CATALOGUE}[name]
    urdf = chain.urdf()
    model = load_chain(urdf, chain.base_link, chain.tip_link, gravity=(0.0, 0.0, -9.81))
    q0 = np.array(ARM_STARTS[name])
    T0 = tip_frame(model, q0[None])[0]
    request = dict(q_now=q0, start=T0[:3, 3], goal=T0[:3, 3] + ARM_LINE, duration=duration,
                   start_R=T0[:3, :3], goal_R=T0[:3, :3])
    return model, urdf, request


def arm_plan_latency(calls=30):
    """
    Return plan_line latency (ms) of a 2 s line at 1 kHz on the Panda and the UR5.

    The Panda (7 joints, redundant) and the UR5 (6), in one run, and their ratio.
    """
    out = {}
    for name in ARM_STARTS:
        model, _, request = arm_request(name)
        request['rank'] = 6
        out[name] = plan_latency(model, request, calls)
    out['panda_over_ur5'] = out['panda']['p50_ms'] / out['ur5']['p50_ms']
    return out


def _print_torques(name, t):
    pin = t['pin_ns_per_sample']
    line = f'{name:<24s} N={t["samples"]:<6d} ours {t["ours_ns_per_sample"]:7.1f} ns/sample'
    if pin is not None:
        line += (f' | pin.rnea loop {pin:6.1f} ns/sample: {t["ratio"]:5.2f}x'
                 f' | pin.rnea call alone {t["pin_call_ns_per_sample"]:6.1f}: '
                 f'{t["ratio_call"]:5.2f}x | max|Q - rnea| {t["max_abs_diff_vs_pin"]:.0e} N m')
    print(line)


def _print_plan(name, p):
    print(f'{name:<24s} N={p["samples"]:<6d} plan p50 {p["p50_ms"]:8.2f} ms   p99 '
          f'{p["p99_ms"]:8.2f} ms   min {p["min_ms"]:8.2f} ms   ({p["calls"]} calls; first '
          f'call {p["first_call_ms"]:.1f} ms)')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--calls', type=int, default=50, help='plan_line calls per robot')
    parser.add_argument('--repeats', type=int, default=40, help='throughput repeats')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    args = parser.parse_args(argv)
    results = {'paper_2dof': paper_figures(args.calls, args.repeats),
               'six_r': six_r_figures(args.calls, max(3, args.repeats // 2)),
               'puma560': puma560_figures(args.calls, max(3, args.repeats // 2))}
    if args.json:
        print(json.dumps(results, indent=2))
        return results
    _print_torques('paper 2-DOF torques', results['paper_2dof']['torques'])
    _print_plan('paper 2-DOF plan', results['paper_2dof']['plan'])
    for key, name in (('six_r', '6R (chains.py)'), ('puma560', 'PUMA 560')):
        if results[key] is not None:
            _print_torques(f'{name} torques', results[key]['torques'])
            _print_torques(f'{name} torques', results[key]['torques_1151'])
            _print_plan(f'{name} 10 s line', results[key]['plan'])
    return results


if __name__ == '__main__':
    main()
