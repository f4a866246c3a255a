# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench figures from the listeners' files: what a stream's samples tell, no process started.

- `stream_figures`: at a subscriber (receive times): samples received, missing / duplicated on
  the deadline grid, period error, latency (receive time - header stamp).
- `writer_figures`: at the writer (rmw's source timestamps, over every sample any listener got):
  period error and writer-side lateness (source timestamp - header stamp, the deadline).
- `tail_bounds`: the writer-side tail against the hypervisor's steal near it.
- `writer_targets`: the stream's writer-side lateness during plans against the floor's and the
  idle stream's. Percentiles p50 / p99 / max throughout, times in us unless named otherwise.
"""
from pathlib import Path

import numpy as np

from bench_proc import ticks_ms

LATE_US = 1000.0       # a sample written later than this after its deadline is "late"
NEAR_MS = 20.0         # steal this close to a sample's deadline..write span is "near" it


def percentiles(values, ps=(50, 99)):
    """Return {'p50': .., 'p99': .., 'max': ..} of values (NaN for none)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {f'p{p}': float('nan') for p in ps} | {'max': float('nan')}
    out = {f'p{p}': float(np.percentile(values, p)) for p in ps}
    out['max'] = float(values.max())
    return out


def grid_counts(stamps, period_ns):
    """Return missing / duplicated / expected samples of stamps on the deadline grid."""
    k = np.round((stamps - stamps.min()) / period_ns).astype(np.int64)
    counts = np.bincount(k)
    return {'missing': int(np.count_nonzero(counts == 0)),
            'duplicated': int(np.sum(counts[counts > 1] - 1)),
            'expected_from_stamps': int(k.max() + 1)}


def stream_figures(npz, rate, t_from=None, t_to=None, grid=True):
    """Return stream quality from a listener file: counts, missing/duplicates, period error."""
    d = np.load(npz)
    stamps, received = d['stamps'], d['received']
    if t_from is not None:
        keep = (stamps >= t_from) & (stamps <= t_to)
        stamps, received = stamps[keep], received[keep]
    period_ns = 1e9 / rate
    out = {'received': int(len(stamps))}
    if grid and len(stamps):
        out |= grid_counts(stamps, period_ns)
    order = np.argsort(received, kind='stable')
    err_us = np.abs(np.diff(received[order]) - period_ns) * 1e-3
    out['period_error_us'] = percentiles(err_us)
    out['latency_us'] = percentiles((received - stamps) * 1e-3) if grid else None
    return out


def written_samples(npzs, t_from=None, t_to=None):
    """
    Return (stamps, sources) of the samples any of the listener files has, once each, by stamp.

    sources: rmw's source timestamps, the writer's clock when it wrote each sample (the same
    for every reader of it); t_from, t_to: the stamps kept.
    """
    files = [np.load(f) for f in npzs]
    stamps = np.concatenate([d['stamps'] for d in files])
    sources = np.concatenate([d['sources'] for d in files])
    if t_from is not None:
        keep = (stamps >= t_from) & (stamps <= t_to)
        stamps, sources = stamps[keep], sources[keep]
    stamps, first = np.unique(stamps, return_index=True)
    return stamps, sources[first]


def writer_figures(npzs, rate, t_from=None, t_to=None, grid=True):
    """
    Return the writer's side of a stream from its listeners' files (every sample any one got).

    The period error at the writer (diff of source timestamps minus the period) and, with grid
    (header stamps on the deadline grid), the writer-side lateness (source timestamp - header
    stamp: how late after its deadline each sample left the writer) and the samples no
    listener got (skipped by the stream, or lost by every listener).
    """
    stamps, sources = written_samples(npzs, t_from, t_to)
    period_ns = 1e9 / rate
    out = {'from': [Path(f).name for f in npzs], 'samples': int(stamps.size)}
    if grid and stamps.size:
        out['missing'] = grid_counts(stamps, period_ns)['missing']
    written = np.sort(sources, kind='stable')
    out['writer_period_error_us'] = percentiles(np.abs(np.diff(written) - period_ns) * 1e-3)
    out['writer_lateness_us'] = percentiles((sources - stamps) * 1e-3) if grid else None
    return out


def _steal_between(at, ticks):
    """Return f(a, b): steal ticks from the last reading before a to the first one after b."""
    def steal_ticks_between(a, b):
        i = np.clip(np.searchsorted(at, a, 'right') - 1, 0, at.size - 1)
        j = np.clip(np.searchsorted(at, b, 'left'), 0, at.size - 1)
        return ticks[j] - ticks[i]
    return steal_ticks_between


def _latest_episodes(late, is_late, episode):
    """Return the indices of the latest sample of each of the three latest late episodes."""
    worst = np.argsort(late)[::-1][:1]
    if episode.size:
        latest = np.argsort(late[is_late])[::-1]         # of the late samples, latest first
        _, first = np.unique(episode[latest], return_index=True)
        worst = np.flatnonzero(is_late)[latest[np.sort(first)][:3]]
    return worst


def tail_bounds(npzs, steal_npz, t_from, t_to, late_us=LATE_US, near_ms=NEAR_MS):
    """
    Return what the listeners measured about the writer-side tail in a window: steal near it.

    Samples of the listener files npzs (written_samples) stamped in [t_from, t_to] written
    more than late_us after their deadline,
    and how many of them had hypervisor steal (steal_npz's /proc/stat timeline) within near_ms
    of the span from their deadline to their write, against the share of all the window's
    samples that had (what chance gives); the same for episodes (runs of consecutive late
    samples: one stall makes many); the latest sample of each of the three latest episodes,
    with the steal from 50 ms before its deadline to 50 ms after its write.
    /proc/stat counts steal in clock ticks (10 ms): a shorter steal may show late or not at all.
    """
    stamps, sources = written_samples(npzs, t_from, t_to)
    s = np.load(steal_npz)
    at, ticks = s['steal_at'], s['steal_ticks']
    if not stamps.size or at.size < 2:
        return {'error': 'no samples or no steal timeline in the window'}
    steal_ticks_between = _steal_between(at, ticks)
    late = (sources - stamps) * 1e-3
    margin = int(near_ms * 1e6)
    near = steal_ticks_between(stamps - margin, sources + margin) > 0
    is_late = late > late_us
    episode = np.cumsum(is_late & ~np.r_[False, is_late[:-1]])[is_late]    # 1, 1, 2, ...
    episodes_near = np.unique(episode[near[is_late]])
    inside = (at >= t_from) & (at <= t_to)
    gaps = np.diff(at[inside]) * 1e-6 if np.count_nonzero(inside) > 1 else np.zeros(1)
    worst = _latest_episodes(late, is_late, episode)
    span = steal_ticks_between(max(t_from, int(at[0])), min(t_to, int(at[-1])))
    return {'late_threshold_us': late_us, 'near_ms': near_ms, 'samples': int(stamps.size),
            'steal_ms': ticks_ms(int(span)),
            'late_samples': int(is_late.sum()),
            'late_with_steal_near': int(np.count_nonzero(near & is_late)),
            'late_episodes': int(episode.max()) if episode.size else 0,
            'late_episodes_with_steal_near': int(episodes_near.size),
            'all_with_steal_near_share': float(near.mean()),
            'steal_from': f'{Path(steal_npz).name} ({s["scheduling"]})',
            'steal_readings_max_gap_ms': float(gaps.max()),
            'worst': [{'lateness_us': float(late[i]), 'steal_ms_within_50ms': ticks_ms(
                int(steal_ticks_between(stamps[i] - 50_000_000, sources[i] + 50_000_000)))}
                for i in worst]}


def writer_targets(res):
    """
    Return the stream's writer-side lateness targets (its plans run) against the same run's.

    p99 during plans <= 2 x the floor's p99; max during plans <= the floor's max + 1 ms; p99
    during plans <= 1.5 x the idle stream's p99 (all in the measurement windows).
    """
    floor = res['publish_floor']['writer_lateness_us']
    idle = res['stream_run']['writer_window']['writer_lateness_us']
    plans = res['plan_run']['writer_window']['writer_lateness_us']
    targets = {'p99_vs_floor': {'rule': "p99 during plans <= 2 x the floor's p99",
                                'value_us': plans['p99'], 'limit_us': 2.0 * floor['p99'],
                                'ratio': plans['p99'] / floor['p99']},
               'max_vs_floor': {'rule': "max during plans <= the floor's max + 1 ms",
                                'value_us': plans['max'], 'limit_us': floor['max'] + 1000.0,
                                'excess_us': plans['max'] - floor['max']},
               'p99_vs_idle': {'rule': 'p99 during plans <= 1.5 x idle p99',
                               'value_us': plans['p99'], 'limit_us': 1.5 * idle['p99'],
                               'ratio': plans['p99'] / idle['p99']}}
    for t in targets.values():
        t['pass'] = bool(t['value_us'] <= t['limit_us'])
    # Skipped samples are not in the lateness figures: how many the plans window lacks.
    targets['missing_in_plans_window'] = res['plan_run']['writer_window'].get('missing')
    return targets
