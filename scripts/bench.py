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
from bench_proc import (cpu_seconds, load_now, load_since, main_thread, since,  # noqa: E402
                        status_field, steal_ticks, ticks_ms)
CONTROLLER_ARGS = []     # --controller-arg NAME:=VALUE adds -p NAME:=VALUE
PARTS = ('throughput', 'sim', 'arms', 'stream', 'wait', 'fast', 'long', 'floor', 'timer',
         'puma')


def percentiles(values, ps=(50, 99)):
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {f'p{p}': float('nan') for p in ps} | {'max': float('nan')}
    out = {f'p{p}': float(np.percentile(values, p)) for p in ps}
    out['max'] = float(values.max())
    return out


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
        """Wait for n subscribers (n: an int, or a callable asked again at every look)."""
        deadline = time.monotonic() + timeout
        while self.node.count_subscribers(topic) < (need := n() if callable(n) else n):
            if time.monotonic() > deadline:
                raise RuntimeError(f'{topic}: fewer than {need} subscribers')
            self.spin_for(0.1)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def grid_counts(stamps, period_ns):
    """Return missing / duplicated / expected samples of stamps on the deadline grid."""
    k = np.round((stamps - stamps.min()) / period_ns).astype(np.int64)
    counts = np.bincount(k)
    return {'missing': int(np.count_nonzero(counts == 0)),
            'duplicated': int(np.sum(counts[counts > 1] - 1)),
            'expected_from_stamps': int(k.max() + 1)}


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
        out |= grid_counts(stamps, period_ns)
    order = np.argsort(received, kind='stable')
    err_us = np.abs(np.diff(received[order]) - period_ns) * 1e-3
    out['period_error_us'] = percentiles(err_us)
    out['latency_us'] = percentiles((received - stamps) * 1e-3) if grid else None
    return out


def written_samples(npzs, t_from=None, t_to=None):
    """
    Return (stamps, sources) of the samples any of the listener files has, once each, by stamp.

    sources: rmw's source timestamps, the writer's clock when it wrote each sample (the same
    for every reader of it); t_from, t_to: the stamps kept.
    """
    files = [np.load(f) for f in npzs]
    stamps = np.concatenate([d['stamps'] for d in files])
    sources = np.concatenate([d['sources'] for d in files])
    if t_from is not None:
        keep = (stamps >= t_from) & (stamps <= t_to)
        stamps, sources = stamps[keep], sources[keep]
    stamps, first = np.unique(stamps, return_index=True)
    return stamps, sources[first]


def writer_figures(npzs, rate, t_from=None, t_to=None, grid=True):
    """
    Return the writer's side of a stream from its listeners' files (every sample any one got).

    The period error at the writer (diff of source timestamps minus the period) and, with grid
    (header stamps on the deadline grid), the writer-side lateness (source timestamp - header
    stamp: how late after its deadline each sample left the writer) and the samples no
    listener got (skipped by the stream, or lost by every listener).
    """
    stamps, sources = written_samples(npzs, t_from, t_to)
    period_ns = 1e9 / rate
    out = {'from': [Path(f).name for f in npzs], 'samples': int(stamps.size)}
    if grid and stamps.size:
        out['missing'] = grid_counts(stamps, period_ns)['missing']
    written = np.sort(sources, kind='stable')
    out['writer_period_error_us'] = percentiles(np.abs(np.diff(written) - period_ns) * 1e-3)
    out['writer_lateness_us'] = percentiles((sources - stamps) * 1e-3) if grid else None
    return out


FIFO_PRIORITY = [60]   # the second listener's (a real-time consumer); --fifo-priority, 0: none
LATE_US = 1000.0       # a sample written later than this after its deadline is "late"
NEAR_MS = 20.0         # steal this close to a sample's deadline..write span is "near" it


