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


def steal_ticks():
    """Return the hypervisor's steal time of all CPUs since boot, in clock ticks (/proc/stat)."""
    with open('/proc/stat') as f:
        return int(f.readline().split()[8])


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
