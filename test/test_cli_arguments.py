# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The command lines of the executables as a user types them: a bad one is one line and exit 2.

Through the installed entry points (subprocesses): a --ros-args part rcl refuses
(RCLInvalidROSArgsError), a name rclpy refuses (InvalidTopicNameException) was a traceback and
exit 1 from controller_node, plant_node and plan_trajectory; and a -p typo is named as a params
file's is (the WARN with the closest declared name).
"""
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from test_recorder_support import env

BIN = Path(sys.prefix) / 'bin'
NODES = {'controller_node': 'primary_controller', 'plant_node': 'plant',
         'recorder_node': 'mcap_recorder'}
OUT = 'recordings'     # the recorder's, in the test's directory
PLAN = ['--start', '0.5', '0.3', '--goal', '0.5', '0.5', '--duration', '1', '--timeout', '0.5']


def one_line_run(tmp_path, *command):
    """Run an executable of ours in tmp_path; return (exit code, its non-empty output lines)."""
    done = subprocess.run([str(BIN / command[0]), *command[1:]], cwd=tmp_path, env=env(),
                          capture_output=True, text=True, timeout=120)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    return done.returncode, lines


def assert_one_line(code, lines, *words):
    assert code == 2, (code, lines)
    assert len(lines) == 1 and 'Traceback' not in lines[0], lines
    assert all(word in lines[0] for word in words), lines


@pytest.fixture
def broken_yaml(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('/**/primary_controller:\n  ros__parameters:\n    start_tolerance: [0.1\n')
    return path


ROS_ARGS = {
    'broken params file': (['--params-file', 'broken.yaml'],
                           ("Couldn't parse params file", "'--params-file broken.yaml'",
                            'line 3')),
    'missing params file': (['--params-file', 'missing.yaml'],
                            ('--params-file missing.yaml: no such file',)),
    'unclosed list': (['-p', 'start_tolerance:=[0.1'],
                      ("Couldn't parse parameter override rule", "'-p start_tolerance:=[0.1'")),
    'trailing --params-file': (['--params-file'], ('trailing --params-file',)),
    'bad remap': (['-r', '__ns:=bad-ns'], ('-r __ns:=bad-ns', 'remap rule')),
}


@pytest.mark.parametrize('executable', sorted(NODES))
@pytest.mark.parametrize('case', sorted(ROS_ARGS))
def test_a_command_line_rcl_refuses_is_one_line_and_exit_2(executable, case, tmp_path,
                                                           broken_yaml):
    """controller_node and plant_node raised RCLInvalidROSArgsError (rc 1), the recorder not."""
    args, words = ROS_ARGS[case]
    code, lines = one_line_run(tmp_path, executable, '--ros-args', *args)
    assert_one_line(code, lines, 'bad command line: ', *words)
    assert f'[{NODES[executable]}]' in lines[0], lines


def test_a_bad_remap_rule_says_what_a_remap_rule_is(tmp_path):
    """What a remap rule is: rcl's own text is its lexer's ("Expected lexeme type 19, ...")."""
    code, lines = one_line_run(tmp_path, 'plant_node', '--ros-args', '-r', '__ns:=bad-ns')
    assert_one_line(code, lines, '[plant] bad command line: -r __ns:=bad-ns: not a remap rule '
                    "(FROM:=TO, names of letters, digits, '_' and '/'; rcl: Expected lexeme")


@pytest.mark.parametrize('args, words', [
    (['--namespace', 'bad-ns'], ('--namespace bad-ns: namespace must not contain characters',
                                 "(at '-', character 5 of '/bad-ns')")),
    (['--service', 'bad-svc'], ('--service bad-svc: service name must not contain characters',
                                "(at '-', character 4 of 'bad-svc')")),
    (['--service', '/a//b'], ("--service /a//b: service name must not contain repeated '/'",)),
    (['--service', '{x}'], ('--service {x}: unknown substitution: {x}',)),
    (['--ros-args', '--params-file'], ('bad command line: ', 'trailing --params-file')),
    (['--ros-args', '--params-file', 'broken.yaml'], ("'--params-file broken.yaml'",)),
])
def test_plan_trajectory_names_a_bad_name_or_ros_argument(args, words, tmp_path, broken_yaml):
    """Refused where rclpy raised (InvalidTopicNameException, RCLError): rc 1 before."""
    code, lines = one_line_run(tmp_path, 'plan_trajectory', *PLAN, *args)
    assert_one_line(code, lines, 'plan_trajectory: ', *words)


class Running:
    """A node of ours as a subprocess, its output read line by line in a thread."""

    def __init__(self, tmp_path, executable, *ros_args):
        self.proc = subprocess.Popen([str(BIN / executable), '--ros-args', *ros_args],
                                     cwd=tmp_path, env=env(), stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines, self._queue = [], queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self._queue.put(line.rstrip('\n'))
        self._queue.put(None)

    def wait_for(self, text, timeout=60.0):
        """Return the first output line containing text (bounded wait: AssertionError)."""
        deadline = time.monotonic() + timeout
        found = [line for line in self.lines if text in line]
        while not found:
            try:
                line = self._queue.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                line = None
            if line is None:
                raise AssertionError(f'no {text!r} in the output:\n' + '\n'.join(self.lines))
            self.lines.append(line)
            found = [line] if text in line else []
        return found[0]

    def stop(self):
        """SIGINT, and wait (bounded); return the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError('did not stop:\n' + '\n'.join(self.lines)) from None


@pytest.mark.parametrize('executable, ros_args, wanted', [
    ('controller_node',
     ['-p', 'start_tolerence:=0.1', '-p', 'joint_limit.joint1.max_velocity:=1.0'],
     'unknown parameters joint_limit.joint1.max_velocity (did you mean '
     'joint_limits.joint1.max_velocity?), start_tolerence (did you mean start_tolerance?): '
     'ignored'),
    ('plant_node', ['-p', 'plant:kp:=50.0'],
     '-p plant:kp:=50.0: gives kp to the node /plant, not to this node (/cliplan/plant): '
     'ignored (write -p kp:=50.0)'),
    ('recorder_node', ['-p', f'output_dir:={OUT}', '-p', 'mcap_recordr:split:=continuous'],
     '-p mcap_recordr:split:=continuous: gives split to the node /mcap_recordr, not to this '
     'node (/mcap_recorder): ignored (did you mean -p mcap_recorder:split:=continuous?)'),
])
def test_a_typo_given_with_p_is_named_with_the_closest_name(executable, ros_args, wanted,
                                                            tmp_path):
    """
    A -p typo is one WARN with the closest declared name, and the node runs on.

    A family member's typo (joint_limit.NAME for joint_limits.NAME) had no "did you mean"; a
    -p NODE:NAME:=VALUE whose NODE is misspelt, or a node in a namespace (rcl reads NODE as
    /NODE), is dropped by rcl without a word.
    """
    namespace = [] if executable == 'recorder_node' else ['-r', f'__ns:=/cli{executable[:4]}']
    node = Running(tmp_path, executable, *namespace, *ros_args)
    try:
        line = node.wait_for(wanted)
    finally:
        code = node.stop()
    assert '[WARN]' in line, line
    assert code == 0, '\n'.join(node.lines)
