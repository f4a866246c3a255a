# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The review tools' numeric options as a user types them (issue 28, item 6): one line, exit 2.

size_motors and compare_run, the installed console scripts, on the demo's recorded paper run
(conftest.demo_run_dir) with config/motors_paper_2dof.yaml. A value that is not a finite number
in its range (argparse's float() takes 'inf', 'nan' and '1e999') is one line on stderr naming
the option and the value as typed, exit 2, nothing on stdout, no traceback. Before: --cycle inf
printed nan/-inf figures and PASS (exit 0), --cycle nan was taken as the run length (PASS),
--tolerance -1 or nan was judged with (FAIL ... > tolerance nan, exit 1). The same file with
good values passes: the option is what is refused.
"""
import subprocess
import sys
from pathlib import Path

import pytest

from chains import REPO

BIN = Path(sys.prefix) / 'bin'
MOTORS = REPO / 'config' / 'motors_paper_2dof.yaml'
CYCLE = "expected the cycle's length in s, a finite number > 0"
TORQUE = 'expected a torque in N m, a finite number >= 0'
DISTANCE = 'expected a distance in mm, a finite number >= 0'
INDEX = 'expected a whole number >= 0 (the run of the file, 0: the first)'


@pytest.fixture(scope='module')
def run_file(demo_run_dir):
    """Return the demo's run file."""
    return demo_run_dir[1]


def tool(name, *args):
    """Run a console script of the venv; return (exit code, stdout, stderr)."""
    done = subprocess.run([str(BIN / name), *map(str, args)], capture_output=True, text=True,
                          timeout=120)
    return done.returncode, done.stdout, done.stderr


@pytest.mark.parametrize('option, line', [
    (['--cycle', 'inf'], f'--cycle inf: {CYCLE}'),
    (['--cycle=-inf'], f'--cycle -inf: {CYCLE}'),
    (['--cycle', 'nan'], f'--cycle nan: {CYCLE}'),
    (['--cycle', '0'], f'--cycle 0: {CYCLE}'),
    (['--cycle', 'two'], f'--cycle two: {CYCLE}'),
])
def test_size_motors_refuses_a_cycle_that_is_not_a_finite_length(run_file, option, line):
    code, out, err = tool('size_motors', run_file, '--motors', MOTORS, *option)
    assert (code, out, err) == (2, '', f'size_motors: {line}\n')


def test_size_motors_passes_the_same_run_with_a_finite_cycle(run_file):
    code, out, err = tool('size_motors', run_file, '--motors', MOTORS, '--cycle', '3')
    assert code == 0, err
    assert out.splitlines()[-1] == 'PASS: every joint within its ratings'
    assert 'nan' not in out and 'inf ' not in out


@pytest.mark.parametrize('option, line', [
    (['--tolerance=-1'], f'--tolerance -1: {TORQUE}'),
    (['--tolerance', 'nan'], f'--tolerance nan: {TORQUE}'),
    (['--tolerance', 'inf'], f'--tolerance inf: {TORQUE}'),
    (['--tolerance', '1e999'], f'--tolerance 1e999: {TORQUE}'),
    (['--tracking-bound', 'nan'], f'--tracking-bound nan: {DISTANCE}'),
    (['--tracking-bound=-0.5'], f'--tracking-bound -0.5: {DISTANCE}'),
    (['--run-index=-1'], f'--run-index -1: {INDEX}'),
    (['--run-index', '1.5'], f'--run-index 1.5: {INDEX}'),
    (['--run-index', 'two'], f'--run-index two: {INDEX}'),
])
def test_compare_run_refuses_numbers_out_of_range_naming_the_option(run_file, option, line):
    code, out, err = tool('compare_run', run_file, *option)
    assert (code, out, err) == (2, '', f'compare_run: {line}\n')


def test_compare_run_passes_the_same_run_with_good_numbers(run_file):
    code, out, err = tool('compare_run', run_file, '--tolerance', '1e-6', '--run-index', '0')
    assert code == 0, out + err
    assert out.splitlines()[-1] == 'PASS: max error within 1e-06 N m, no sample missing'


@pytest.mark.parametrize('rate', ['inf', '0.5', 'fast'])
def test_paper_demo_refuses_a_rate_out_of_range_in_one_line(rate):
    code, out, err = tool('paper_demo', '--rate', rate)
    assert code == 2 and out == '', (code, out, err)
    assert err == (f'paper_demo: --rate {rate}: expected a sample rate in Hz, a finite number '
                   '>= 1 and <= 10000\n'), err
