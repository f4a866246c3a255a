# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Stress benchmark (issue 26, item 3): the torque stream while readers join and leave.

    python scripts/bench_stress.py --out DIR [--middleware fastdds,cyclonedds] [--hogs 0,2]
        [--seconds 20] [--every 1.0] [--life 0.6]

For each middleware (the default Fast DDS; Cyclone DDS through the kit, `review.middleware`,
where it can run) and each number of CPU hogs (busy Python loops at normal priority), in one
run: controller_node and a steady listener (a process of its own, raw, taking every 2 ms: header
stamps and source timestamps) start; the hogs start; plan_trajectory sends the paper's line
(0.5, 0.3) -> (0.5, 0.5) m over --seconds; during the motion reader processes join one after
another (the next --every s after the one before and once that one subscribed), in turn a
plain rclpy reader (an executor, a callback per message), a raw reader, a recorder_node with
split:=continuous (a new session file; stopped 1.5 s after it subscribed), and once a plain
reader frozen by SIGSTOP for 2 s; each reader leaves --life s after its subscription was made.

Figures, over the motion's stamps: the samples the stream skipped (its 'skipped N samples'
WARN lines), its stall ERRORs, the samples the steady listener lacks, the writer-side gap
(largest difference of consecutive source timestamps) and lateness (source timestamp - header
stamp: how late after its deadline a sample left the writer), max and p99, and each joining
reader's time from its subscription to its first sample. The load average is read before and
after each case. Prints one table; writes DIR/bench_stress.json. `run(...)` returns the rows
(for scripts/bench.py).
"""
import argparse
import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
TOPIC = '/primary_controller/joint_states'
RATE_HZ = 1000.0
READERS = ('plain', 'raw', 'frozen', 'recorder', 'plain', 'raw', 'recorder')   # in turn
FROZEN_S, FREEZE_AFTER_S, RECORDER_STAY_S = 2.0, 0.3, 1.5
START_TIMEOUT_S = 240.0   # a process's start-up (over 120 s seen at a load average of 40)


# -- child processes: readers and the steady listener -------------------------------------------
def _child_node(name, topic, raw):
    """Start rclpy, a node and a reliable subscription; return (node, subscription, got)."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node(name)
    got = []
    sub = node.create_subscription(JointState, topic, lambda m: got.append(time.monotonic()),
                                   QoSProfile(depth=100000,
                                              reliability=ReliabilityPolicy.RELIABLE), raw=raw)
    return node, sub, got


def _take_raw(sub):
    """Take every queued message of a raw subscription: [(data, info)]."""
    taken = []
    while True:
        with sub.handle:
            item = sub.handle.take_message(sub.msg_type, True)
        if item is None:
            return taken
        taken.append(item)


def reader(kind, topic, life_s):
    """Run a joining reader, plain (executor, callbacks) or raw (takes); print a JSON line."""
    import rclpy
    node, sub, got = _child_node(f'stress_{kind}_{os.getpid()}', topic, kind == 'raw')
    t0 = time.monotonic()     # the subscription exists: its matching starts
    print('subscribed', flush=True)
    count, first = 0, None
    while time.monotonic() - t0 < life_s:
        if kind == 'raw':
            taken = _take_raw(sub)
            if taken and first is None:
                first = time.monotonic()
            count += len(taken)
            time.sleep(0.002)
        else:
            rclpy.spin_once(node, timeout_sec=0.005)
            first, count = first or (got[0] if got else None), len(got)
    print(json.dumps({'kind': kind, 'count': count,
                      'first_ms': None if first is None else (first - t0) * 1e3}), flush=True)
    os._exit(0)     # at once: nothing else to do, and no executor thread to stop


