# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's CPU share at the controller's 1 kHz stream, and the messages it loses.

    python scripts/bench_recorder.py [--seconds 30] [--split continuous per_run]
                                     [--baseline TREE] [--repeat 1] [--out out]

Starts `recorder_node` and a publisher process (this script with --publish) that sends
pre-serialized bytes of a 2-joint sensor_msgs/JointState on /primary_controller/joint_states and a
trajectory_msgs/JointTrajectory on /primary_controller/dynamics at 1 kHz against absolute deadlines
(header stamp + 1 ms per sample), a 1 Hz /diagnostics, a latched
/primary_controller/robot_description and (per_run) a latched plan whose run spans the whole
stream. The recorder's CPU share is utime + stime from /proc/PID/stat over `--seconds` of steady
stream (with a per-thread split); then the recorder is stopped with SIGINT and its bag is read back
with the mcap reader: every published message must be in it once (lost, duplicates per topic).
--baseline TREE also runs the recorder of another source tree (e.g. `git archive HEAD | tar -x -C
TREE`), alternating with ours, so that the two figures come from one run on a shared machine.
main() returns a dict.
"""
import argparse
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

# DDS on localhost only, in a domain of its own (150-199 unless the caller chose one).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if os.environ.get('ROS_DOMAIN_ID', '0') in ('', '0'):
    os.environ['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 50)
if sys.prefix not in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (sys.prefix, os.environ.get('AMENT_PREFIX_PATH', '')) if p)

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BIN = Path(sys.executable).parent
RATE_HZ = 1000
PERIOD_NS = 1_000_000_000 // RATE_HZ
STREAM_TOPICS = ('/primary_controller/joint_states', '/primary_controller/dynamics')
PLAN_TOPIC = '/primary_controller/planned_path'
CLK_TCK = os.sysconf('SC_CLK_TCK')


# ----------------------------------------------------------------------------------------------
# The publisher process
# ----------------------------------------------------------------------------------------------

def _templates():
    """Return a 2-joint JointState and JointTrajectory serialized, as the controller sends them."""
    from builtin_interfaces.msg import Duration
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    names = ['joint1', 'joint2']
    state = JointState(name=names, position=[0.1, 1.5], velocity=[0.2, -0.3],
                       effort=[1.25, -2.5])
    dyn = JointTrajectory(joint_names=names)
    dyn.header.frame_id = 'base_link'
    rel = Duration(sec=0, nanosec=1_000_000)
    point = JointTrajectoryPoint(positions=[0.1, 1.5], velocities=[0.2, -0.3],
                                 accelerations=[0.0, 0.5], effort=[1.25, -2.5],
                                 time_from_start=rel)
    terms = [JointTrajectoryPoint(effort=[0.5 * i, -0.25 * i], time_from_start=rel)
             for i in range(4)]
    dyn.points = [point] + terms
    return serialize_message(state), serialize_message(dyn)


def _plan(t_start, t_end):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    plan = PathMsg()
    plan.header.frame_id = 'base_link'
    plan.header.stamp = _stamp(t_start)
    for t in (t_start, t_end):
        pose = PoseStamped()
        pose.header.frame_id = 'base_link'
        pose.header.stamp = _stamp(t)
        plan.poses.append(pose)
    return plan


def _stamp(t_ns):
    from builtin_interfaces.msg import Time
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _publishers(node, plan):
    """Return the publishers: joint_states, dynamics, /diagnostics, robot_description (, plan)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path as PathMsg
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    stream_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    joint_pub = node.create_publisher(JointState, STREAM_TOPICS[0], stream_qos)
    dyn_pub = node.create_publisher(JointTrajectory, STREAM_TOPICS[1], stream_qos)
    diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics',
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    urdf_pub = node.create_publisher(String, '/primary_controller/robot_description', latched)
    pubs = [joint_pub, dyn_pub, diag_pub, urdf_pub]
    if plan:
        pubs.append(node.create_publisher(PathMsg, PLAN_TOPIC, latched))
    return pubs