class Listeners:
    """
    The bench's two listeners of the stream: one at normal scheduling, one under chrt -f 60.

    The second runs as a ros2_control consumer does (controller_manager at a SCHED_FIFO
    priority). When chrt fails (not installed, or SCHED_FIFO refused) the reason is kept in
    `fifo_error` and the run goes on with the normal listener only.
    """

    def __init__(self, npz, log):
        listener = [sys.executable, str(HERE / 'bench_listener.py'), '--out']
        self.npz, self.fifo_npz = npz, npz.with_name(npz.stem + '_fifo.npz')
        self.fifo_log = log.with_name(log.stem + '_fifo.log')
        self.fifo_npz.unlink(missing_ok=True)
        self.normal = start(listener + [str(npz)], open(log, 'w'))
        self.fifo, self.fifo_error = None, ''
        self.priority = FIFO_PRIORITY[0]
        if not self.priority:
            self.fifo_error = 'not asked for (--fifo-priority 0)'
            return
        try:
            self.fifo = start(['chrt', '-f', str(self.priority)] + listener
                              + [str(self.fifo_npz)], open(self.fifo_log, 'w'))
        except OSError as exc:
            self.fifo_error = f'chrt -f {self.priority} did not start: {exc}'

    def _fifo_ended(self):
        tail = self.fifo_log.read_text(errors='replace').strip().splitlines()[-1:]
        self.fifo_error = (f'chrt -f {self.priority} listener exited with '
                           f'{self.fifo.returncode}{": " + tail[0] if tail else ""}')
        self.fifo = None

    def count(self):
        """Return how many subscriptions the listeners make (1 once the chrt one has ended)."""
        if self.fifo is not None and self.fifo.poll() is not None:
            self._fifo_ended()
        return 1 + (self.fifo is not None)

    def stop(self):
        """Stop both listeners: each writes its file."""
        stop(self.normal)
        if self.fifo is not None:
            stop(self.fifo)
            if not self.fifo_npz.exists():
                self._fifo_ended()

    def fifo_figures(self, rate, t_from, t_to, grid=True):
        """Return the chrt listener's scheduling and its figures in a window, or why none."""
        if not self.fifo_npz.exists():
            return {'priority': self.priority, 'scheduling': None,
                    'error': self.fifo_error or 'no file'}
        return {'priority': self.priority, 'scheduling': str(np.load(self.fifo_npz)['scheduling']),
                'window': stream_figures(self.fifo_npz, rate, t_from, t_to, grid)}

    def pids(self):
        """Return the process ids of the listeners that run."""
        return [self.normal.pid] + ([self.fifo.pid] if self.fifo is not None else [])

    def files(self):
        """Return the files the listeners wrote."""
        return [f for f in (self.npz, self.fifo_npz) if f.exists()]

    def steal_file(self):
        """Return the file with the steal timeline: the chrt listener's (woken on time) if any."""
        return self.fifo_npz if self.fifo_npz.exists() else self.npz


