# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Real-time scheduling of the calling thread, as ros2_control's controller_manager asks for it.

SCHED_FIFO at a priority (its `thread_priority`, default 50), memory locked (its `lock_memory`)
and an optional CPU set (its `cpu_affinity`); see the controller_manager user documentation,
"Determinism". Every request is best effort: what the OS refuses is said in one line, with what
to configure, and the thread runs on as it was. Linux only (os.sched_setscheduler, mlockall).
"""
import ctypes
import errno
import os
import threading

MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4
PR_SET_TIMERSLACK = 29
HOW_TO = ('allow it with rtprio 99 and memlock unlimited for the user in '
          '/etc/security/limits.conf (or CAP_SYS_NICE and CAP_IPC_LOCK; in docker --cap-add '
          'sys_nice --ulimit rtprio=99 --ulimit memlock=-1)')


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def _lock_memory():
    """
    Lock the process's pages in RAM; return '' or why not.

    MCL_ONFAULT locks pages when first touched instead of populating every new mapping at
    once (a plan mapped in the stream process would otherwise cost a page-table walk of its
    whole size between two ticks).
    """
    libc = _libc()
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0:
        return ''
    code = ctypes.get_errno()
    if code == errno.EINVAL and libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:   # Linux < 4.4
        return ''
    return f'memory not locked ({os.strerror(ctypes.get_errno() or code)})'


def reduce_timer_slack():
    """Ask Linux for 1 ns timer slack on this thread (default 50 us; ignored for SCHED_FIFO)."""
    try:
        _libc().prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def raise_other_threads(priority):
    """
    Put the process's other threads on SCHED_FIFO at priority (best effort); return how many.

    The middleware's threads of the stream process (Fast DDS's event, receive and discovery
    threads) hold locks the tick thread's publish call needs; left on normal scheduling they
    are preempted by any busy process (the planner), and the tick thread waits for them
    (priority inversion: tens of ms were measured during plans).
    """
    me = threading.get_native_id()
    raised = 0
    for name in os.listdir('/proc/self/task'):
        tid = int(name)
        if tid == me:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            raised += 1
        except OSError:   # refused, or the thread has ended
            pass
    return raised


def configure_realtime(priority, lock_memory=True, cpu_affinity=()):
    """
    Apply what is asked to the calling thread; return (what holds, one warning line or '').

    priority: SCHED_FIFO priority 1-99, 0 = normal scheduling (the process's other threads get
    priority - 1, see raise_other_threads); lock_memory: mlockall; cpu_affinity: CPUs the
    thread may run on (empty = any).
    """
    scheduling, extras, refused = 'normal scheduling', [], []
    reduce_timer_slack()
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            scheduling = f'SCHED_FIFO priority {priority}'
            if raise_other_threads(max(1, priority - 1)):
                extras.append(f'middleware threads at {max(1, priority - 1)}')
        except OSError as exc:
            refused.append(f'SCHED_FIFO priority {priority} refused ({exc.strerror})')
        if lock_memory:
            why = _lock_memory()
            (refused if why else extras).append(why or 'memory locked')
    if cpu_affinity:
        try:
            os.sched_setaffinity(0, set(cpu_affinity))
            extras.append(f'on CPUs {sorted(set(cpu_affinity))}')
        except OSError as exc:
            refused.append(f'cpu_affinity {list(cpu_affinity)} refused ({exc.strerror})')
    held = ', '.join([scheduling] + extras)
    warning = ''
    if refused:
        warning = f'real-time request not met: {"; ".join(refused)}; running with {held}; {HOW_TO}'
    return held, warning