def _stream(pubs, samples, t0_stamp):
    """Publish samples of both stream topics at 1 kHz from t0_stamp; return counts, late, s."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    joint_pub, dyn_pub, diag_pub = pubs[:3]
    joint_bytes, dyn_bytes = (bytearray(t) for t in _templates())
    diag = DiagnosticArray(status=[DiagnosticStatus(name='bench_recorder_pub', message='ok')])
    counts = dict.fromkeys(STREAM_TOPICS + ('/diagnostics',), 0)
    pack_into, sleep, clock = struct.pack_into, time.sleep, time.monotonic_ns
    while time.time_ns() < t0_stamp:
        sleep(0.001)
    print('streaming', flush=True)
    start, late = clock(), 0
    for k in range(samples):
        due = start + k * PERIOD_NS
        delay = due - clock()
        if delay > 0:
            sleep(delay * 1e-9)
        elif delay < -PERIOD_NS:
            late += 1
        sec, nsec = divmod(t0_stamp + k * PERIOD_NS, 1_000_000_000)
        pack_into('<iI', joint_bytes, 4, sec, nsec)
        pack_into('<iI', dyn_bytes, 4, sec, nsec)
        joint_pub.publish(bytes(joint_bytes))
        dyn_pub.publish(bytes(dyn_bytes))
        if k % RATE_HZ == 0:
            diag.header.stamp = _stamp(t0_stamp + k * PERIOD_NS)
            diag_pub.publish(diag)
            counts['/diagnostics'] += 1
    counts[STREAM_TOPICS[0]] = counts[STREAM_TOPICS[1]] = samples
    return counts, late, (clock() - start) / 1e9


def publish(samples, plan):
    """Publish `samples` of both stream topics at 1 kHz; print the counts as one JSON line."""
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('bench_recorder_pub')
    pubs = _publishers(node, plan)
    pubs[3].publish(String(data='<robot name="bench"><link name="base_link"/></robot>'))
    deadline = time.monotonic() + 30.0
    while not all(p.get_subscription_count() for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(1.0)    # let the recorder's side of the matching settle
    t0_stamp = (time.time_ns() // PERIOD_NS + 200) * PERIOD_NS   # 0.2 s ahead, on the grid
    if plan:
        pubs[-1].publish(_plan(t0_stamp, t0_stamp + (samples - 1) * PERIOD_NS))
    counts, late, wall = _stream(pubs, samples, t0_stamp)
    for pub in pubs[:3]:   # keep them until the recorder has it all
        pub.wait_for_all_acked(Duration(seconds=5.0))
    print(json.dumps({'counts': counts, 'first_stamp': t0_stamp, 'samples': samples,
                      'late_over_1ms': late, 'wall_s': wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# ----------------------------------------------------------------------------------------------
# The bench
# ----------------------------------------------------------------------------------------------

def cpu_ticks(pid):
    """Return utime + stime of a process in clock ticks (from /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])


def thread_ticks(pid):
    """Return {(tid, name): utime + stime ticks} of every thread of a process."""
    out = {}
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/stat') as f:
                text = f.read()
        except OSError:
            continue
        name = text[text.index('(') + 1:text.rindex(')')]
        fields = text.rsplit(')', 1)[1].split()
        out[(int(task), name)] = int(fields[11]) + int(fields[12])
    return out


def _thread_split(pid, before, after, wall):
    """CPU share per thread group: main, other threads named like main (Python), the rest."""
    main_name = next((name for tid, name in after if tid == pid), '')
    groups = {}
    for key, ticks in after.items():
        tid, name = key
        share = (ticks - before.get(key, 0)) / CLK_TCK / wall
        group = 'main' if tid == pid else ('python' if name == main_name else name)
        groups[group] = groups.get(group, 0.0) + share
    return {k: round(v, 4) for k, v in sorted(groups.items(), key=lambda kv: -kv[1]) if v}


def recorder_command(tree, out_dir, split, extra):
    """Command, environment and directory of the recorder of a tree (None: the installed one)."""
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    params = ['-p', f'output_dir:={out_dir}', '-p', f'split:={split}']
    for param in extra:
        params += ['-p', param]
    if tree is None:
        return [str(BIN / 'recorder_node'), '--ros-args'] + params, env, None
    env['PYTHONPATH'] = os.pathsep.join([str(tree)] + [
        p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    # python -m puts the working directory first on sys.path: run it in the tree.
    return [sys.executable, '-m', 'primary_controller.ros.recorder_node',
            '--ros-args'] + params, env, str(tree)


def read_bags(out_dir):
    """Return ({topic: count}, joint_states stamps, files) of every bag under out_dir."""
    from mcap.reader import make_reader
    counts, stamps, files = {}, [], sorted(Path(out_dir).glob('*/*.mcap'))
    for path in files:
        with open(path, 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            for _, channel, message in reader.iter_messages(log_time_order=False):
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                if channel.topic == STREAM_TOPICS[0]:
                    sec, nsec = struct.unpack_from('<iI', message.data, 4)
                    stamps.append(sec * 1_000_000_000 + nsec)
    return counts, stamps, [str(p) for p in files]


def run_once(label, tree, split, seconds, warmup_s, out, extra=()):
    """One recorder run against the 1 kHz publisher; return its figures."""
    out_dir = out / 'bench_recorder' / f'{label}_{split}'
    if out_dir.exists():
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)
    log_path = out_dir.parent / f'{label}_{split}.log'
    cmd, env, cwd = recorder_command(tree, out_dir, split, extra)
    log = open(log_path, 'w')
    rec = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=cwd)
    samples = int(round((warmup_s + seconds + 1.0) * RATE_HZ))
    pub = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--publish',
                            '--samples', str(samples)] + (['--plan'] if split == 'per_run'
                                                          else []),
                           stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    result = {'label': label, 'split': split, 'tree': str(tree or REPO)}
    try:
        line = pub.stdout.readline()
        if line.strip() != 'streaming':
            raise RuntimeError(f'publisher did not start: {line!r}')
        time.sleep(warmup_s)
        cpu0, threads0 = cpu_ticks(rec.pid), thread_ticks(rec.pid)
        pub0, wall0 = cpu_ticks(pub.pid), time.monotonic()
        time.sleep(seconds)
        cpu1, threads1 = cpu_ticks(rec.pid), thread_ticks(rec.pid)
        pub1, wall = cpu_ticks(pub.pid), time.monotonic() - wall0
        report = json.loads(pub.stdout.readline())
        pub.wait(30)
        time.sleep(0.3)
        stop_t = time.monotonic()
        rec.send_signal(signal.SIGINT)
        code = rec.wait(30)
        result['stop_s'] = round(time.monotonic() - stop_t, 3)
    finally:
        for proc in (pub, rec):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        log.close()
    result['recorder_exit'] = code
    result['window_s'] = round(wall, 3)
    result['cpu_share'] = round((cpu1 - cpu0) / CLK_TCK / wall, 4)
    result['cpu_share_by_thread'] = _thread_split(rec.pid, threads0, threads1, wall)
    result['publisher_cpu_share'] = round((pub1 - pub0) / CLK_TCK / wall, 4)
    result['publisher_late_over_1ms'] = report['late_over_1ms']
    counts, stamps, files = read_bags(out_dir)
    expected = set(range(report['first_stamp'],
                         report['first_stamp'] + report['samples'] * PERIOD_NS, PERIOD_NS))
    result['files'] = files
    result['published'] = report['counts']
    result['recorded'] = {t: counts.get(t, 0) for t in report['counts']}
    result['lost'] = {t: max(0, n - counts.get(t, 0)) for t, n in report['counts'].items()}
    result['lost'][STREAM_TOPICS[0]] = len(expected - set(stamps))
    result['joint_states_duplicates'] = len(stamps) - len(set(stamps))
    result['latched_recorded'] = counts.get('/primary_controller/robot_description', 0)
    return result