def tail_bounds(npzs, steal_npz, t_from, t_to, late_us=LATE_US, near_ms=NEAR_MS):
    """
    Return what the listeners measured about the writer-side tail in a window: steal near it.

    Samples of the listener files npzs (written_samples) stamped in [t_from, t_to] written
    more than late_us after their deadline,
    and how many of them had hypervisor steal (steal_npz's /proc/stat timeline) within near_ms
    of the span from their deadline to their write, against the share of all the window's
    samples that had (what chance gives); the same for episodes (runs of consecutive late
    samples: one stall makes many); the latest sample of each of the three latest episodes,
    with the steal from 50 ms before its deadline to 50 ms after its write.
    /proc/stat counts steal in clock ticks (10 ms): a shorter steal may show late or not at all.
    """
    stamps, sources = written_samples(npzs, t_from, t_to)
    s = np.load(steal_npz)
    at, ticks = s['steal_at'], s['steal_ticks']
    if not stamps.size or at.size < 2:
        return {'error': 'no samples or no steal timeline in the window'}

    def steal_ticks_between(a, b):
        """Ticks from the last reading before a to the first one after b."""
        i = np.clip(np.searchsorted(at, a, 'right') - 1, 0, at.size - 1)
        j = np.clip(np.searchsorted(at, b, 'left'), 0, at.size - 1)
        return ticks[j] - ticks[i]

    late = (sources - stamps) * 1e-3
    margin = int(near_ms * 1e6)
    near = steal_ticks_between(stamps - margin, sources + margin) > 0
    is_late = late > late_us
    episode = np.cumsum(is_late & ~np.r_[False, is_late[:-1]])[is_late]    # 1, 1, 2, ...
    episodes_near = np.unique(episode[near[is_late]])
    inside = (at >= t_from) & (at <= t_to)
    gaps = np.diff(at[inside]) * 1e-6 if np.count_nonzero(inside) > 1 else np.zeros(1)
    worst = np.argsort(late)[::-1][:1]
    if episode.size:
        latest = np.argsort(late[is_late])[::-1]         # of the late samples, latest first
        _, first = np.unique(episode[latest], return_index=True)
        worst = np.flatnonzero(is_late)[latest[np.sort(first)][:3]]
    span = steal_ticks_between(max(t_from, int(at[0])), min(t_to, int(at[-1])))
    return {'late_threshold_us': late_us, 'near_ms': near_ms, 'samples': int(stamps.size),
            'steal_ms': ticks_ms(int(span)),
            'late_samples': int(is_late.sum()),
            'late_with_steal_near': int(np.count_nonzero(near & is_late)),
            'late_episodes': int(episode.max()) if episode.size else 0,
            'late_episodes_with_steal_near': int(episodes_near.size),
            'all_with_steal_near_share': float(near.mean()),
            'steal_from': f'{Path(steal_npz).name} ({s["scheduling"]})',
            'steal_readings_max_gap_ms': float(gaps.max()),
            'worst': [{'lateness_us': float(late[i]), 'steal_ms_within_50ms': ticks_ms(
                int(steal_ticks_between(stamps[i] - 50_000_000, sources[i] + 50_000_000)))}
                for i in worst]}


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
    listeners = Listeners(npz, logs / f'listener{tag}.log')
    client = Client()
    result = {'rate_hz': rate}
    try:
        client.wait_service(client.plan)
        client.wait_subscribers('/primary_controller/joint_states', lambda: 1 + listeners.count())
        client.spin_for(2.0)
        window_start_ns = time.time_ns()
        cpu0, wall0 = cpu_seconds(rec.pid), time.monotonic()
        steal0 = steal_ticks()
        ticks0 = None
        while ticks0 is None:
            client.spin_for(0.2)
            ticks0 = int(client.status['ticks']) if 'ticks' in client.status else None
        status0 = dict(client.status)
        stream_pid = int(status0.get('stream_pid', 0))
        tick_thread0 = main_thread(stream_pid)
        ours = [os.getpid(), ctrl.pid, rec.pid] + listeners.pids() + [stream_pid] * bool(
            stream_pid)
        load0 = load_now(ours)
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
        steal1 = steal_ticks()
        tick_thread1 = main_thread(stream_pid)
        result['window_load'] = load_since(load0, ours) | {
            'window': 'from the first diagnostics of the window'}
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
        result['window_steal_ms'] = ticks_ms(steal1 - steal0)
        result['window_steal_share'] = ticks_ms(steal1 - steal0) * 1e-3 / (wall * os.cpu_count())
        result['stream_tick_thread'] = since(tick_thread0, tick_thread1)
        result['stream_tick_thread']['window'] = 'from the first diagnostics of the window'
        result['wake_lateness_max_us_at_window_start'] = float(
            status0.get('max_lateness_us', 'nan'))
        result['publish_lateness_max_us_at_window_start'] = float(
            status0.get('publish_lateness_max_us', 'nan'))
        result['diagnostics'] = status    # every key, as the controller sent it
    finally:
        client.close()
        listeners.stop()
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
                      for _, _, m in reader.iter_messages(
                          topics=['/primary_controller/joint_states'])]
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
    w_lo, w_hi = max(lo, window_start_ns), min(hi, window_end_ns)
    result['stream_window'] = stream_figures(npz, rate, w_lo, w_hi)
    result['fifo_listener'] = listeners.fifo_figures(rate, w_lo, w_hi)
    result['writer_window'] = writer_figures(listeners.files(), rate, w_lo, w_hi)
    result['tail_bounds'] = tail_bounds(listeners.files(), listeners.steal_file(), w_lo, w_hi)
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
    listeners = Listeners(out / 'bench_timer.npz', logs / 'listener_timer.log')
    client = Client()
    try:
        client.wait_subscribers('/primary_controller/joint_states', lambda: 1 + listeners.count())
        client.spin_for(2.0)
        window_start_ns = time.time_ns()
        client.spin_for(seconds)
        window_end_ns = time.time_ns()
    finally:
        client.close()
        listeners.stop()
        stop(rec)
        stop(pub)
    fig = stream_figures(out / 'bench_timer.npz', 1000.0, grid=False)
    fig['window'] = stream_figures(out / 'bench_timer.npz', 1000.0, window_start_ns,
                                   window_end_ns, grid=False)
    fig['fifo_listener'] = listeners.fifo_figures(1000.0, window_start_ns, window_end_ns,
                                                  grid=False)
    fig['writer_window'] = writer_figures(listeners.files(), 1000.0, window_start_ns,
                                          window_end_ns, grid=False)
    # The listener runs before and after the window: count what it got within the window.
    fig['expected'] = int(round((window_end_ns - window_start_ns) * 1e-6))
    fig['received_in_window'] = fig['window']['received']
    return fig


