# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The paper's case end to end over ROS 2 (what `make demo` runs).

Starts `controller_node` and `recorder_node` as separate processes on localhost DDS, sends the
paper's request ((0.5, 0.3) -> (0.5, 0.5) m in 1.15 s) with the `plan_trajectory` client, waits
for the run file to be closed, stops both nodes cleanly, runs `compare_run --plots` and prints
where the MCAP file, the figures and the table are. Exits non-zero naming the failed step.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..ros.fastdds_shm import remove_stale_fastdds_segments

BIN = Path(sys.executable).parent
REQUEST = ['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1.15']


def model_digest():
    """
    Return the SHA-256 of what the figures show.

    The paper URDF and the model parameters of paper_2dof.yaml (chain, motor inertias, gravity,
    initial positions, rate), not comments.
    """
    import hashlib
    import json
    from ..paths import config_file
    from ..control.controller_config import default_parameters
    params = default_parameters()
    keys = ('base_link', 'tip_link', 'motor_inertias', 'gravity', 'initial_positions',
            'rate_hz')
    digest = hashlib.sha256(config_file('paper_2dof.urdf').read_bytes())
    digest.update(json.dumps({k: params[k] for k in keys}, sort_keys=True).encode())
    return digest.hexdigest()


def localhost_dds():
    """
    Keep DDS on this machine, in a domain of its own (ROS_DOMAIN_ID if set), before rclpy starts.

    Also: the venv on AMENT_PREFIX_PATH (our package and the message definitions), and the Fast
    DDS shared memory that killed processes left removed (it would lose our messages). What a
    demo does first; the nodes it starts inherit the environment.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 90 + 10))
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix] + prefixes)
    remove_stale_fastdds_segments()


class StepFailed(RuntimeError):
    """A demo step failed; str() names the step and the reason."""


# The console scripts (setup.py) and their modules, for a tree that is not installed.
MODULES = {'controller_node': 'ros.controller_node', 'recorder_node': 'ros.recorder_node',
           'plant_node': 'ros.plant_node', 'plan_trajectory': 'ros.plan_client',
           'compare_run': 'review.compare_run'}


def _exe(name):
    """Return the command line of a console script (its module with this Python if absent)."""
    path = BIN / name
    return [str(path)] if path.exists() else [sys.executable, '-m',
                                              f'primary_controller.{MODULES[name]}']


def start_node(name, args, log_path):
    """Start a console script of the package with its output in log_path; (process, log)."""
    log = open(log_path, 'w', encoding='utf-8')
    return subprocess.Popen(_exe(name) + args, stdout=log, stderr=subprocess.STDOUT,
                            env=dict(os.environ)), log


def interrupt(proc, timeout=15.0):
    """Stop a node as Ctrl-C does; kill it after timeout s. Return (exit code, killed)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return proc.returncode, True
    return proc.returncode, False


def stop_node(proc, name, timeout=15.0):
    """Stop a node with SIGINT; raise StepFailed unless it exits 0 within timeout s."""
    if interrupt(proc, timeout)[1]:
        raise StepFailed(f'stop {name}: did not exit within {timeout:g} s of SIGINT')
    if proc.returncode != 0:
        raise StepFailed(f'stop {name}: exit code {proc.returncode}')


def stop_nodes(procs):
    """Stop every (process, name) of procs; return why those that failed to stop did."""
    errors = []
    for proc, name in procs:
        try:
            stop_node(proc, name)
        except StepFailed as exc:
            errors.append(str(exc))
    return errors


def _check_running(procs, out):
    """Raise StepFailed naming the first (process, name) of procs that has exited (log in out)."""
    for proc, name in procs:
        if proc.poll() is not None:
            raise StepFailed(f'start {name}: exited with code {proc.returncode} '
                             f'(see {out / (name + ".log")})')


def _wait_ready(node, timeout, procs, out):
    """Wait until the plan service exists and the recorder listens to the stream and the plan."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        _check_running(procs, out)
        names = dict(node.get_topic_names_and_types())
        ready = ('/primary_controller/joint_states' in names
                 and node.count_subscribers('/primary_controller/joint_states') >= 1
                 and node.count_subscribers('/primary_controller/planned_path') >= 1
                 and node.count_subscribers('/primary_controller/dynamics') >= 1
                 and any(n == 'primary_controller' for n, _ in
                         node.get_node_names_and_namespaces()))
        if ready:
            return
        time.sleep(0.1)
    raise StepFailed('start nodes: controller_node and recorder_node not connected after '
                     f'{timeout:g} s')


def _wait_connected(procs, timeout, out):
    """Wait (timeout s) until both nodes are connected (`_wait_ready`) and still running."""
    import rclpy
    from ..ros.node_main import try_shutdown
    rclpy.init()
    probe = rclpy.create_node('demo_probe')
    try:
        _wait_ready(probe, timeout, procs, out)
    finally:
        probe.destroy_node()
        try_shutdown()
    _check_running(procs, out)


def _wait_closed_file(timeout):
    """Return the path published on /mcap_recorder/closed_files (transient local)."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from ..ros.node_main import try_shutdown
    rclpy.init()
    node = rclpy.create_node('demo_waiter')
    got = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, '/mcap_recorder/closed_files',
                             lambda m: got.append(m.data), qos)
    deadline = time.monotonic() + timeout
    try:
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        try_shutdown()
    if not got:
        raise StepFailed(f'wait for the run file: none closed within {timeout:g} s')
    return Path(got[-1])


