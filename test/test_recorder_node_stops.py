# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder node stopped: SIGINT mid-run, SIGKILL then `recover`, a full disk, two SIGINTs.

A fake 1 kHz controller, `recorder_node` as a subprocess: each way of ending leaves finished
files (or, after SIGKILL, a recoverable one), with at most one line naming what went wrong.
"""
import re
import resource
import signal
import subprocess
import sys
import time

import yaml
from rosbags.highlevel import AnyReader
from primary_controller.review.run_file import JOINT_STATES
from test_recorder_support import (
    bag_dirs, begin_run, by_topic, check_run_samples, env, FakeController, joint_slice,
    read_mcap, RECOVER, Recorder, URDF,
)


def test_sigint_mid_run_leaves_a_complete_file(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path)
    try:
        begin_run(fc, rec)
        fc.wait_published(1200)           # mid-run: 1.2 s of the 5 s run
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code == 0
    (bag,) = bag_dirs(tmp_path)
    header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
    assert summary is not None and summary.chunk_indexes
    start, count = joint_slice(fc, items)
    assert count > 900
    assert 'closed run file' in rec.output
    with AnyReader([bag]) as reader:
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JOINT_STATES) == count


def test_sigkill_then_recover_loses_at_most_the_flush_bound(node, tmp_path):
    bound_s = 0.3
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, f'max_unflushed_s:={bound_s}', 'chunk_size:=268435456')  # by time
    try:
        begin_run(fc, rec)
        fc.wait_published(1500)           # 1.5 s of the 5 s run, five flush bounds
        kill_wall = time.time_ns()
        rec.proc.kill()
        rec.proc.wait()
        fc.stop()
    finally:
        rec.kill()
    (bag,) = bag_dirs(tmp_path)
    mcap = bag / f'{bag.name}_0.mcap'
    assert not (bag / 'metadata.yaml').exists()
    done = subprocess.run([str(RECOVER), str(mcap)], env=env(), capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0, done.stderr
    out = bag / f'{bag.name}_0.recovered.mcap'
    assert str(out) in done.stdout
    header, summary, items, metadata = read_mcap(out)
    start, count = joint_slice(fc, items)
    last_wall = fc.published_wall[start + count - 1]
    assert last_wall >= kill_wall - int((bound_s + 0.1) * 1e9), (kill_wall - last_wall) / 1e9
    assert [d.data for _, d in by_topic(items)['/primary_controller/robot_description']] == [URDF]
    with AnyReader([bag]) as reader:   # recover wrote metadata.yaml: the directory is a bag
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JOINT_STATES) == count


def limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))


def test_full_disk_stops_with_an_error_naming_the_file_and_keeps_earlier_runs(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    # A 1 MB file-size limit stands in for a full disk: writes fail with EFBIG instead of ENOSPC.
    rec = Recorder(tmp_path, 'compression:=none', 'run_tail_s:=0.1', 'max_unflushed_s:=0.1',
                   preexec_fn=limit_file_size)
    try:
        fc.wait_subscribed()
        fc.start()
        t_start = fc.now_ns() + 100_000_000
        fc.publish_plan(t_start, 100)
        fc.schedule_run(t_start, 100)
        rec.wait_for_line('closed run file')
        t_start = fc.now_ns() + 100_000_000
        fc.publish_plan(t_start, 5000)
        fc.schedule_run(t_start, 5000)
        code = rec.proc.wait(15)
        fc.stop()
    finally:
        rec.kill()
    assert code == 1
    first, second = bag_dirs(tmp_path)
    # Said once (a loaded machine may add loss lines of its own: they are not this error).
    errors = [line for line in rec.lines if 'ERROR' in line and 'cannot write' in line]
    assert len(errors) == 1, rec.output
    (error,) = errors
    assert f'cannot write {second / (second.name + "_0.mcap")}' in error
    assert 'File too large' in error
    header, summary, items, metadata = read_mcap(first / f'{first.name}_0.mcap')
    check_run_samples(items, *_first_run(items))
    assert (first / 'metadata.yaml').exists() and not (second / 'metadata.yaml').exists()


def _first_run(items):
    (plan,) = [d for _, c, _, d in items if c.topic == '/primary_controller/planned_path']
    return plan.header.stamp.sec * 10**9 + plan.header.stamp.nanosec, 100


# recorder_node whose stop drain lasts until a second signal (at most 10 s): as with a long
# backlog, so that the second signal surely comes while the first is being handled. The seam:
# main(core_class=...), a core whose drain waits for give_up() first.
SLOW_DRAIN = """
import sys, threading, time
from primary_controller.recording.recorder import Recorder
from primary_controller.ros import recorder_node
from primary_controller.review.run_file import DESCRIPTION, JOINT_STATES
class SlowDrain(Recorder):
    given_up = threading.Event()
    def give_up(self):
        self.given_up.set()
        super().give_up()
    def drain(self, stop_ns):
        self.given_up.wait(10.0)
        super().drain(stop_ns)
sys.exit(recorder_node.main(core_class=SlowDrain))
"""


def test_a_second_sigint_stops_at_once_with_one_line_and_exit_130(node, tmp_path):
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path, executable=[sys.executable, '-c', SLOW_DRAIN])
    try:
        begin_run(fc, rec)
        fc.wait_published(500)            # the run under way: messages are being taken
        rec.proc.send_signal(signal.SIGINT)
        rec.wait_for_line('SIGINT: stopping')   # the drain waits for the second signal
        # The subject: the stream goes on while the drain waits, so that messages received
        # before the first signal queue up unwritten (as before the split; without the pause a
        # fresh-clone run once saw the recorder not stop within 15 s of the second signal).
        time.sleep(0.2)
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code == 130, rec.output
    assert 'Traceback' not in rec.output
    (line,) = [line for line in rec.lines if 'second signal' in line]
    unwritten = int(re.search(r'(\d+) messages received before the first signal were not '
                              r'written', line).group(1))
    assert unwritten > 0 and '[ERROR]' in line and 'second signal (SIGINT)' in line
    (bag,) = bag_dirs(tmp_path)          # the file is finished all the same
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = meta['custom_data']
    assert custom['primary_controller.messages_not_written_at_stop'] == str(unwritten)
    assert custom['primary_controller.run'] == 'incomplete'
    header, summary, items, metadata = read_mcap(bag / f'{bag.name}_0.mcap')
    assert summary is not None and [m.name for m in metadata] == ['rosbag2']


def test_two_quick_sigints_never_give_a_traceback(node, tmp_path):
    """Back to back: handled as one (exit 0) or two (exit 130), a finished file either way."""
    fc = FakeController(node)
    fc.publish_description(URDF)
    rec = Recorder(tmp_path)
    try:
        begin_run(fc, rec)
        fc.wait_published(500)            # the run under way: messages are being taken
        rec.proc.send_signal(signal.SIGINT)
        time.sleep(0.01)                  # back to back: 10 ms apart
        code = rec.stop(signal.SIGINT)
        fc.stop()
    finally:
        rec.kill()
    assert code in (0, 130), rec.output
    assert 'Traceback' not in rec.output
    assert len([line for line in rec.lines if 'second signal' in line]) == (code == 130)
    (bag,) = bag_dirs(tmp_path)
    assert (bag / 'metadata.yaml').exists()