def _rss_mb(pid, key='VmRSS'):
    kb = status_field(pid, key)
    return float('nan') if kb is None else kb / 1024.0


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
        client.wait_subscribers('/primary_controller/joint_states', 1)
        client.call(client.check, build_request((0.5, 0.3), (0.5, 0.5), 1.15))
        client.spin_for(2.0)
        idle = _rss_mb(ctrl.pid)
        before = dict(client.status)
        steal0, t0 = steal_ticks(), time.time_ns()
        request = build_request((0.5, 0.3), (0.5, 0.5), duration)
        response, dt = client.call(client.check, request, timeout=300.0)
        t1, steal1 = time.time_ns(), steal_ticks()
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
            'steal_ms': ticks_ms(steal1 - steal0)}


def bench_publish_floor(out, samples=3000):
    """
    Return the cost of one rclpy publish of the JointState row to one reader (the floor).

    The reader is the stream's listener: also the writer-side lateness of that publisher (at
    the stream's priority, on absolute deadlines) as the listener sees it, over every sample.
    """
    npz = out / 'bench_floor.npz'
    proc = subprocess.run([sys.executable, str(HERE / 'bench_publish_floor.py'), '--samples',
                           str(samples), '--listener-out', str(npz)], capture_output=True,
                          text=True, timeout=120 + samples * 2e-3)
    if proc.returncode != 0:
        raise RuntimeError(f'bench_publish_floor failed: {proc.stderr.strip()[-500:]}')
    floor = json.loads(proc.stdout.strip().splitlines()[-1])
    floor['listener'] = stream_figures(npz, 1000.0)
    floor['writer'] = writer_figures([npz], 1000.0)
    floor['writer_lateness_us'] = floor['writer']['writer_lateness_us']
    floor['tail_bounds'] = tail_bounds([npz], npz, 0, np.iinfo(np.int64).max)
    return floor


def writer_targets(res):
    """
    Return the stream's writer-side lateness targets (its plans run) against the same run's.

    p99 during plans <= 2 x the floor's p99; max during plans <= the floor's max + 1 ms; p99
    during plans <= 1.5 x the idle stream's p99 (all in the measurement windows).
    """
    floor = res['publish_floor']['writer_lateness_us']
    idle = res['stream_run']['writer_window']['writer_lateness_us']
    plans = res['plan_run']['writer_window']['writer_lateness_us']
    targets = {'p99_vs_floor': {'rule': "p99 during plans <= 2 x the floor's p99",
                                'value_us': plans['p99'], 'limit_us': 2.0 * floor['p99'],
                                'ratio': plans['p99'] / floor['p99']},
               'max_vs_floor': {'rule': "max during plans <= the floor's max + 1 ms",
                                'value_us': plans['max'], 'limit_us': floor['max'] + 1000.0,
                                'excess_us': plans['max'] - floor['max']},
               'p99_vs_idle': {'rule': 'p99 during plans <= 1.5 x idle p99',
                               'value_us': plans['p99'], 'limit_us': 1.5 * idle['p99'],
                               'ratio': plans['p99'] / idle['p99']}}
    for t in targets.values():
        t['pass'] = bool(t['value_us'] <= t['limit_us'])
    # Skipped samples are not in the lateness figures: how many the plans window lacks.
    targets['missing_in_plans_window'] = res['plan_run']['writer_window'].get('missing')
    return targets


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


