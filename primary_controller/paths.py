# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""Where the package's installed files are (ament share directory, or the source tree)."""
from pathlib import Path

PACKAGE = 'primary_controller'


def share_directory():
    """Return share/primary_controller (ament index), or the source tree when not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
        try:
            return Path(get_package_share_directory(PACKAGE))
        except (PackageNotFoundError, OSError):   # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1]


def config_file(name):
    """Return the path of an installed config file (e.g. the name 'paper_2dof.urdf')."""
    return share_directory() / 'config' / name