def run_demo(out_dir, timeout=60.0, update_docs=None):
    """Run every step; return the compare_run exit code. Raises StepFailed."""
    out = Path(out_dir)
    runs, figures = out / 'runs', out / 'figures'
    out.mkdir(parents=True, exist_ok=True)
    localhost_dds()
    print(f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, discovery '
          f'{os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; output in {out}')
    controller, clog = start_node('controller_node', [], out / 'controller_node.log')
    recorder, rlog = start_node('recorder_node', ['--ros-args', '-p', f'output_dir:={runs}'],
                                out / 'recorder_node.log')
    procs = [(recorder, 'recorder_node'), (controller, 'controller_node')]
    try:
        _wait_connected(procs, timeout, out)
        print('step 1/4: controller_node and recorder_node running')
        _send_request(timeout)
        print('step 2/4: the paper request was accepted')
        mcap_file = _wait_closed_file(timeout)
        print(f'step 3/4: run file closed: {mcap_file}')
    finally:
        errors = stop_nodes(procs)
        clog.close()
        rlog.close()
    if errors:
        raise StepFailed('; '.join(errors))
    print('step 4/4: nodes stopped cleanly; compare_run:')
    table = _compare(mcap_file, out, figures, timeout)
    if update_docs:
        _update_docs(figures, Path(update_docs))
    print(f'\nMCAP run file: {mcap_file}\nfigures:       {figures}/\n'
          f'table:         {table} (JSON: {out / "compare.json"})\n'
          f'node logs:     {out}/controller_node.log, {out}/recorder_node.log')
    return 0


def _send_request(timeout):
    """Send the paper's request with plan_trajectory (timeout s), print its answer; or fail."""
    try:
        call = subprocess.run(_exe('plan_trajectory') + REQUEST, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise StepFailed(f'plan_trajectory: no outcome within {timeout:g} s') from None
    print('  ' + (call.stdout.strip() or call.stderr.strip()))
    if call.returncode != 0:
        raise StepFailed(f'plan_trajectory: exit code {call.returncode}: '
                         f'{call.stdout.strip()} {call.stderr.strip()}')


def _compare(mcap_file, out, figures, timeout):
    """Run compare_run --plots --json on the run file, print and keep its table; its path."""
    table = out / 'compare.txt'
    try:
        cmp = subprocess.run(_exe('compare_run') + [str(mcap_file), '--plots', str(figures),
                                                    '--json', str(out / 'compare.json')],
                             capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise StepFailed(f'compare_run: not finished within {timeout:g} s') from None
    table.write_text(cmp.stdout, encoding='utf-8')
    print(cmp.stdout.rstrip())
    if cmp.returncode != 0:
        raise StepFailed(f'compare_run: exit code {cmp.returncode}: {cmp.stderr.strip()}')
    return table


def _update_docs(figures, docs):
    """Copy figures 3 and 4 into docs with the digest of the model they show."""
    docs.mkdir(parents=True, exist_ok=True)
    for name in ('fig3_M1m.png', 'fig4_M2m.png'):
        shutil.copy(figures / name, docs / name)
    (docs / 'model.sha256').write_text(model_digest() + '\n', encoding='utf-8')
    print(f'figures 3 and 4 copied to {docs} (model digest in model.sha256)')


def main(argv=None):
    """Run the demo; exit 0 on success, 1 naming the failed step."""
    p = argparse.ArgumentParser(prog='demo', description=__doc__.split('\n\n')[0])
    p.add_argument('--out', default='out', help='output directory (default out/)')
    p.add_argument('--timeout', type=float, default=60.0, help='per-step timeout, s')
    p.add_argument('--update-docs', metavar='DIR',
                   help='copy figures 3 and 4 into DIR (docs/figures for the README)')
    args = p.parse_args(argv)
    return run_steps('demo', 'FAILED at step',
                     lambda: run_demo(args.out, args.timeout, args.update_docs))


def run_steps(name, failed, steps):
    """Return steps()'s exit code and say how long it took; a failed step: one line, 1."""
    started = time.monotonic()
    try:
        code = steps()
    except (StepFailed, OSError) as exc:
        print(f'{name} {failed}: {exc}', file=sys.stderr)
        return 1
    print(f'{name} finished in {time.monotonic() - started:.1f} s')
    return code


if __name__ == '__main__':
    sys.exit(main())
