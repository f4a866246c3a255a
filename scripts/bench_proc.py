# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
What the benchmarks read from /proc: a process's CPU time and status lines, the machine's steal.

One copy of each reader for bench.py and its helper processes (bench_listener.py samples the
hypervisor's steal while it listens).
"""
import os

CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid):
    """Return utime + stime of a process, s (from /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def status_field(pid, key):
    """Return the first field of a /proc/PID/status line ('VmRSS', ...) as an int, or None."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith(key + ':'):
                    return int(line.split()[1])
    except OSError:     # the process has ended
        pass
    return None


def cpu_ticks():
    """
    Return the machine's CPU time since boot, all CPUs, in clock ticks (/proc/stat).

    (busy, all): busy is user + nice + system + irq + softirq; all adds idle, iowait and steal.
    """
    user, nice, system, idle, iowait, irq, softirq, steal = _all_cpus()
    busy = user + nice + system + irq + softirq
    return busy, busy + idle + iowait + steal


def steal_ticks():
    """Return the hypervisor's steal time of all CPUs since boot, in clock ticks (/proc/stat)."""
    return _all_cpus()[7]


def _all_cpus():
    """Return the first 8 counts of /proc/stat's 'cpu' line (user ... steal), clock ticks."""
    with open('/proc/stat') as f:
        return [int(v) for v in f.readline().split()[1:9]]


def ticks_ms(ticks):
    """Return clock ticks (of /proc) in ms."""
    return ticks * 1000.0 / CLK_TCK


def schedstat(pid):
    """Return (on CPU, waiting on a run queue) of a process's main thread, ns, or None."""
    try:
        with open(f'/proc/{pid}/schedstat') as f:
            on_cpu, waiting, _ = (int(v) for v in f.read().split())
    except (OSError, ValueError):    # the process has ended, or no schedstats in this kernel
        return None
    return on_cpu, waiting


def main_thread(pid):
    """
    Return what Linux counted so far of a process's main thread (the stream's tick thread).

    Preemptions (involuntary context switches: a higher priority took its CPU), the time it was
    runnable but waited for a CPU and its CPU time, ms; None where unknown (no pid, ended).
    """
    sched = schedstat(pid) if pid else None
    return {'preempted': status_field(pid, 'nonvoluntary_ctxt_switches') if pid else None,
            'runqueue_wait_ms': sched[1] * 1e-6 if sched else None,
            'on_cpu_ms': sched[0] * 1e-6 if sched else None}


def since(before, after):
    """Return after - before of each count of two main_thread() results (None if unknown)."""
    return {k: None if None in (v, after[k]) else after[k] - v for k, v in before.items()}


def load_now(pids):
    """Return what load_since needs: the machine's CPU ticks now and the CPU s of pids."""
    return cpu_ticks(), sum(cpu_seconds(pid) for pid in pids)


def load_since(before, pids):
    """
    Return the machine's CPU load since before = load_now(pids).

    The share of all CPUs' time busy, and the share taken by processes other than pids (busy
    minus theirs: a test suite running meanwhile, say), from /proc/stat and /proc/PID/stat.
    """
    (busy0, all0), ours0 = before
    busy1, all1 = cpu_ticks()
    total_s = ticks_ms(all1 - all0) * 1e-3
    busy_s = ticks_ms(busy1 - busy0) * 1e-3
    ours_s = sum(cpu_seconds(pid) for pid in pids) - ours0
    return {'busy_share': busy_s / total_s, 'others_share': max(busy_s - ours_s, 0.0) / total_s,
            'ours_cpu_s': ours_s}
