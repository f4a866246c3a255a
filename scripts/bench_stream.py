# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench stream runs: the torque stream at its rate, with the recorder, and its rivals.

- `bench_stream_and_latency`: controller_node + recorder_node + two listeners for a window,
  idle or while paper plans run back and forth: the stream at the listeners (receive times)
  and at the writer (source timestamps), what the recorder kept and its CPU share, the plan
  latency (call to response, inside the node, rclpy's conversion in the caller), the stream's
  own StreamStatus, the tick thread's preemptions, steal and the machine's load meanwhile.
- `bench_plain_timer`: the rival, a plain create_timer publisher of the same JointState.
- `bench_publish_floor`: the floor, one rclpy publish of the row (scripts/bench_publish_floor.py).
- `bench_long_check`: a 300 s ~/check_trajectory: the stream's longest pause, the memory.
"""
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time

import numpy as np

from bench_figures import percentiles, stream_figures, tail_bounds, writer_figures
from bench_nodes import (BIN, CONTROLLER_ARGS, Client, HERE, Listeners, start, start_recorder,
                         stop)
from bench_proc import (cpu_seconds, load_now, load_since, main_thread, since, status_field,
                        steal_ticks, ticks_ms)

JOINT_STATES = '/primary_controller/joint_states'


def _controller_args(rate, extra_args):
    """Return controller_node's arguments: --controller-arg's, rate_hz and extra_args."""
    args = list(CONTROLLER_ARGS)
    if rate != 1000.0 or extra_args:
        args = (args or ['--ros-args']) + ['-p', f'rate_hz:={rate!r}']
        args += [x for a in extra_args for x in ('-p', a)]
    return args


def _window_open(client, rec, ctrl, listeners):
    """Wait for the subscribers and 2 s more; return the readings the window starts from."""
    client.wait_service(client.plan)
    client.wait_subscribers(JOINT_STATES, lambda: 1 + listeners.count())
    client.spin_for(2.0)
    w = {'start_ns': time.time_ns()}
    w['cpu'], w['wall'] = cpu_seconds(rec.pid), time.monotonic()
    w['steal'] = steal_ticks()
    ticks0 = None
    while ticks0 is None:
        client.spin_for(0.2)
        ticks0 = int(client.status['ticks']) if 'ticks' in client.status else None
    w['ticks'], w['status'] = ticks0, dict(client.status)
    stream_pid = int(w['status'].get('stream_pid', 0))
    w['stream_pid'], w['tick_thread'] = stream_pid, main_thread(stream_pid)
    w['ours'] = [os.getpid(), ctrl.pid, rec.pid] + listeners.pids() + [stream_pid] * bool(
        stream_pid)
    w['load'] = load_now(w['ours'])
    return w


class PaperPlans:
    """The paper's plans, back and forth, through ~/plan_trajectory: their times."""

    def __init__(self):
        from nav_msgs.msg import Path as PathMsg
        from rclpy.serialization import deserialize_message, serialize_message
        from primary_controller.ros.plan_client import build_request
        self.path_msg, self.build_request = PathMsg, build_request
        self.serialize, self.deserialize = serialize_message, deserialize_message

    def run(self, client, seconds, plan_calls):
        """Send plan_calls plans within the window (seconds at least); return their times, s."""
        latencies, conversions, accepted = [], [], 0
        t_end_wall = time.monotonic() + max(seconds, plan_calls * 1.45 + 1.0)
        forward = True
        while time.monotonic() < t_end_wall:
            if accepted < plan_calls:
                a, b = ((0.5, 0.3), (0.5, 0.5)) if forward else ((0.5, 0.5), (0.5, 0.3))
                response, dt = client.call(client.plan, self.build_request(a, b, 1.15))
                if response.plan.poses:
                    latencies.append(dt)
                    accepted += 1
                    forward = not forward
                    if len(conversions) < 10:
                        # What rclpy spent turning the response into Python objects here.
                        data = self.serialize(response.plan)
                        t0 = time.perf_counter()
                        self.deserialize(data, self.path_msg)
                        conversions.append(time.perf_counter() - t0)
                    client.spin_for(1.15 + 0.15)
                    continue
            client.spin_for(0.5)
        return latencies, conversions


def _status_figures(status):
    """Return the stream's own figures from its StreamStatus at the window's end."""
    out = {'tick_cost_us': {k: float(status.get(f'tick_cost_{k}_us', 'nan'))
                            for k in ('p50', 'p99', 'max')}}
    out['tick_cost_us']['window'] = 'every tick since the start (1 us bins)'
    out['publish_lateness_us'] = {k: float(status.get(f'publish_lateness_{k}_us', 'nan'))
                                  for k in ('p50', 'p99', 'max')}
    out['publish_lateness_us']['what'] = ('deadline to the last publish call of the tick '
                                          'returned, every tick since the start')
    out['wake_lateness_max_us'] = float(status.get('max_lateness_us', 'nan'))
    out['stream_scheduling'] = status.get('stream_scheduling', '?')
    out['controller_late_ticks'] = int(status.get('late_ticks', -1))
    return out


def _window_close(client, rec, w, latencies, conversions, result):
    """Take the window's last readings into result; return the window's end, ns."""
    client.spin_for(1.2)   # the last diagnostics of the window
    status = dict(client.status)
    ticks1 = int(status['ticks'])
    wall = time.monotonic() - w['wall']
    cpu = cpu_seconds(rec.pid) - w['cpu']
    steal1 = steal_ticks()
    tick_thread1 = main_thread(w['stream_pid'])
    result['window_load'] = load_since(w['load'], w['ours']) | {
        'window': 'from the first diagnostics of the window'}
    window_end_ns = time.time_ns()
    result['plan_latency_paper_ms'] = percentiles(np.array(latencies) * 1e3)
    result['plan_latency_paper_ms']['calls'] = len(latencies)
    result['response_conversion_in_caller_ms'] = percentiles(np.array(conversions) * 1e3)
    result |= _status_figures(status)
    result['published_in_window'] = ticks1 - w['ticks']
    result['recorder_cpu_share'] = cpu / wall
    result['window_s'] = wall
    result['window_steal_ms'] = ticks_ms(steal1 - w['steal'])
    result['window_steal_share'] = ticks_ms(steal1 - w['steal']) * 1e-3 / (wall * os.cpu_count())
    result['stream_tick_thread'] = since(w['tick_thread'], tick_thread1)
    result['stream_tick_thread']['window'] = 'from the first diagnostics of the window'
    result['wake_lateness_max_us_at_window_start'] = float(
        w['status'].get('max_lateness_us', 'nan'))
    result['publish_lateness_max_us_at_window_start'] = float(
        w['status'].get('publish_lateness_max_us', 'nan'))
    result['diagnostics'] = status    # every key, as the controller sent it
    return window_end_ns


def _recorded(rec_dir):
    """Return the JointState stamps (ns) of the recorder's first file, and its size figures."""
    files = sorted(rec_dir.glob('*/*.mcap'))
    if not files:
        return np.zeros(0, dtype=np.int64), None
    from mcap.reader import make_reader
    with open(files[0], 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stamps = [struct.unpack_from('<iI', m.data, 4)
                  for _, _, m in reader.iter_messages(topics=[JOINT_STATES])]
        recorded = np.array([sec * 1_000_000_000 + nsec for sec, nsec in stamps],
                            dtype=np.int64)
    size = files[0].stat().st_size
    total = summary.statistics.message_count
    return recorded, {'file': str(files[0]), 'file_bytes': size, 'messages': int(total),
                      'bytes_per_message_on_disk': size / max(total, 1),
                      'joint_state_cdr_bytes': 116}


def _listener_vs_recorder(npz, rate, recorded):
    """Return the stream over the stamps both the listener and the recorder cover, lo, hi."""
    heard = np.unique(np.load(npz)['stamps'])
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
    return stream, lo, hi


def _after_run(result, ctrl_log, rec_dir, npz, listeners, window):
    """Add what the files of a stopped run tell: the node's log, the recording, the listeners."""
    rate = result['rate_hz']
    text = ctrl_log.read_text()
    answered = [float(v) for v in re.findall(r'answered after ([0-9.]+) ms', text)]
    result['plan_callback_ms'] = percentiles(answered)
    handed = [float(v) for v in re.findall(r'handed over in ([0-9.]+) ms', text)]
    result['plan_hand_over_ms'] = percentiles(handed)
    recorded, recorder = _recorded(rec_dir)
    if recorder is not None:
        result['recorder'] = recorder
    result['stream'], lo, hi = _listener_vs_recorder(npz, rate, recorded)
    # The measurement window alone: from 2 s after every subscriber matched to the end.
    w_lo, w_hi = max(lo, window[0]), min(hi, window[1])
    result['stream_window'] = stream_figures(npz, rate, w_lo, w_hi)
    result['fifo_listener'] = listeners.fifo_figures(rate, w_lo, w_hi)
    result['writer_window'] = writer_figures(listeners.files(), rate, w_lo, w_hi)
    result['tail_bounds'] = tail_bounds(listeners.files(), listeners.steal_file(), w_lo, w_hi)


def bench_stream_and_latency(out, seconds, plan_calls, tag='', rate=1000.0, extra_args=()):
    """
    Return the stream, plan and recorder figures of one run with the recorder and a listener.

    Controller + recorder + independent listener for `seconds` (longer if the plan_calls paper
    plans, back and forth, need it). extra_args: more controller parameters (NAME:=VALUE).
    """
    plans = PaperPlans()
    logs = out / 'bench_logs'
    logs.mkdir(parents=True, exist_ok=True)
    rec_dir = out / f'bench_recordings{tag}'
    if rec_dir.exists():
        shutil.rmtree(rec_dir)
    ctrl_log = logs / f'controller{tag}.log'
    ctrl = start([str(BIN / 'controller_node')] + _controller_args(rate, extra_args),
                 open(ctrl_log, 'w'))
    rec = start_recorder(rec_dir, logs / f'recorder{tag}.log')
    npz = out / f'bench_stream{tag}.npz'
    listeners = Listeners(npz, logs / f'listener{tag}.log')
    client = Client()
    result = {'rate_hz': rate}
    try:
        w = _window_open(client, rec, ctrl, listeners)
        latencies, conversions = plans.run(client, seconds, plan_calls)
        window_end_ns = _window_close(client, rec, w, latencies, conversions, result)
    finally:
        client.close()
        listeners.stop()
        rc_rec = stop(rec)
        stop(ctrl)
    result['recorder_exit'] = rc_rec
    _after_run(result, ctrl_log, rec_dir, npz, listeners, (w['start_ns'], window_end_ns))
    return result


def bench_plain_timer(out, seconds):
    """
    Return the figures of the rival: a plain create_timer publisher of the same message.

    With the same listener and the recorder running, as for our stream; 'window' from 2 s after
    both subscribers matched, as for our stream's window.
    """
    logs = out / 'bench_logs'
    pub = start([sys.executable, str(HERE / 'bench_timer_pub.py')],
                open(logs / 'timer_pub.log', 'w'))
    rec = start_recorder(out / 'bench_recordings_timer', logs / 'recorder_timer.log')
    listeners = Listeners(out / 'bench_timer.npz', logs / 'listener_timer.log')
    client = Client()
    try:
        client.wait_subscribers(JOINT_STATES, lambda: 1 + listeners.count())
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
        client.wait_subscribers(JOINT_STATES, 1)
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