def steady(topic, out):
    """Run the steady listener: header stamps and source timestamps until SIGINT, into out."""
    import numpy as np
    node, sub, _ = _child_node('stress_steady', topic, True)
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    stamps, sources, ready = [], [], False
    unpack = struct.unpack_from
    while not stop:
        for data, info in _take_raw(sub):
            sec, nsec = unpack('<iI', data, 4)
            stamps.append(sec * 1_000_000_000 + nsec)
            sources.append(info['source_timestamp'])
        if not ready and stamps and stamps[-1] - stamps[0] > 1e9:
            ready = True
            print('ready', flush=True)
        time.sleep(0.002)
    np.savez(out, stamps=np.array(stamps, dtype=np.int64),
             sources=np.array(sources, dtype=np.int64))
    os._exit(0)


# -- the parent: processes of one case ---------------------------------------------------------
class Proc:
    """A process whose output lines are kept as they come (a thread reads them)."""

    def __init__(self, args, env, log=None):
        self.proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines, self.log = [], log
        self.started = time.monotonic()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        out = open(self.log, 'w', encoding='utf-8') if self.log else None
        for line in self.proc.stdout:
            self.lines.append(line)
            if out:
                out.write(line)
                out.flush()
        if out:
            out.close()

    def has(self, text):
        """Return True once a line holding text came."""
        return any(text in line for line in self.lines)

    def wait_line(self, text, timeout):
        """Wait (timeout s) for a line holding text; raise RuntimeError if none or it ended."""
        deadline = time.monotonic() + timeout
        while not self.has(text):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f'{self.proc.args[:3]}: no {text!r} '
                                   f'(exit {self.proc.poll()}): {"".join(self.lines)[-600:]}')
            time.sleep(0.05)

    def interrupt(self, timeout=20.0):
        """SIGINT (SIGCONT first: it may be stopped); kill after timeout s; the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


def _me(*args):
    return [sys.executable, str(Path(__file__).resolve()), *map(str, args)]


def case_env(middleware_name):
    """
    Return the environment of a case's processes (localhost DDS, our domain).

    fastdds: Fast DDS with the stream process on the loopback UDP profile (the default,
    PRIMARY_CONTROLLER_STREAM_TRANSPORT=udp_loopback, `control.loopback`); fastdds_shm: the
    stream on rmw_fastrtps' own LOCALHOST set-up with shared memory (=shm, the default before);
    the readers as ever.
    """
    from primary_controller.control.loopback import TRANSPORT_VARIABLE
    from primary_controller.review import middleware
    if middleware_name == 'fastdds_shm':
        return {**middleware.environment('fastdds'), TRANSPORT_VARIABLE: 'shm'}
    env = middleware.environment(middleware_name)
    return {**env, TRANSPORT_VARIABLE: 'udp_loopback'} if middleware_name == 'fastdds' else env


def _plan(env, seconds):
    """Send the paper's line over seconds; return (t_start, t_end) ns of the plan."""
    request = ['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', str(seconds),
               '--timeout', '60']
    call = subprocess.run([str(BIN / 'plan_trajectory'), *request], env=env,
                          capture_output=True, text=True, timeout=180)
    found = re.search(r't_start = (\d+)\.(\d{9}) s, t_end = (\d+)\.(\d{9})', call.stdout)
    if call.returncode != 0 or not found:
        raise RuntimeError(f'plan_trajectory: {call.stdout} {call.stderr}')
    sec0, ns0, sec1, ns1 = map(int, found.groups())
    return sec0 * 10**9 + ns0, sec1 * 10**9 + ns1


