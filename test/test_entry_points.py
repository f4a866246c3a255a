# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""The executables' entry points: a Ctrl-C while the node's module is still importing, exit 0."""
import sys

from primary_controller.ros import entry_points

# A module that gets SIGINT in the middle of its import and, like numpy's C extension (whose
# PyCapsule_Import of datetime sees the KeyboardInterrupt), turns it into an ImportError.
INTERRUPTED_IMPORT = """
import os
import signal
import time

try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)      # the handler runs here
except KeyboardInterrupt:
    raise ImportError('PyCapsule_Import could not import module "datetime"') from None
ran = []


def main():
    ran.append(True)
    return 7
"""


def test_a_sigint_during_the_imports_ends_quietly_without_running_the_node(tmp_path,
                                                                           monkeypatch):
    (tmp_path / 'interrupted_node.py').write_text(INTERRUPTED_IMPORT)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert entry_points.run_guarded('interrupted_node') == 0   # not an ImportError traceback
    assert sys.modules['interrupted_node'].ran == []     # and the node did not start


def test_without_a_signal_the_node_runs(tmp_path, monkeypatch):
    (tmp_path / 'plain_node.py').write_text('def main():\n    return 7\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert entry_points.run_guarded('plain_node') == 7
