# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""paper_demo: the paper's case from the engine alone, at the default and at any other rate."""
import pytest

from primary_controller.review import paper_demo


@pytest.mark.parametrize('rate, samples', [(1000.0, 1151), (500.0, 576), (2000.0, 2301)])
def test_the_engine_meets_the_closed_forms_at_any_rate(capsys, rate, samples):
    """--rate 500 ended in 'shapes (1151,2) (576,2)': the plan was sampled at 1 kHz always."""
    assert paper_demo.main(['--rate', str(rate)]) == 0
    out = capsys.readouterr().out
    assert f'{samples} samples at {rate:g} Hz' in out, out
    assert 'max |dQ| = ' in out


def test_a_rate_out_of_range_is_one_line_and_exit_2(capsys):
    assert paper_demo.main(['--rate', '0']) == 2
    captured = capsys.readouterr()
    assert captured.out == '' and captured.err == (
        'paper_demo: --rate 0: expected a sample rate in Hz, a finite number >= 1 and <= 10000\n')