def _three(fig, unit=' µs'):
    """Return 'p50 / p99 / max' of a figure dict, rounded to integers ('n/a' without one)."""
    if not fig:
        return 'n/a'
    return ' / '.join(f'{fig.get(k, float("nan")):.0f}' for k in ('p50', 'p99', 'max')) + unit


def _pass(ok):
    return 'PASS' if ok else 'miss'


def writer_rows(label, run, floor, timer_window):
    """Return the rows of the writer's side of one stream run: period error, lateness."""
    win = run.get('writer_window', {})
    rows = [f'| period error at the writer (source timestamps), {label}, measurement window: '
            f'p50 / p99 / max | {_three(win.get("writer_period_error_us"))} | plain timer: '
            f'{_three(timer_window.get("writer_period_error_us"))} | |']
    wl, fl = win.get('writer_lateness_us'), (floor or {}).get('writer_lateness_us')
    ratio = f'p99 {wl["p99"] / fl["p99"]:.2f}× the floor\'s' if wl and fl else ''
    # A sample the stream skips (too late to send) is missing here, not late: both are shown.
    rows.append(f'| writer-side lateness, deadline (header stamp) → written (source timestamp), '
                f'{label}, measurement window: p50 / p99 / max; samples no listener got | '
                f'{_three(wl)}; {win.get("missing", "?")} missing | floor: {_three(fl)} | '
                f'{ratio} |')
    return rows


def target_rows(label, targets, floor, idle):
    """Return one row per writer-side lateness target, each with PASS or miss."""
    fl = floor['writer_lateness_us']
    t1, t2, t3 = targets['p99_vs_floor'], targets['max_vs_floor'], targets['p99_vs_idle']
    return [f"| target: writer-side lateness p99 {label} ≤ 2 × the floor's p99 | "
            f'{t1["value_us"]:.0f} µs | floor p99 {fl["p99"]:.0f} µs | {t1["ratio"]:.2f}× '
            f'(limit {t1["limit_us"]:.0f} µs): {_pass(t1["pass"])} |',
            f"| target: writer-side lateness max {label} ≤ the floor's max + 1 ms | "
            f'{t2["value_us"]:.0f} µs | floor max {fl["max"]:.0f} µs | limit '
            f'{t2["limit_us"]:.0f} µs: {_pass(t2["pass"])} |',
            f'| target: writer-side lateness p99 {label} ≤ 1.5 × idle p99 | '
            f'{t3["value_us"]:.0f} µs | idle p99 {idle["p99"]:.0f} µs | {t3["ratio"]:.2f}× '
            f'(limit {t3["limit_us"]:.0f} µs): {_pass(t3["pass"])} |']


def fifo_row(label, run, timer):
    """Return the row of the listener under chrt -f 60 beside the normal one."""
    fifo, tfifo = run.get('fifo_listener'), (timer or {}).get('fifo_listener') or {}
    normal = run.get('stream_window', run['stream'])['period_error_us']
    head = (f'| period error at a second listener under chrt -f {fifo.get("priority", "?")} '
            f'(receive times), {label}, measurement window: p50 / p99 / max |')
    if not fifo:
        return f'{head} n/a | | |'
    if 'window' not in fifo:
        return f'{head} not run: {fifo.get("error", "?")} | | |'
    rival = (f'plain timer, same listener: {_three(tfifo["window"]["period_error_us"])}'
             if 'window' in tfifo else '')
    return (f'{head} {_three(fifo["window"]["period_error_us"])} ({fifo["scheduling"]}, '
            f'{fifo["window"].get("missing", "?")} missing; the normal listener {_three(normal)}, '
            f'{run.get("stream_window", {}).get("missing", "?")} missing) | {rival} | |')


