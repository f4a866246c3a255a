# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The executables' entry points: a Ctrl-C while a node is still importing ends it quietly.

The console scripts import this light module, then the node's module with SIGINT only noted: a
SIGINT during the imports (numpy, rclpy: up to a second, more on a loaded machine) raised
KeyboardInterrupt inside them, and numpy turns that into an ImportError ("PyCapsule_Import
could not import module datetime"): a traceback and exit 1. A SIGINT noted meanwhile ends the
process with 0, as a Ctrl-C of a running node does.
"""
import importlib
import signal
import sys


def run_guarded(module, function='main'):
    """Import module with SIGINT noted, then return module.function() (0 after a SIGINT)."""
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
    try:
        main = getattr(importlib.import_module(module), function)
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        return 0
    try:
        return main()
    except KeyboardInterrupt:   # before the node installed its own handling
        return 0


def controller_node():
    """Run `controller_node` (primary_controller.ros.controller_node.main)."""
    sys.exit(run_guarded('primary_controller.ros.controller_node'))


def recorder_node():
    """Run `recorder_node` (primary_controller.ros.recorder_node.main)."""
    sys.exit(run_guarded('primary_controller.ros.recorder_node'))


def plan_trajectory():
    """Run `plan_trajectory` (primary_controller.ros.plan_client.main)."""
    sys.exit(run_guarded('primary_controller.ros.plan_client'))


def plant_node():
    """Run `plant_node` (primary_controller.ros.plant_node.main)."""
    sys.exit(run_guarded('primary_controller.ros.plant_node'))
