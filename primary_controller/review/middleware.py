# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The middleware a process of ours runs on: the default (Fast DDS) or the Cyclone DDS kit.

The PyPI wheels' rcl links rmw_fastrtps_cpp itself, so RMW_IMPLEMENTATION alone cannot switch
it: the kit (rmw_cyclonedds_cpp jazzy built against the wheels; PC_CYCLONEDDS_KIT, default
../shared/ros2-jazzy-rmw-cyclonedds beside the repository) has an env.sh that preloads its rmw
over it. `environment('cyclonedds')` is the environment that script makes (sourced by bash, so
the kit alone says what it needs); `unavailable` says in one line why the kit cannot run here
(no kit, or its Debian libraries libddsc0debian and libiceoryx-binding-c2 missing). On a ROS 2
Jazzy install the same is `RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`. Standard library only.
"""
import os
import subprocess
import sys
from pathlib import Path

MIDDLEWARES = ('fastdds', 'cyclonedds')
KIT_VARIABLE = 'PC_CYCLONEDDS_KIT'
DEBIAN_PACKAGES = ('libddsc0debian', 'libiceoryx-binding-c2')
RMW_LIBRARY = 'librmw_cyclonedds_cpp.so'
# What shows in /proc/PID/maps: Cyclone's core library; Fast DDS's shared-memory segments.
CYCLONE_MAPPED, FASTDDS_MAPPED = 'libddsc.so', '/dev/shm/fastrtps_'


def kit_dir():
    """Return the Cyclone DDS kit's directory (PC_CYCLONEDDS_KIT, else ../shared's)."""
    default = Path(__file__).resolve().parents[2].parent / 'shared' / 'ros2-jazzy-rmw-cyclonedds'
    return Path(os.environ.get(KIT_VARIABLE) or default)


def unavailable(kit=None):
    """Return '' if the Cyclone DDS kit can run here, else one line saying why not."""
    kit = Path(kit or kit_dir())
    library = kit / 'install' / 'lib' / RMW_LIBRARY
    if not (kit / 'env.sh').is_file() or not library.is_file():
        return f'no Cyclone DDS kit at {kit} (env.sh, install/lib/{RMW_LIBRARY}; {KIT_VARIABLE})'
    env = environment('cyclonedds', kit=kit)
    env.pop('LD_PRELOAD', None)
    try:
        ldd = subprocess.run(['ldd', str(library)], env=env, capture_output=True, text=True,
                             timeout=30)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f'cannot check the libraries of {library}: {err}'
    missing = sorted({line.split()[0] for line in ldd.stdout.splitlines()
                      if 'not found' in line})
    if missing:
        return (f'the Cyclone DDS kit needs {", ".join(missing)}: apt-get install '
                f'{" ".join(DEBIAN_PACKAGES)}')
    return ''


def environment(middleware, base=None, kit=None):
    """
    Return a dict: the environment in which our processes use the middleware named.

    fastdds: base (os.environ) without a kit's preload or RMW_IMPLEMENTATION; cyclonedds: base
    after the kit's env.sh (`. env.sh VENV`, this interpreter's venv).
    """
    env = dict(os.environ if base is None else base)
    preload = [p for p in env.get('LD_PRELOAD', '').split() if not p.endswith(RMW_LIBRARY)]
    env.pop('RMW_IMPLEMENTATION', None)
    env['LD_PRELOAD'] = ' '.join(preload)
    if not env['LD_PRELOAD']:
        del env['LD_PRELOAD']
    if middleware == 'fastdds':
        return env
    if middleware != 'cyclonedds':
        raise ValueError(f'middleware {middleware!r}: one of {", ".join(MIDDLEWARES)}')
    script = Path(kit or kit_dir()) / 'env.sh'
    out = subprocess.run(['bash', '-c', '. "$0" "$1" && env -0', str(script), sys.prefix],
                         env=env, capture_output=True, check=True, timeout=30).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


def mapped(pid):
    """Return which middleware process pid runs on from its maps: 'cyclonedds', 'fastdds', ''."""
    try:
        maps = Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return ''
    if FASTDDS_MAPPED in maps:
        return 'fastdds'
    return 'cyclonedds' if CYCLONE_MAPPED in maps else ''