# -- the joining readers ---------------------------------------------------------------------
class Joiners:
    """Reader processes launched one after another during the motion; what each heard."""

    def __init__(self, env, out_dir, life_s):
        self.env, self.out_dir, self.life_s = env, out_dir, life_s
        self.procs = []          # (kind, Proc)
        self.frozen_done = False
        self._timers = []

    def previous_joined(self):
        """Return True when no reader is starting: the last one subscribed, or ended."""
        if not self.procs:
            return True
        proc = self.procs[-1][1]
        return proc.proc.poll() is not None or proc.has('subscribed')

    def launch(self, k):
        """Launch the k-th reader (READERS in turn; the frozen one once)."""
        kind = READERS[k % len(READERS)]
        if kind == 'frozen' and self.frozen_done:
            kind = 'plain'
        if kind == 'recorder':
            args = [str(BIN / 'recorder_node'), '--ros-args', '-p',
                    f'output_dir:={self.out_dir / f"recorder_{k}"}', '-p', 'split:=continuous']
        else:
            life = self.life_s + FREEZE_AFTER_S + FROZEN_S if kind == 'frozen' else self.life_s
            args = _me('--reader', 'plain' if kind == 'frozen' else kind, '--life', life)
        proc = Proc(args, self.env)
        self.procs.append((kind, proc))
        if kind == 'frozen':
            self.frozen_done = True
            threading.Thread(target=self._freeze, args=(proc,), daemon=True).start()
        elif kind == 'recorder':
            threading.Thread(target=self._stop_recorder, args=(proc,), daemon=True).start()

    def _freeze(self, proc):
        try:
            proc.wait_line('subscribed', START_TIMEOUT_S)
        except RuntimeError:
            return
        time.sleep(FREEZE_AFTER_S)
        proc.proc.send_signal(signal.SIGSTOP)
        time.sleep(FROZEN_S)
        proc.proc.send_signal(signal.SIGCONT)

    def _stop_recorder(self, proc):
        try:
            proc.wait_line(f'subscribed to {TOPIC} ', START_TIMEOUT_S)
        except RuntimeError:
            return
        time.sleep(RECORDER_STAY_S)
        proc.interrupt()

    def finish(self, timeout=30.0):
        """Wait for every reader to leave (bounded); return their reports [{kind, ...}]."""
        deadline = time.monotonic() + timeout
        reports = []
        for kind, proc in self.procs:
            try:
                proc.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.interrupt(5.0)
            line = next((x for x in reversed(proc.lines) if x.startswith('{')), None)
            report = json.loads(line) if line else {'kind': kind, 'first_ms': None}
            report['kind'] = kind
            reports.append(report)
        return reports


# -- one case --------------------------------------------------------------------------------
def _hog(env):
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'], env=env)


def _start_case(env, out_dir):
    """Start controller_node and the steady listener; return them once it hears the stream."""
    controller = Proc([str(BIN / 'controller_node')], env, out_dir / 'controller_node.log')
    listener = Proc(_me('--steady', out_dir / 'steady.npz'), env)
    try:
        listener.wait_line('ready', START_TIMEOUT_S)
    except RuntimeError:
        listener.interrupt(5.0)
        controller.interrupt()
        raise
    return controller, listener


def _motion(env, out_dir, seconds, every_s, life_s):
    """
    Plan the line and launch readers until its end; return (t_start, t_end, reports).

    The readers are launched one after another from the request on (a process takes seconds
    to start on a loaded machine: they join during the motion), every_s apart and each once the
    one before subscribed (or ended), until life_s before the motion's end.
    """
    plan, joiners, k = [], Joiners(env, out_dir, life_s), 0
    thread = threading.Thread(target=lambda: plan.append(_plan_or_error(env, seconds)),
                              daemon=True)
    t0 = time.monotonic()
    thread.start()
    while True:
        if plan and isinstance(plan[0], Exception):
            joiners.finish(5.0)
            raise plan[0]
        if plan and time.time_ns() >= plan[0][1] - int((life_s + 0.2) * 1e9):
            break
        if time.monotonic() >= t0 + k * every_s and joiners.previous_joined():
            joiners.launch(k)
            k += 1
        time.sleep(0.02)
    t_start, t_end = plan[0]
    while time.time_ns() < t_end + 300_000_000:
        time.sleep(0.05)
    return t_start, t_end, joiners.finish()


def _plan_or_error(env, seconds):
    try:
        return _plan(env, seconds)
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        return RuntimeError(str(err))


