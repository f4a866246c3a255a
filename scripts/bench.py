"""
make bench: every performance figure of the project, side by side with its rival, in one run.

1. torque throughput of the engine vs pin.rnea per sample (scripts/bench_core.py)
2. plan latency: ~/plan_trajectory (paper request) and ~/check_trajectory (10 s PUMA line)
3. stream quality at 1 kHz for --seconds with the recorder running, vs a plain create_timer
4. recorder CPU share, bytes per JointState, messages lost
5. per-tick cost of the controller loop
6. the MuJoCo plant's open-loop tracking of the paper and PUMA 560 plans (scripts/bench_sim.py)

Writes out/bench.json and out/bench.md (the table the README carries). Timing figures are
measured here, never asserted in the test suite. DDS stays on localhost, in a domain of its own.
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from primary_controller.review.demo_run import interrupt, localhost_dds

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BIN = Path(sys.executable).parent
sys.path.insert(0, str(HERE))
CONTROLLER_ARGS = []     # --controller-arg NAME:=VALUE adds -p NAME:=VALUE


def percentiles(values, ps=(50, 99)):
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {f'p{p}': float('nan') for p in ps} | {'max': float('nan')}
    out = {f'p{p}': float(np.percentile(values, p)) for p in ps}
    out['max'] = float(values.max())
    return out


def cpu_seconds(pid):
    """Return utime + stime of a process, s (from /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def start(args, log):
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ))


def stop(proc, timeout=20.0):
    return interrupt(proc, timeout)[0]


