# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench: every performance figure of the project, side by side with its rival, in one run.

1. torque throughput of the engine vs pin.rnea per sample (scripts/bench_core.py)
2. plan latency: ~/plan_trajectory (paper request) and ~/check_trajectory (10 s PUMA line)
3. stream quality at 1 kHz for --seconds with the recorder running, vs a plain create_timer:
   at the subscriber (receive times, a normal listener and one under chrt -f 60 beside it) and
   at the writer (rmw's source timestamps: period error, and lateness after each deadline, held
   to the floor measured in the same run: one rclpy publish of the row at the stream's
   priority), with what the tails met (hypervisor steal, the tick thread's preemptions)
4. recorder CPU share, bytes per JointState, messages lost
5. per-tick cost of the controller loop
6. the MuJoCo plant's open-loop tracking of the paper and PUMA 560 plans (scripts/bench_sim.py)

Writes out/bench.json and out/bench.md (the table the README carries). Timing figures are
measured here, never asserted in the test suite. DDS stays on localhost, in a domain of its own.
--only runs some parts (e.g. --only stream,floor,timer: the stream's timing, ~4 windows).
This file is the entry point and runs the parts; the parts live beside it: bench_plans.py
(throughput, plans on the PUMA 560 and real arms), bench_stream.py (the stream runs, the plain
timer, the floor, the 300 s check), bench_sim.py (the plant), bench_figures.py (figures from
the listeners' files), bench_nodes.py (processes, client, listeners), bench_report.py (the table).
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from primary_controller.review.demo_run import localhost_dds

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
from bench_figures import writer_targets  # noqa: E402
from bench_nodes import CONTROLLER_ARGS, FIFO_PRIORITY  # noqa: E402
from bench_plans import bench_arm_plans, bench_check_latency_puma, throughput_rows  # noqa: E402
from bench_report import markdown  # noqa: E402
from bench_stream import (bench_long_check, bench_plain_timer, bench_publish_floor,  # noqa: E402
                          bench_stream_and_latency)
PARTS = ('throughput', 'sim', 'arms', 'stream', 'wait', 'fast', 'long', 'floor', 'timer',
         'puma', 'stress', 'freeze')


def parse_args(argv):
    """Return the parser and the parsed command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=str(REPO / 'out'))
    p.add_argument('--seconds', type=float, default=60.0, help='stream window, s (default 60)')
    p.add_argument('--plan-calls', type=int, default=50)
    p.add_argument('--check-calls', type=int, default=50)
    p.add_argument('--controller-arg', action='append', default=[], metavar='NAME:=VALUE',
                   help='a controller_node parameter for the stream runs (repeatable)')
    p.add_argument('--floor-seconds', type=float, default=None,
                   help='how long the floor publishes, s (default: --seconds, so that its max '
                   'is over as long a time as the stream windows)')
    p.add_argument('--only', default='', metavar='PART,...',
                   help=f'run only these parts (default all): {",".join(PARTS)}; e.g. '
                   "'stream,floor,timer' for the stream's timing")
    p.add_argument('--fifo-priority', type=int, default=FIFO_PRIORITY[0],
                   help='SCHED_FIFO priority of the second listener (chrt -f; default '
                   f'{FIFO_PRIORITY[0]}); 0: the normal listener only')
    return p, p.parse_args(argv)


def machine():
    """Return what the figures were measured on: CPU, cores, Python, numpy, Pinocchio."""
    out = {'cpu': _cpu_name(), 'cores': os.cpu_count(), 'python': platform.python_version(),
           'numpy': np.__version__}
    try:
        import pinocchio
        out['pinocchio'] = pinocchio.__version__
    except ImportError:
        pass
    return out


def run_parts(want, args, out, res):
    """Run the parts in want, in make bench's order, each printing its line; fill res."""
    if 'throughput' in want:
        print('1/5 torque throughput ...', flush=True)
        res['throughput'] = throughput_rows()
        import bench_core
        res['catalogue_throughput'] = bench_core.catalogue_throughput()
    if 'sim' in want:
        print('6 plant tracking (MuJoCo, offline): paper and PUMA 560 ...', flush=True)
        import bench_sim
        res['sim_tracking'] = bench_sim.tracking_rows()
    if 'arms' in want:
        print(f'1/5 plans on real arms (Panda, UR5), {args.check_calls} calls each ...',
              flush=True)
        res['arm_plans'] = bench_arm_plans(out, args.check_calls)
    if 'stream' in want:
        print(f'3-5/5 stream {args.seconds:g} s with the recorder ...', flush=True)
        res['stream_run'] = bench_stream_and_latency(out, args.seconds, 0, '_idle')
        print(f'2/5 {args.plan_calls} paper plans, stream and recorder running ...', flush=True)
        res['plan_run'] = bench_stream_and_latency(out, args.seconds, args.plan_calls,
                                                   '_plans')
    if 'wait' in want:
        print(f'2/5 {args.plan_calls} paper plans with spin_margin_us 0 (wait only) ...',
              flush=True)
        res['wait_run'] = bench_stream_and_latency(out, args.seconds, args.plan_calls, '_wait',
                                                   extra_args=['spin_margin_us:=0.0'])
    if 'fast' in want:
        print('3/5 stream at 5 kHz, 30 s, during plans ...', flush=True)
        res['fast_run'] = bench_stream_and_latency(out, 30.0, 20, '_5khz', rate=5000.0)
    if 'long' in want:
        print('3/5 a 300 s check while the stream runs ...', flush=True)
        res['long_check'] = bench_long_check(out)
    if 'floor' in want:
        floor_s = args.seconds if args.floor_seconds is None else args.floor_seconds
        print(f'3/5 the floor: one publish to one reader, {floor_s:g} s ...', flush=True)
        res['publish_floor'] = bench_publish_floor(out, int(round(floor_s * 1000)))
    if {'stream', 'floor'} <= want:
        res['writer_lateness_targets'] = writer_targets(res)
    if 'timer' in want:
        print(f'3/5 plain create_timer rival {args.seconds:g} s ...', flush=True)
        res['plain_timer'] = bench_plain_timer(out, args.seconds)
    if 'puma' in want:
        print(f'2/5 PUMA 560 check latency, {args.check_calls} calls ...', flush=True)
        res['puma_check_ms'] = bench_check_latency_puma(out, args.check_calls)
    if 'stress' in want:
        print('readers joining and leaving a 20 s motion, per middleware, with and without two '
              'CPU hogs ...', flush=True)
        import bench_stress
        res['stress'] = bench_stress.run(out)
    if 'freeze' in want:
        print('100 freezes of the stream mid-motion: rows out later than the skip limit ...',
              flush=True)
        res['freeze'] = _freeze_lines(out)


def _freeze_lines(out):
    """Run scripts/bench_freeze.py (100 freezes); return its closing lines."""
    done = subprocess.run([sys.executable, str(REPO / 'scripts' / 'bench_freeze.py'),
                           '--freezes', '100', '--out', str(Path(out) / 'bench_freeze.npz')],
                          capture_output=True, text=True, timeout=3600)
    lines = done.stdout.strip().splitlines()[-3:] or [f'bench_freeze failed: {done.stderr[-300:]}']
    for line in lines:
        print(line, flush=True)
    return lines


def main(argv=None):
    """Run the parts asked for; write out/bench.json and out/bench.md; print the table."""
    p, args = parse_args(argv)
    FIFO_PRIORITY[0] = args.fifo_priority
    if args.controller_arg:
        CONTROLLER_ARGS.extend(['--ros-args'] + [x for a in args.controller_arg
                                                 for x in ('-p', a)])
    out = Path(args.out)
    (out / 'bench_logs').mkdir(parents=True, exist_ok=True)     # every part writes its logs here
    localhost_dds()     # before rclpy starts: DDS on localhost, a domain of our own (inherited)
    res = {'date': time.strftime('%Y-%m-%d'), 'machine': machine()}
    want = set(args.only.split(',')) if args.only else set(PARTS)
    if want - set(PARTS):
        p.error(f'--only: unknown parts {sorted(want - set(PARTS))}; parts: {",".join(PARTS)}')
    run_parts(want, args, out, res)
    (out / 'bench.json').write_text(json.dumps(res, indent=2), encoding='utf-8')
    table = markdown(res)
    (out / 'bench.md').write_text(table, encoding='utf-8')
    print(table)
    print(f'wrote {out / "bench.json"} and {out / "bench.md"}')
    return 0


def _cpu_name():
    try:
        for line in open('/proc/cpuinfo'):
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown CPU'


if __name__ == '__main__':
    sys.exit(main())