def bounds_cell(tb, thread):
    """Return what tail_bounds and a thread's counts (bench_proc.since) measured, as text."""
    wait = thread.get('runqueue_wait_ms')
    counted = (f'; preempted {thread.get("preempted", "?")} times, '
               f'{"?" if wait is None else f"{wait:.1f}"} ms run-queue delay')
    if not tb or 'error' in tb:
        return (tb or {}).get('error', 'n/a') + counted
    worst = tb['worst'][0] if tb['worst'] else {}
    return (f'{tb["late_samples"]} of {tb["samples"]} samples written > '
            f'{tb["late_threshold_us"]:.0f} µs late in {tb["late_episodes"]} episodes, '
            f'{tb["late_with_steal_near"]} samples / {tb["late_episodes_with_steal_near"]} '
            f'episodes with steal within {tb["near_ms"]:.0f} ms (by chance: '
            f'{100 * tb["all_with_steal_near_share"]:.0f} % of all samples); the latest '
            f'{worst.get("lateness_us", float("nan")):.0f} µs with '
            f'{worst.get("steal_ms_within_50ms", float("nan")):.0f} ms steal within 50 ms'
            + counted)


def load_text(load):
    """Return '; the CPUs N % busy, M % by processes outside this run' ('' without figures)."""
    if not load:
        return ''
    return (f'; the CPUs {100 * load["busy_share"]:.0f} % busy, '
            f'{100 * load["others_share"]:.0f} % by processes outside this run')


def bounds_rows(label, run):
    """Return what the run measured about its tail: steal, preemption, the stream's own view."""
    tb = run.get('tail_bounds')
    if tb is None:
        return []
    rows = [f'| what the writer-side tail met ({label}, measurement window): hypervisor steal '
            f'(/proc/stat, both CPUs); late samples and steal near them; the stream tick '
            f'thread preempted (a higher priority took its CPU), its run-queue delay; the '
            f'machine\'s load | {run["window_steal_ms"]:.0f} ms steal '
            f'({100 * run["window_steal_share"]:.1f} % of the CPUs\' time); '
            f'{bounds_cell(tb, run.get("stream_tick_thread", {}))}'
            f'{load_text(run.get("window_load"))} | | |']
    # Keys the controller may add (skipped samples, stalls): shown as they come.
    more = {k: v for k, v in sorted(run.get('diagnostics', {}).items())
            if any(w in k for w in ('skip', 'stall', 'watchdog', 'missed'))}
    maxima = (run['wake_lateness_max_us_at_window_start'], run['wake_lateness_max_us'],
              run['publish_lateness_max_us_at_window_start'], run['publish_lateness_us']['max'])
    names = ''.join(f'; {k}' for k in more)
    values = ''.join(f'; {v}' for v in more.values())
    rows.append(f"| the stream's own view ({label}; StreamStatus on /diagnostics, every tick "
                f"since the start): wake / publish lateness max at the window's start → end"
                f'{names} | ' + '{:.0f} → {:.0f} µs / {:.0f} → {:.0f} µs'.format(*maxima)
                + f'{values} | | |')
    return rows


def stream_rows(res):
    """Return the rows of the stream runs: idle, during plans, during plans without the spin."""
    s, sp = res['stream_run'], res['plan_run']
    lat = sp['plan_latency_paper_ms']
    tm = res.get('plain_timer') or {'received_in_window': 0, 'expected': 0,
                                    'period_error_us': {'max': float('nan')}}
    floor, targets = res.get('publish_floor'), res.get('writer_lateness_targets')
    rows = []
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
        pe = win['period_error_us']
        pt = tm.get('window', tm)['period_error_us'] if 'window' in tm else {}
        ratio = pe['p99'] / pt['p99'] if pt else float('nan')
        rows.append(f'| period error at the subscriber (receive times), {label}, measurement '
                    f'window: p50 / p99 / max | {_three(pe)} | {_three(pt)} '
                    f'| p99 ratio {ratio:.2f} (target ≤ 0.5); max target ≤ '
                    '2000 µs during plans |')
        rows.append(f'| the same from the first sample on (start-up matching included): max | '
                    f'{st["period_error_us"]["max"]:.0f} µs | '
                    f'{tm["period_error_us"]["max"]:.0f} µs | |')
        rows.append(fifo_row(label, run, res.get('plain_timer')))
        rows.extend(writer_rows(label, run, floor, tm.get('writer_window', {})))
        if targets and run is sp:
            rows.extend(target_rows(label, targets, floor,
                                    s['writer_window']['writer_lateness_us']))
        rows.extend(bounds_rows(label, run))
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
    return rows