def case(middleware_name, hogs, out_dir, seconds=20.0, every_s=1.0, life_s=0.6):
    """Run the case of a middleware and a number of hogs; return its figures (a dict)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = case_env(middleware_name)
    load_before = os.getloadavg()
    controller, listener = _start_case(env, out_dir)
    hog_procs = [_hog(env) for _ in range(hogs)]
    try:
        t_start, t_end, reports = _motion(env, out_dir, seconds, every_s, life_s)
    finally:
        for hog in hog_procs:
            hog.kill()
            hog.wait()
        listener.interrupt()
        controller_rc = controller.interrupt()
    row = {'middleware': middleware_name, 'hogs': hogs, 'seconds': seconds,
           'load_before': load_before, 'load_after': os.getloadavg(),
           'controller_exit': controller_rc, 't_start_ns': t_start, 't_end_ns': t_end}
    row.update(stream_log(controller.lines, t_start, t_end))
    row.update(writer_side(out_dir / 'steady.npz', t_start, t_end))
    row.update(joining(reports))
    return row


# -- figures ---------------------------------------------------------------------------------
SKIP_LINE = re.compile(r'\[WARN\].*\[primary_controller\]: skipped (\d+) samples .*'
                       r'\(stamps (\d+)\.(\d{9}) to')
STALL_LINE = re.compile(r'\[ERROR\].*\[primary_controller\]: stream stalled for \d+ ms since '
                        r'(\d+)\.(\d{9}) s')


def stream_log(lines, t_from, t_to):
    """
    Return the stream's own view from the controller's log: skipped samples, stalls.

    The controller's lines (its stream process says the skips too, in the same log); those of
    the motion (stamps t_from to t_to, ns) and, apart, those before it (the steady listener's
    join). A stall's ERROR is repeated while it lasts: a stall is one 'since' time.
    """
    def during(ns):
        return t_from <= ns <= t_to
    skips = [(int(m.group(1)), int(m.group(2)) * 10**9 + int(m.group(3)))
             for m in map(SKIP_LINE.search, lines) if m]
    stalls = {int(m.group(1)) * 10**9 + int(m.group(2))
              for m in map(STALL_LINE.search, lines) if m}
    return {'skipped_samples': sum(n for n, at in skips if during(at)),
            'skip_warnings': sum(1 for _, at in skips if during(at)),
            'stall_errors': sum(1 for at in stalls if during(at)),
            'skipped_before_motion': sum(n for n, at in skips if not during(at)),
            'stalls_before_motion': sum(1 for at in stalls if not during(at))}


def writer_side(npz, t_start, t_end):
    """Return what the steady listener saw of the motion: missing, writer gap and lateness."""
    import numpy as np
    data = np.load(npz)
    keep = (data['stamps'] >= t_start) & (data['stamps'] <= t_end)
    stamps, sources = data['stamps'][keep], data['sources'][keep]
    expected = int(round((t_end - t_start) * RATE_HZ / 1e9)) + 1
    out = {'samples': int(np.unique(stamps).size), 'missing': expected - int(np.unique(
        stamps).size)}
    if stamps.size < 2:
        return dict(out, gap_max_ms=None, late_max_ms=None, late_p99_ms=None)
    late = (sources - stamps) * 1e-6
    out['gap_max_ms'] = float(np.max(np.diff(np.sort(sources)))) * 1e-6
    out['late_max_ms'] = float(np.max(late))
    out['late_p99_ms'] = float(np.percentile(late, 99))
    return out


def joining(reports):
    """Return the joining readers' figures: how many, time to the first sample, silent ones."""
    timed = sorted(r['first_ms'] for r in reports if r.get('first_ms') is not None)
    readers = [r for r in reports if r['kind'] != 'recorder']
    return {'readers': len(readers), 'recorders': len(reports) - len(readers),
            'silent_readers': sum(1 for r in readers if r.get('first_ms') is None),
            'first_ms_median': timed[len(timed) // 2] if timed else None,
            'first_ms_max': timed[-1] if timed else None,
            'reader_reports': [[r['kind'], r.get('first_ms'), r.get('count')] for r in reports]}


def _fmt(value, spec='.1f'):
    return '-' if value is None else format(value, spec)


def table(rows):
    """Return the rows as one Markdown table."""
    head = ('| middleware | hogs | skipped | stall ERRORs | missing at listener | writer gap max '
            'ms | lateness max ms | lateness p99 ms | readers (silent) | first sample ms '
            'median / max | load 1 min before / after |')
    lines = [head, '|' + '---|' * 11]
    for r in rows:
        if 'skipped' in r and isinstance(r['skipped'], str):
            lines.append(f"| {r['middleware']} | {r['hogs']} | {r['skipped']} |" + ' |' * 8)
            continue
        lines.append(
            f"| {r['middleware']} | {r['hogs']} | {r['skipped_samples']} "
            f"({r['skip_warnings']} WARN) | {r['stall_errors']} | {r['missing']} | "
            f"{_fmt(r['gap_max_ms'])} | {_fmt(r['late_max_ms'])} | {_fmt(r['late_p99_ms'], '.2f')}"
            f" | {r['readers']} ({r['silent_readers']}) + {r['recorders']} recorders | "
            f"{_fmt(r['first_ms_median'], '.0f')} / {_fmt(r['first_ms_max'], '.0f')} | "
            f"{r['load_before'][0]:.1f} / {r['load_after'][0]:.1f} |")
    return '\n'.join(lines)


def run(out, middlewares=('fastdds', 'fastdds_shm', 'cyclonedds'), hogs=(0, 2), seconds=20.0,
        every_s=1.0, life_s=0.6):
    """Run every (middleware, hogs) case; return the rows (an unavailable middleware: a note)."""
    from primary_controller.review import middleware
    from primary_controller.review.demo_run import localhost_dds
    localhost_dds()
    rows = []
    for name in middlewares:
        why = middleware.unavailable() if name == 'cyclonedds' else ''
        for n in hogs:
            if why:
                rows.append({'middleware': name, 'hogs': n, 'skipped': f'not run: {why}'})
                continue
            try:
                rows.append(case(name, n, Path(out) / 'stress' / f'{name}_hogs{n}', seconds,
                                 every_s, life_s))
            except (RuntimeError, subprocess.TimeoutExpired) as err:   # the next case runs
                rows.append({'middleware': name, 'hogs': n,
                             'skipped': f'failed: {str(err).splitlines()[0][:200]}'})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    return rows


def _list(text, kind=str):
    return tuple(kind(x) for x in text.split(',') if x)


def main(argv=None):
    """Parse the command line; run the cases (or a child role); print the table."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default=str(HERE.parent / 'out'))
    p.add_argument('--middleware', default='fastdds,fastdds_shm,cyclonedds', type=_list,
                   help='fastdds (the stream on the loopback UDP profile, the default), '
                   'fastdds_shm (on shared memory, the default before) or cyclonedds')
    p.add_argument('--hogs', default='0,2', type=lambda t: _list(t, int))
    p.add_argument('--seconds', type=float, default=20.0, help='the motion, s (default 20)')
    p.add_argument('--every', type=float, default=1.0, help='a reader joins every EVERY s')
    p.add_argument('--life', type=float, default=0.6, help='a reader stays LIFE s')
    p.add_argument('--reader', choices=('plain', 'raw'), help=argparse.SUPPRESS)
    p.add_argument('--steady', metavar='NPZ', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.reader:
        return reader(args.reader, TOPIC, args.life)
    if args.steady:
        return steady(TOPIC, args.steady)
    bad = [m for m in args.middleware if m not in ('fastdds', 'fastdds_shm', 'cyclonedds')]
    if bad or args.seconds < 2.0 or args.every <= 0 or args.life <= 0:
        print(f'bench_stress: bad --middleware {",".join(bad)}' if bad else
              'bench_stress: --seconds >= 2, --every and --life > 0', file=sys.stderr)
        return 2
    rows = run(args.out, args.middleware, args.hogs, args.seconds, args.every, args.life)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / 'bench_stress.json').write_text(json.dumps(rows, indent=1) + '\n')
    print(table(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
