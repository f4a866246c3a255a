# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The last effort command on a fake clock: the G row of the last sample out, or a fixed row."""
import pytest
from stream_fakes import (last, LIMIT, PERIOD, stop_plan, stop_scheduler)


@pytest.mark.parametrize('stop_after, expected', [
    (2, (51, 0)),          # idle: the first hold's G row
    (7, (52, 4)),          # mid-motion: A's G row of its 5th sample
    (11, (52, 8)),         # A's 9th sample out (its 10th will be B's first)
    (12, (53, 0)),         # B's first sample, at A's end stamp: A released
    (21, (53, 9)),         # B's last sample out, B released: its row was kept
    (22, (153, 0)),        # B's hold
])
def test_the_last_command_is_the_g_row_of_the_last_published_sample(stop_after, expected):
    s, world = stop_scheduler(stop_after)
    a, b = stop_plan(2, 10), stop_plan(3, 10)

    def offers():
        s.offer(a, 0, PERIOD)
        s.offer(b, s.end_ns(a), 0)
    world.actions[2] = offers
    s.run(world.wait_until)
    assert len(world.samples) == stop_after
    assert last(s) == expected
    assert world.released == [a, b][:(stop_after >= 12) + (stop_after >= 21)]


def test_the_last_command_after_a_skip_is_the_g_row_of_the_sample_before_it():
    """A stall skips A's rest and its end: A is released, its last published row is kept."""
    s, world = stop_scheduler(30, max_late_periods=LIMIT)
    a = stop_plan(2, 20)
    world.actions[2] = lambda: s.offer(a, 0, PERIOD)
    world.stalls[7] = 40 * PERIOD           # 2 hold samples and A's 0-4 out, then the stall

    def stop_at_the_skip(samples, *_):
        world.skips.append(samples)
        s.stop()                            # a stop handled right after the skip
    s.on_skip = stop_at_the_skip
    s.run(world.wait_until)
    assert world.released == [a] and world.skips and last(s) == (52, 4)


@pytest.mark.parametrize('command', ['zero', 'nan'])
def test_zero_and_nan_are_their_fixed_row_and_none_is_nothing(command):
    s, world = stop_scheduler(8)
    s.stop_command, s.stop_row = command, b'fixed row'
    world.actions[2] = lambda: s.offer(stop_plan(2, 10), 0, PERIOD)
    s.run(world.wait_until)
    assert s.last_command() == b'fixed row'
    s.stop_command = 'none'
    assert s.last_command() is None
    s.stop_command, s.stop_topic = 'hold', None      # no effort topic
    assert s.last_command() is None


def test_nothing_published_is_no_last_command():
    s, world = stop_scheduler(5)
    assert s.last_command() is None