class Client:
    """A bench-side rclpy node: plan calls, diagnostics, graph waits."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.srv import GetPlan
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node('bench_client')
        self.plan = self.node.create_client(GetPlan, '/primary_controller/plan_trajectory')
        self.check = self.node.create_client(GetPlan, '/primary_controller/check_trajectory')
        self.status = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('controller'):
                self.status = {kv.key: kv.value for kv in s.values}

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            left = max(0.0, deadline - time.monotonic())
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, left))

    def call(self, client, request, timeout=30.0):
        t0 = time.perf_counter()
        future = client.call_async(request)
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        dt = time.perf_counter() - t0
        if not future.done():
            raise RuntimeError('no response')
        return future.result(), dt

    def wait_service(self, client, timeout=30.0):
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'service {client.srv_name} not available')

    def wait_subscribers(self, topic, n, timeout=30.0):
        deadline = time.monotonic() + timeout
        while self.node.count_subscribers(topic) < n:
            if time.monotonic() > deadline:
                raise RuntimeError(f'{topic}: fewer than {n} subscribers')
            self.spin_for(0.1)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def stream_figures(npz, rate, t_from=None, t_to=None, grid=True):
    """Return stream quality from a listener file: counts, missing/duplicates, period error."""
    d = np.load(npz)
    stamps, received = d['stamps'], d['received']
    if t_from is not None:
        keep = (stamps >= t_from) & (stamps <= t_to)
        stamps, received = stamps[keep], received[keep]
    period_ns = 1e9 / rate
    out = {'received': int(len(stamps))}
    if grid and len(stamps):
        k = np.round((stamps - stamps.min()) / period_ns).astype(np.int64)
        counts = np.bincount(k)
        out['missing'] = int(np.count_nonzero(counts == 0))
        out['duplicated'] = int(np.sum(counts[counts > 1] - 1))
        out['expected_from_stamps'] = int(k.max() + 1)
    order = np.argsort(received, kind='stable')
    err_us = np.abs(np.diff(received[order]) - period_ns) * 1e-3
    out['period_error_us'] = percentiles(err_us)
    out['latency_us'] = percentiles((received - stamps) * 1e-3) if grid else None
    return out


def bench_stream_and_latency(out, seconds, plan_calls, tag='', rate=1000.0, extra_args=()):
    """
    Return the stream, plan and recorder figures of one run with the recorder and a listener.

    Controller + recorder + independent listener for `seconds` (longer if the plan_calls paper
    plans, back and forth, need it). extra_args: more controller parameters (NAME:=VALUE).
    """
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message, serialize_message
    from primary_controller.ros.plan_client import build_request
    logs = out / 'bench_logs'
    logs.mkdir(parents=True, exist_ok=True)
    rec_dir = out / f'bench_recordings{tag}'
    if rec_dir.exists():
        import shutil
        shutil.rmtree(rec_dir)
    ctrl_log = logs / f'controller{tag}.log'
    args = list(CONTROLLER_ARGS)
    if rate != 1000.0 or extra_args:
        args = (args or ['--ros-args']) + ['-p', f'rate_hz:={rate!r}']
        args += [x for a in extra_args for x in ('-p', a)]
    ctrl = start([str(BIN / 'controller_node')] + args, open(ctrl_log, 'w'))
    rec = start([str(BIN / 'recorder_node'), '--ros-args', '-p', f'output_dir:={rec_dir}',
                 '-p', 'split:=continuous'], open(logs / f'recorder{tag}.log', 'w'))
    npz = out / f'bench_stream{tag}.npz'
    lst = start([sys.executable, str(HERE / 'bench_listener.py'), '--out', str(npz)],
                open(logs / f'listener{tag}.log', 'w'))
    client = Client()
    result = {'rate_hz': rate}
    try:
        client.wait_service(client.plan)
        client.wait_subscribers('/joint_states', 2)
        client.spin_for(2.0)
        window_start_ns = time.time_ns()
        cpu0, wall0 = cpu_seconds(rec.pid), time.monotonic()
        ticks0 = None
        while ticks0 is None:
            client.spin_for(0.2)
            ticks0 = int(client.status['ticks']) if 'ticks' in client.status else None
        latencies, conversions, accepted = [], [], 0
        t_end_wall = time.monotonic() + max(seconds, plan_calls * 1.45 + 1.0)
        forward = True
        while time.monotonic() < t_end_wall:
            if accepted < plan_calls:
                a, b = ((0.5, 0.3), (0.5, 0.5)) if forward else ((0.5, 0.5), (0.5, 0.3))
                response, dt = client.call(client.plan, build_request(a, b, 1.15))
                if response.plan.poses:
                    latencies.append(dt)
                    accepted += 1
                    forward = not forward
                    if len(conversions) < 10:
                        # What rclpy spent turning the response into Python objects here.
                        data = serialize_message(response.plan)
                        t0 = time.perf_counter()
                        deserialize_message(data, PathMsg)
                        conversions.append(time.perf_counter() - t0)
                    client.spin_for(1.15 + 0.15)
                    continue
            client.spin_for(0.5)
        client.spin_for(1.2)   # the last diagnostics of the window
        status = dict(client.status)
        ticks1 = int(status['ticks'])
        wall = time.monotonic() - wall0
        cpu = cpu_seconds(rec.pid) - cpu0
        window_end_ns = time.time_ns()
        result['plan_latency_paper_ms'] = percentiles(np.array(latencies) * 1e3)
        result['plan_latency_paper_ms']['calls'] = len(latencies)
        result['response_conversion_in_caller_ms'] = percentiles(np.array(conversions) * 1e3)
        result['tick_cost_us'] = {k: float(status.get(f'tick_cost_{k}_us', 'nan'))
                                  for k in ('p50', 'p99', 'max')}
        result['tick_cost_us']['window'] = 'every tick since the start (1 us bins)'
        result['publish_lateness_us'] = {k: float(status.get(f'publish_lateness_{k}_us', 'nan'))
                                         for k in ('p50', 'p99', 'max')}
        result['publish_lateness_us']['what'] = ('deadline to the last publish call of the tick '
                                                 'returned, every tick since the start')
        result['wake_lateness_max_us'] = float(status.get('max_lateness_us', 'nan'))
        result['stream_scheduling'] = status.get('stream_scheduling', '?')
        result['controller_late_ticks'] = int(status.get('late_ticks', -1))
        result['published_in_window'] = ticks1 - ticks0
        result['recorder_cpu_share'] = cpu / wall
        result['window_s'] = wall
    finally:
        client.close()
        stop(lst)
        rc_rec = stop(rec)
        stop(ctrl)
    result['recorder_exit'] = rc_rec
    text = ctrl_log.read_text()
    answered = [float(v) for v in re.findall(r'answered after ([0-9.]+) ms', text)]
    result['plan_callback_ms'] = percentiles(answered)
    handed = [float(v) for v in re.findall(r'handed over in ([0-9.]+) ms', text)]
    result['plan_hand_over_ms'] = percentiles(handed)
    d = np.load(npz)
    heard = np.unique(d['stamps'])
    files = sorted(rec_dir.glob('*/*.mcap'))
    recorded = np.zeros(0, dtype=np.int64)
    if files:
        import struct
        from mcap.reader import make_reader
        with open(files[0], 'rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            stamps = [struct.unpack_from('<iI', m.data, 4)
                      for _, _, m in reader.iter_messages(topics=['/joint_states'])]
            recorded = np.array([sec * 1_000_000_000 + nsec for sec, nsec in stamps],
                                dtype=np.int64)
        size = files[0].stat().st_size
        total = summary.statistics.message_count
        result['recorder'] = {'file': str(files[0]), 'file_bytes': size, 'messages': int(total),
                              'bytes_per_message_on_disk': size / max(total, 1),
                              'joint_state_cdr_bytes': 116}
    # Compare over the stamps both the listener and the recorder cover.
    lo = max(heard.min(), recorded.min()) if recorded.size else heard.min()
    hi = min(heard.max(), recorded.max()) if recorded.size else heard.max()
    period_ns = 1e9 / rate
    stream = stream_figures(npz, rate, lo, hi)
    rec_in = np.unique(recorded[(recorded >= lo) & (recorded <= hi)])
    heard_in = heard[(heard >= lo) & (heard <= hi)]
    stream['expected'] = int(round((hi - lo) / period_ns)) + 1
    stream['recorded'] = int(rec_in.size)
    stream['recorder_lost'] = int(np.setdiff1d(heard_in, rec_in).size)
    stream['listener_lost_but_recorded'] = int(np.setdiff1d(rec_in, heard_in).size)
    result['stream'] = stream
    # The measurement window alone: from 2 s after every subscriber matched to the end.
    result['stream_window'] = stream_figures(npz, rate, max(lo, window_start_ns),
                                             min(hi, window_end_ns))
    return result


def bench_plain_timer(out, seconds):
    """
    Return the figures of the rival: a plain create_timer publisher of the same message.

    With the same listener and the recorder running, as for our stream; 'window' from 2 s after
    both subscribers matched, as for our stream's window.
    """
    logs = out / 'bench_logs'
    rec_dir = out / 'bench_recordings_timer'
    pub = start([sys.executable, str(HERE / 'bench_timer_pub.py')],
                open(logs / 'timer_pub.log', 'w'))
    rec = start([str(BIN / 'recorder_node'), '--ros-args', '-p', f'output_dir:={rec_dir}',
                 '-p', 'split:=continuous'], open(logs / 'recorder_timer.log', 'w'))
    lst = start([sys.executable, str(HERE / 'bench_listener.py'), '--out',
                 str(out / 'bench_timer.npz')], open(logs / 'listener_timer.log', 'w'))
    client = Client()
    try:
        client.wait_subscribers('/joint_states', 2)
        client.spin_for(2.0)
        window_start_ns = time.time_ns()
        client.spin_for(seconds)
        window_end_ns = time.time_ns()
    finally:
        client.close()
        stop(lst)
        stop(rec)
        stop(pub)
    fig = stream_figures(out / 'bench_timer.npz', 1000.0, grid=False)
    fig['window'] = stream_figures(out / 'bench_timer.npz', 1000.0, window_start_ns,
                                   window_end_ns, grid=False)
    # The listener runs before and after the window: count what it got within the window.
    fig['expected'] = int(round((window_end_ns - window_start_ns) * 1e-6))
    fig['received_in_window'] = fig['window']['received']
    return fig


def _rss_mb(pid, key='VmRSS'):
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith(key + ':'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def _steal_ticks():
    with open('/proc/stat') as f:
        return int(f.readline().split()[8])


def bench_long_check(out, duration=300.0):
    """
    Return what a 300 s ~/check_trajectory of the paper arm (300 001 samples) does.

    The stream's longest pause (the listener's source timestamps, i.e. publish times) during
    the call, the stream's wake-up lateness, the controller's resident memory idle / peak /
    after, and the hypervisor's steal time meanwhile.
    """
    from primary_controller.ros.plan_client import build_request
    logs = out / 'bench_logs'
    ctrl = start([str(BIN / 'controller_node')], open(logs / 'controller_long.log', 'w'))
    npz = out / 'bench_long.npz'
    lst = start([sys.executable, str(HERE / 'bench_listener.py'), '--out', str(npz)],
                open(logs / 'listener_long.log', 'w'))
    client = Client()
    try:
        client.wait_service(client.check)
        client.wait_subscribers('/joint_states', 1)
        client.call(client.check, build_request((0.5, 0.3), (0.5, 0.5), 1.15))
        client.spin_for(2.0)
        idle = _rss_mb(ctrl.pid)
        before = dict(client.status)
        steal0, t0 = _steal_ticks(), time.time_ns()
        request = build_request((0.5, 0.3), (0.5, 0.5), duration)
        response, dt = client.call(client.check, request, timeout=300.0)
        t1, steal1 = time.time_ns(), _steal_ticks()
        peak = _rss_mb(ctrl.pid, 'VmHWM')
        client.spin_for(2.5)
        after = _rss_mb(ctrl.pid)
        status = dict(client.status)
    finally:
        client.close()
        stop(lst)
        stop(ctrl)
    d = np.load(npz)
    sources = np.sort(d['sources'][(d['sources'] >= t0) & (d['sources'] <= t1)])
    return {'samples': len(response.plan.poses), 'call_s': dt,
            'longest_pause_ms': float((np.diff(sources).max() - 1e6) * 1e-6),
            'wake_lateness_max_us_before': float(before.get('max_lateness_us', 'nan')),
            'wake_lateness_max_us_after': float(status.get('max_lateness_us', 'nan')),
            'rss_mb': {'idle': idle, 'peak': peak, 'after': after},
            'steal_ms': (steal1 - steal0) * 1000.0 / os.sysconf('SC_CLK_TCK')}


def bench_publish_floor(out, samples=3000):
    """Return the cost of one rclpy publish of the JointState row to one reader (the floor)."""
    proc = subprocess.run([sys.executable, str(HERE / 'bench_publish_floor.py'), '--samples',
                           str(samples)], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f'bench_publish_floor failed: {proc.stderr.strip()[-500:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_check_latency_puma(out, calls):
    """~/check_trajectory on the PUMA 560: a 10 s line at 1 kHz (10001 samples)."""
    from primary_controller.ros.plan_client import build_request
    logs = out / 'bench_logs'
    ctrl = start([str(BIN / 'controller_node'), '--ros-args', '--params-file',
                  str(REPO / 'config' / 'puma560.yaml')], open(logs / 'controller_puma.log', 'w'))
    client = Client()
    times = []
    try:
        client.wait_service(client.check)
        import bench_core
        _, _, line = bench_core.puma560()
        x0, R0 = line['start'], line['start_R']
        request = build_request(x0, line['goal'], line['duration'])
        from primary_controller.core.trajectory import matrix_quaternion
        x, y, z, w = matrix_quaternion(R0)[0]
        for pose in (request.start.pose, request.goal.pose):
            pose.orientation.w, pose.orientation.x = w, x
            pose.orientation.y, pose.orientation.z = y, z
        for _ in range(calls):
            response, dt = client.call(client.check, request, timeout=120.0)
            if not response.plan.poses:
                raise RuntimeError('the PUMA check request was rejected: see '
                                   f'{logs / "controller_puma.log"}')
            times.append(dt)
    finally:
        client.close()
        stop(ctrl)
    fig = percentiles(np.array(times) * 1e3)
    fig['calls'] = len(times)
    fig['samples'] = 10001
    return fig


def bench_arm_plans(out, calls):
    """
    Return ~/check_trajectory times of a 2 s line at 1 kHz on the Panda and the UR5.

    The Panda (7 joints, redundant, hand locked) and the UR5 (6), real files of example-robot-data,
    one node after the other in this run: the callback's planning and answer times from the node
    log, and call to response.
    """
    import bench_core
    import yaml
    from robot_catalogue import CATALOGUE
    from primary_controller.ros.plan_client import build_request
    chains = {c.name: c for c in CATALOGUE}
    logs = out / 'bench_logs'
    logs.mkdir(parents=True, exist_ok=True)
    result = {}
    for name, q0 in bench_core.ARM_STARTS.items():
        chain = chains[name]
        model, _, line = bench_core.arm_request(name)
        params = {'robot_description_file': str(chain.path()), 'base_link': chain.base_link,
                  'tip_link': chain.tip_link, 'motor_inertias': [0.0] * model.n,
                  'gravity': [0.0, 0.0, -9.81], 'initial_positions': [float(v) for v in q0]}
        params_file = out / f'bench_{name}.yaml'
        params_file.write_text(yaml.safe_dump(
            {'primary_controller': {'ros__parameters': params}}), encoding='utf-8')
        log = logs / f'controller_{name}.log'
        ctrl = start([str(BIN / 'controller_node'), '--ros-args', '--params-file',
                      str(params_file)], open(log, 'w'))
        client = Client()
        times = []
        try:
            client.wait_service(client.check)
            request = build_request(line['start'], line['goal'], line['duration'])
            for _ in range(calls):
                response, dt = client.call(client.check, request, timeout=60.0)
                if not response.plan.poses:
                    raise RuntimeError(f'the {name} check request was rejected: see {log}')
                times.append(dt)
        finally:
            client.close()
            stop(ctrl)
        text = log.read_text()
        planned = [float(v) for v in re.findall(r'check passed.*planned in ([0-9.]+) ms', text)]
        answered = [float(v) for v in re.findall(r'check passed.*answered after ([0-9.]+) ms',
                                                 text)]
        result[name] = {'joints': model.n, 'samples': 2001,
                        'planned_ms': percentiles(planned), 'answered_ms': percentiles(answered),
                        'call_ms': percentiles(np.array(times) * 1e3), 'calls': len(times)}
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


def markdown(res):
    """Return the Markdown table of the results."""
    m = res['machine']
    rows = [f'Measured {res["date"]} on {m["cpu"]} ({m["cores"]} cores), Python {m["python"]}, '
            f'numpy {m["numpy"]}, Pinocchio {m.get("pinocchio", "?")}.', '',
            '| figure | ours | rival | ratio / target |', '|---|---|---|---|']
    cat = res.get('catalogue_throughput', [])
    if cat:
        worst = min(cat, key=lambda r: r['ratio_q'])
        rows.append(f'| torque throughput Q, {len(cat)} real 6- and 7-joint chains (example-robot-'
                    f'data), {cat[0]["samples"]} samples: worst ({worst["robot"]}) | '
                    f'{worst["q_ns"]:.0f} ns/sample | pin.rnea {worst["pin_ns"]:.0f} ns/sample '
                    f'| {worst["ratio_q"]:.2f}× (target ≥ 2×; all: '
                    f'{min(r["ratio_q"] for r in cat):.2f}–'
                    f'{max(r["ratio_q"] for r in cat):.2f}×) |')
        worst = min(cat, key=lambda r: r['ratio_terms'])
        rows.append(f'| the same, Q with its four terms (what a plan computes): worst '
                    f'({worst["robot"]}) | {worst["terms_ns"]:.0f} ns/sample | pin.rnea '
                    f'{worst["pin_ns"]:.0f} ns/sample (Q only) | {worst["ratio_terms"]:.2f}× '
                    f'(all: {min(r["ratio_terms"] for r in cat):.2f}–'
                    f'{max(r["ratio_terms"] for r in cat):.2f}×) |')
    arms = res.get('arm_plans')
    if arms:
        pa, ur = arms['panda'], arms['ur5']
        rows.append(f'| plan, 2 s line at 1 kHz (2001 samples), ~/check_trajectory inside the '
                    f'node (answered after), Panda 7 joints / UR5 6 joints | p50 '
                    f'{pa["answered_ms"]["p50"]:.1f} / {ur["answered_ms"]["p50"]:.1f} ms, p99 '
                    f'{pa["answered_ms"]["p99"]:.1f} / {ur["answered_ms"]["p99"]:.1f} ms '
                    f'(planning alone p50 {pa["planned_ms"]["p50"]:.1f} / '
                    f'{ur["planned_ms"]["p50"]:.1f} ms) | | Panda ≤ 50 ms, Panda / UR5 '
                    f'{arms["panda_over_ur5"]:.2f} (target ≤ 2) |')
    for r in res.get('throughput', []):
        rows.append(f'| torque throughput, {r["robot"]}, {r["samples"]} samples | '
                    f'{r["ours_ns"]:.0f} ns/sample | pin.rnea {r["pin_ns"]:.0f} ns/sample | '
                    f'{r["ratio"]:.2f}× (target ≥ {r["target"]}×) |')
        if r.get('closed_form_ns'):
            rows.append(f'| closed form eq. (20)-(24), {r["robot"]} | '
                        f'{r["closed_form_ns"]:.0f} ns/sample | | |')
    if res.get('sim_tracking'):
        import bench_sim
        rows.extend(bench_sim.markdown_rows(res['sim_tracking']))
    s, sp = res['stream_run'], res['plan_run']
    lat, cb = sp['plan_latency_paper_ms'], sp['plan_callback_ms']
    conv = sp.get('response_conversion_in_caller_ms', {})
    rows.append(f'| plan latency, paper request (1151 samples), ~/plan_trajectory, call to '
                f'response (stream and recorder running) | p50 {lat["p50"]:.1f} ms, p99 '
                f'{lat["p99"]:.1f} ms ({lat["calls"]} calls); inside the node p50 '
                f'{cb["p50"]:.1f} ms, p99 {cb["p99"]:.1f} ms; rclpy turning the 1151 poses '
                f'into Python objects in the caller p50 {conv.get("p50", float("nan")):.1f} ms '
                '| | target p50 ≤ 15 ms, p99 ≤ 40 ms |')
    pl = res['puma_check_ms']
    rows.append(f'| plan latency, PUMA 560 10 s line (10001 samples), ~/check_trajectory | p50 '
                f'{pl["p50"]:.0f} ms, p99 {pl["p99"]:.0f} ms ({pl["calls"]} calls) | | |')
    tm = res['plain_timer']
    runs = [('idle', s), (f'during {lat["calls"]} plans', sp)]
    if 'wait_run' in res:
        runs.append((f'during {res["wait_run"]["plan_latency_paper_ms"]["calls"]} plans, '
                     'spin_margin_us 0', res['wait_run']))
    for label, run in runs:
        st, win = run['stream'], run.get('stream_window', run['stream'])
        rows.append(f'| stream at 1 kHz with the recorder, {label}: {st["expected"]} samples '
                    f'expected, received by a listener / recorded | {st["received"]} / '
                    f'{st["recorded"]} | plain timer: received {tm["received_in_window"]} of '
                    f'{tm["expected"]} | |')
        rows.append(f'| stream missing / duplicated samples ({label}) | {st["missing"]} / '
                    f'{st["duplicated"]} | | target 0 / 0 |')
        pe, pt = win['period_error_us'], tm.get('window', tm)['period_error_us']
        rows.append(f'| period error at the subscriber (receive times), {label}, measurement '
                    f'window: p50 / p99 / max | {pe["p50"]:.0f} / {pe["p99"]:.0f} / '
                    f'{pe["max"]:.0f} µs | {pt["p50"]:.0f} / {pt["p99"]:.0f} / {pt["max"]:.0f} µs '
                    f'| p99 ratio {pe["p99"] / pt["p99"]:.2f} (target ≤ 0.5); max target ≤ '
                    '2000 µs during plans |')
        rows.append(f'| the same from the first sample on (start-up matching included): max | '
                    f'{st["period_error_us"]["max"]:.0f} µs | '
                    f'{tm["period_error_us"]["max"]:.0f} µs | |')
        rows.append(f'| recorder: JointStates the listener got but the file lacks ({label}) | '
                    f'{st["recorder_lost"]} | | target 0 |')
        pub = run.get('publish_lateness_us')
        if pub:
            rows.append(f'| publisher lateness, deadline → last publish returned ({label}, every '
                        f'tick) p50 / p99 / max | {pub["p50"]:.0f} / {pub["p99"]:.0f} / '
                        f'{pub["max"]:.0f} µs | | target p99 ≤ 50 µs, max ≤ 500 µs |')
        tc = run['tick_cost_us']
        rows.append(f'| stream per-tick cost, woke → published ({label}) p50 / p99 / max | '
                    f'{tc["p50"]:.0f} / {tc["p99"]:.0f} / {tc["max"]:.0f} µs | | of a 1000 µs '
                    'period |')
    fast = res.get('fast_run')
    if fast:
        st = fast['stream']
        rows.append(f'| stream at {fast["rate_hz"]:g} Hz for {fast["window_s"]:.0f} s during '
                    f'{fast["plan_latency_paper_ms"]["calls"]} plans: missing / duplicated / '
                    f'unrecorded of {st["expected"]} | {st["missing"]} / {st["duplicated"]} / '
                    f'{st["recorder_lost"]} | | target 0 missing |')
    long = res.get('long_check')
    if long:
        m = long['rss_mb']
        rows.append(f'| a 300 s ~/check_trajectory ({long["samples"]} samples, answered in '
                    f'{long["call_s"]:.1f} s): the stream\'s longest pause meanwhile; the '
                    f'controller\'s memory idle / peak / after | {long["longest_pause_ms"]:.1f} '
                    f'ms; {m["idle"]:.0f} / {m["peak"]:.0f} / {m["after"]:.0f} MB (hypervisor '
                    f'steal meanwhile {long["steal_ms"]:.0f} ms) | | pause ≤ 2 ms; after ≤ idle '
                    '+ 50 MB |')
    floor = res.get('publish_floor')
    if floor:
        rows.append(f'| floor: one rclpy publish of the 116 B JointState row to one reader '
                    f'({floor["scheduling"]}, 1 kHz) p50 / p99 / max | {floor["p50"]:.0f} / '
                    f'{floor["p99"]:.0f} / {floor["max"]:.0f} µs | | what DDS costs here |')
    rec = s.get('recorder', {})
    rows.append(f'| recorder CPU share of one core (idle stream) | '
                f'{100 * s["recorder_cpu_share"]:.0f} % | | |')
    if rec:
        rows.append(f'| recorder bytes per message on disk (zstd); JointState CDR size | '
                    f'{rec["bytes_per_message_on_disk"]:.1f} B; {rec["joint_state_cdr_bytes"]} '
                    f'B | | |')
    return '\n'.join(rows) + '\n'


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=str(REPO / 'out'))
    p.add_argument('--seconds', type=float, default=60.0, help='stream window, s (default 60)')
    p.add_argument('--plan-calls', type=int, default=50)
    p.add_argument('--check-calls', type=int, default=50)
    p.add_argument('--controller-arg', action='append', default=[], metavar='NAME:=VALUE',
                   help='a controller_node parameter for the stream runs (repeatable)')
    args = p.parse_args(argv)
    if args.controller_arg:
        CONTROLLER_ARGS.extend(['--ros-args'] + [x for a in args.controller_arg
                                                 for x in ('-p', a)])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    localhost_dds()     # before rclpy starts: DDS on localhost, a domain of our own (inherited)
    import numpy
    res = {'date': time.strftime('%Y-%m-%d'), 'machine': {
        'cpu': _cpu_name(), 'cores': os.cpu_count(), 'python': platform.python_version(),
        'numpy': numpy.__version__}}
    try:
        import pinocchio
        res['machine']['pinocchio'] = pinocchio.__version__
    except ImportError:
        pass
    print('1/5 torque throughput ...', flush=True)
    res['throughput'] = throughput_rows()
    import bench_core
    res['catalogue_throughput'] = bench_core.catalogue_throughput()
    print('6 plant tracking (MuJoCo, offline): paper and PUMA 560 ...', flush=True)
    import bench_sim
    res['sim_tracking'] = bench_sim.tracking_rows()
    print(f'1/5 plans on real arms (Panda, UR5), {args.check_calls} calls each ...', flush=True)
    res['arm_plans'] = bench_arm_plans(out, args.check_calls)
    print(f'3-5/5 stream {args.seconds:g} s with the recorder ...', flush=True)
    res['stream_run'] = bench_stream_and_latency(out, args.seconds, 0, '_idle')
    print(f'2/5 {args.plan_calls} paper plans, stream and recorder running ...', flush=True)
    res['plan_run'] = bench_stream_and_latency(out, args.seconds, args.plan_calls, '_plans')
    print(f'2/5 {args.plan_calls} paper plans with spin_margin_us 0 (wait only) ...', flush=True)
    res['wait_run'] = bench_stream_and_latency(out, args.seconds, args.plan_calls, '_wait',
                                               extra_args=['spin_margin_us:=0.0'])
    print('3/5 stream at 5 kHz, 30 s, during plans ...', flush=True)
    res['fast_run'] = bench_stream_and_latency(out, 30.0, 20, '_5khz', rate=5000.0)
    print('3/5 a 300 s check while the stream runs ...', flush=True)
    res['long_check'] = bench_long_check(out)
    print('3/5 the floor: one publish to one reader ...', flush=True)
    res['publish_floor'] = bench_publish_floor(out)
    print(f'3/5 plain create_timer rival {args.seconds:g} s ...', flush=True)
    res['plain_timer'] = bench_plain_timer(out, args.seconds)
    print(f'2/5 PUMA 560 check latency, {args.check_calls} calls ...', flush=True)
    res['puma_check_ms'] = bench_check_latency_puma(out, args.check_calls)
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
