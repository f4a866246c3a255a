# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The recorder node's parameters and command line: bad values give one line and exit 2 (or 1).

And the installed config/recorder.yaml mirrors the declared parameters; the topic names and
patterns it resolves; the run files' names.
"""
import subprocess

import pytest
from param_files import assert_config_mirrors
from test_recorder_support import env, RECORDER

from primary_controller.recording.lanes import bag_name
from primary_controller.control import recorder_config


def test_bad_parameters_and_unusable_output_dir_give_one_clear_line(tmp_path):
    blocker = tmp_path / 'file.txt'
    blocker.write_text('not a directory')
    cases = [
        (['split:=sometimes'], 2, ('split', 'sometimes')),
        (['compression:=gzip'], 2, ('compression', 'gzip')),
        (['chunk_size:=5'], 2, ('chunk_size', '5')),
        (['max_unflushed_s:=fast'], 2, ('max_unflushed_s', 'fast')),
        ([f'output_dir:={blocker}/runs'], 1, (f'{blocker}/runs',)),
    ]
    procs = []
    for params, _, _ in cases:
        out = tmp_path / 'out' if not params[0].startswith('output_dir') else None
        args = [str(RECORDER), '--ros-args']
        if out is not None:
            args += ['-p', f'output_dir:={out}']
        for param in params:
            args += ['-p', param]
        procs.append(subprocess.Popen(args, env=env(), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    for proc, (params, code, words) in zip(procs, cases):
        stdout, stderr = proc.communicate(timeout=30)
        assert proc.returncode == code, (params, stdout, stderr)
        lines = [line for line in (stdout + stderr).splitlines() if line.strip()]
        assert len(lines) == 1, lines
        assert 'Traceback' not in lines[0] and all(w in lines[0] for w in words), lines
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())


def test_config_file_mirrors_the_declared_parameters():
    assert_config_mirrors(recorder_config, 'recorder.yaml', 'mcap_recorder')


def test_names_patterns_and_bag_names():
    assert recorder_config.resolve_name('joint_states', '/', '/mcap_recorder') == '/joint_states'
    assert recorder_config.resolve_name('joint_states', '/arm', '/arm/rec') == '/arm/joint_states'
    assert recorder_config.resolve_name('~/x', '/arm', '/arm/rec') == '/arm/rec/x'
    pattern = recorder_config.topic_pattern('/primary_controller/*')
    assert pattern.match('/primary_controller/dynamics')
    assert not pattern.match('/primary_controller/a/b') and not pattern.match('/other')
    assert recorder_config.topic_pattern('/a/**').match('/a/b/c')
    assert bag_name('run', 1797210123_123456789) == \
        'run_20261214T010203_123456789'
    names = [bag_name('run', t) for t in (5 * 10**9, 5 * 10**9 + 1, 6 * 10**9)]
    assert names == sorted(names) and len(set(names)) == 3


def one_line_run(args, timeout=30):
    """Run the recorder with args; return (exit code, non-empty output lines)."""
    done = subprocess.run([str(RECORDER), '--ros-args', *args], env=env(), capture_output=True,
                          text=True, timeout=timeout)
    return done.returncode, [line for line in (done.stdout + done.stderr).splitlines()
                             if line.strip()]


@pytest.mark.parametrize('args, words', [
    (['-p', 'output_dir:='], ('-p output_dir:=', 'no value')),
    (['-p', 'split:=continuous', '-p'], ('trailing -p',)),
    (['--params-file', '/nonexistent/recorder.yaml'],
     ('/nonexistent/recorder.yaml', 'no such file')),
    (['--params-file'], ('trailing --params-file',)),
])
def test_command_line_errors_give_one_line_and_exit_2(args, words):
    """rclpy.init refuses these (RCLError): one line naming the problem, exit code 2."""
    code, lines = one_line_run(args)
    assert code == 2, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith('[ERROR] [mcap_recorder]: bad command line: '), lines
    assert all(w in lines[0] for w in words) and 'Traceback' not in lines[0], lines


@pytest.mark.parametrize('before, after, named', [
    (['--bogus'], [], 'argument --bogus ('),
    ([], ['--', 'extra', 'more'], 'arguments extra more ('),
])
def test_arguments_outside_ros_args_are_refused(before, after, named, tmp_path):
    """An option of its own (it has none) was silently ignored: one line naming it, exit 2."""
    out = tmp_path / 'out'
    done = subprocess.run([str(RECORDER), *before, '--ros-args', '-p', f'output_dir:={out}',
                           *after], env=env(), capture_output=True, text=True, timeout=30)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1, (done.returncode, lines)
    assert lines[0].startswith('[ERROR] [mcap_recorder]: bad command line: unknown '
                               + named), lines
    assert not out.exists()
