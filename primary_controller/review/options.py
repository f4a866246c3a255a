# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The numeric command-line options of the review tools (size_motors, compare_run), checked.

argparse's float() takes 'inf', 'nan' and '1e999' (inf) as numbers; a run length, a
tolerance or a bound that is not finite, or out of its range, would be judged with (a PASS
over nan figures). Here each option is read from its text: a finite number (a whole one for
an index) within its range, else `BadOption`, whose message is the one line the tool prints
(exit 2), naming the option and the value as typed.
"""
import math


class BadOption(ValueError):
    """A numeric option that is not a finite number in its range; the message is the line."""


def number(option, text, what, low=None, above=None, high=None):
    """
    Return the finite float of an option's text, or raise BadOption naming option and text.

    what: what it is, with its unit ('a length in s'); low: the least value allowed (>=), above:
    the value it must exceed (>), high: the largest allowed (<=); None: no bound.
    """
    bounds = [f'{sign} {v:g}' for sign, v in (('>=', low), ('>', above), ('<=', high))
              if v is not None]
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if (not math.isfinite(value) or low is not None and value < low
            or above is not None and value <= above or high is not None and value > high):
        bound = f' {" and ".join(bounds)}' if bounds else ''
        raise BadOption(f'{option} {text}: expected {what}, a finite number{bound}')
    return value


def index(option, text, what):
    """Return the whole number >= 0 of an option's text, or raise BadOption (what: its use)."""
    try:
        value = int(text, 10)
    except (TypeError, ValueError):
        value = -1
    if value < 0:
        raise BadOption(f'{option} {text}: expected a whole number >= 0 ({what})')
    return value