def main(argv=None):
    """
    Run the bench; return its figures as a dict (also written to OUT/bench_recorder.json).

    ok: every run exited 0 and lost or duplicated nothing. With --publish: be the publisher.
    """
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=30.0, help='measured window (s)')
    p.add_argument('--warmup', type=float, default=2.0, help='stream before the window (s)')
    p.add_argument('--split', nargs='+', default=['continuous'],
                   choices=['continuous', 'per_run'])
    p.add_argument('--baseline', type=Path, help='source tree of the recorder to compare with')
    p.add_argument('--repeat', type=int, default=1, help='runs of each recorder, alternating')
    p.add_argument('--param', action='append', default=[],
                   help='extra recorder parameter NAME:=VALUE (ours only)')
    p.add_argument('--out', type=Path, default=REPO / 'out', help='output directory')
    p.add_argument('--publish', action='store_true', help=argparse.SUPPRESS)
    p.add_argument('--samples', type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument('--plan', action='store_true', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.out = args.out.resolve()
    if args.publish:
        return publish(args.samples, args.plan)
    variants = [('recorder', None, args.param)]
    if args.baseline:
        variants.append(('baseline', args.baseline.resolve(), []))
    runs = []
    for split in args.split:
        for k in range(args.repeat):
            for label, tree, extra in variants if k % 2 == 0 else variants[::-1]:
                print(f'{label} {split} run {k + 1}: {args.seconds:g} s at 1 kHz ...', flush=True)
                run = run_once(label, tree, split, args.seconds, args.warmup, args.out, extra)
                print(f'  cpu {100 * run["cpu_share"]:.1f} % of a core '
                      f'{run["cpu_share_by_thread"]}, lost {run["lost"]}, '
                      f'exit {run["recorder_exit"]} (publisher '
                      f'{100 * run["publisher_cpu_share"]:.0f} %)', flush=True)
                runs.append(run)
    result = {'rate_hz': RATE_HZ, 'seconds': args.seconds, 'runs': runs, 'summary': {},
              'ok': all(r['recorder_exit'] == 0 and not any(r['lost'].values())
                        and not r['joint_states_duplicates'] for r in runs)}
    for split in args.split:
        for label, _, _ in variants:
            mine = [r for r in runs if r['label'] == label and r['split'] == split]
            result['summary'][f'{label}_{split}'] = {
                'cpu_share': sum(r['cpu_share'] for r in mine) / len(mine),
                'cpu_share_runs': [r['cpu_share'] for r in mine],
                'lost': sum(sum(r['lost'].values()) for r in mine),
                'exit_codes': [r['recorder_exit'] for r in mine]}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'bench_recorder.json').write_text(json.dumps(result, indent=2) + '\n')
    print(json.dumps(result['summary'], indent=2))
    return result


if __name__ == '__main__':
    outcome = main()
    sys.exit(outcome if isinstance(outcome, int) else 0 if outcome['ok'] else 1)