def floor_rows(floor):
    """Return the rows of the floor: one publish's cost, its writer-side lateness, its tail."""
    rows = [f'| floor: one rclpy publish of the 116 B JointState row to one reader '
            f'({floor["scheduling"]}, 1 kHz) p50 / p99 / max | {floor["p50"]:.0f} / '
            f'{floor["p99"]:.0f} / {floor["max"]:.0f} µs | | what DDS costs here |']
    if 'writer_lateness_us' in floor:
        rows.append(f"| floor: that publisher's writer-side lateness as the stream's listener "
                    f'sees it (absolute deadlines, {floor["spin_margin_us"]:.0f} µs spin, '
                    f'{floor["samples"]} samples) p50 / p99 / max; its own publish lateness '
                    f'(deadline → returned) | {_three(floor["writer_lateness_us"])}; '
                    f'{_three(floor["publish_lateness_us"])} | | what the stream\'s writer-side '
                    'lateness is held to |')
        tb = floor['tail_bounds']
        rows.append(f'| floor: what its tail met: steal meanwhile; late samples and steal near '
                    'them; its publishing thread preempted, its run-queue delay; the load of '
                    f'the CPUs | {tb.get("steal_ms", 0):.0f} ms steal; '
                    f'{bounds_cell(tb, floor.get("tick_thread", {}))}'
                    f'{load_text(floor.get("load"))} | | |')
    return rows


def plan_latency_row(sp):
    """Return the row of the paper plans' latency."""
    lat, cb = sp['plan_latency_paper_ms'], sp['plan_callback_ms']
    conv = sp.get('response_conversion_in_caller_ms', {})
    return (f'| plan latency, paper request (1151 samples), ~/plan_trajectory, call to '
            f'response (stream and recorder running) | p50 {lat["p50"]:.1f} ms, p99 '
            f'{lat["p99"]:.1f} ms ({lat["calls"]} calls); inside the node p50 '
            f'{cb["p50"]:.1f} ms, p99 {cb["p99"]:.1f} ms; rclpy turning the 1151 poses '
            f'into Python objects in the caller p50 {conv.get("p50", float("nan")):.1f} ms '
            '| | target p50 ≤ 15 ms, p99 ≤ 40 ms |')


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
    s, sp = res.get('stream_run'), res.get('plan_run')
    if sp:
        rows.append(plan_latency_row(sp))
    pl = res.get('puma_check_ms')
    if pl:
        rows.append(f'| plan latency, PUMA 560 10 s line (10001 samples), ~/check_trajectory | '
                    f'p50 {pl["p50"]:.0f} ms, p99 {pl["p99"]:.0f} ms ({pl["calls"]} calls) | | |')
    if s and sp:
        rows.extend(stream_rows(res))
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
        rows.extend(floor_rows(floor))
    rec = (s or {}).get('recorder', {})
    if s:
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
    p.add_argument('--floor-seconds', type=float, default=None,
                   help='how long the floor publishes, s (default: --seconds, so that its max '
                   'is over as long a time as the stream windows)')
    p.add_argument('--only', default='', metavar='PART,...',
                   help=f'run only these parts (default all): {",".join(PARTS)}; e.g. '
                   "'stream,floor,timer' for the stream's timing")
    p.add_argument('--fifo-priority', type=int, default=FIFO_PRIORITY[0],
                   help='SCHED_FIFO priority of the second listener (chrt -f; default '
                   f'{FIFO_PRIORITY[0]}); 0: the normal listener only')
    args = p.parse_args(argv)
    FIFO_PRIORITY[0] = args.fifo_priority
    if args.controller_arg:
        CONTROLLER_ARGS.extend(['--ros-args'] + [x for a in args.controller_arg
                                                 for x in ('-p', a)])
    out = Path(args.out)
    (out / 'bench_logs').mkdir(parents=True, exist_ok=True)     # every part writes its logs here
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
    want = set(args.only.split(',')) if args.only else set(PARTS)
    if want - set(PARTS):
        p.error(f'--only: unknown parts {sorted(want - set(PARTS))}; parts: {",".join(PARTS)}')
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
