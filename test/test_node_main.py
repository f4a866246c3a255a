# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""node_main.try_shutdown: the signal thread's shutdown racing ours is no error (rclpy#1352)."""
import pytest
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from primary_controller.ros import node_main

ALREADY = ('failed to shutdown: rcl_shutdown already called on the given context, at '
           '/project/src/rcl/init.c:333')


def _racing_try_shutdown(shut_first):
    """Return a stand-in for rclpy.try_shutdown that loses the race against the signal thread."""
    def try_shutdown(context=None):
        if shut_first:      # the signal thread's rcl_shutdown came in between ok() and ours
            context.shutdown()
        raise _rclpy.RCLError(ALREADY)
    return try_shutdown


def test_a_context_shut_down_under_our_try_shutdown_is_the_shutdown_asked(monkeypatch):
    """The CI failure of 2026-12-25: Ctrl-C 0.3 s into start-up, exit 1 and this traceback."""
    context = rclpy.Context()
    rclpy.init(context=context)
    monkeypatch.setattr(node_main.rclpy, 'try_shutdown', _racing_try_shutdown(True))
    node_main.try_shutdown(context)
    assert not context.ok()
    with pytest.raises(_rclpy.RCLError):     # what the nodes called before
        rclpy.try_shutdown(context=context)


def test_a_failure_to_shut_down_a_context_still_up_is_raised(monkeypatch):
    """Only the race is quiet: a context that stays up after the error is a real failure."""
    context = rclpy.Context()
    rclpy.init(context=context)
    monkeypatch.setattr(node_main.rclpy, 'try_shutdown', _racing_try_shutdown(False))
    try:
        with pytest.raises(_rclpy.RCLError, match='already called'):
            node_main.try_shutdown(context)
        assert context.ok()
    finally:
        monkeypatch.undo()
        rclpy.try_shutdown(context=context)
