# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench table: the Markdown rows of out/bench.md (the table the README carries) from results.

Measures nothing: `markdown(res)` turns the dict bench.py writes to out/bench.json into one row
per figure (| figure | ours | rival | ratio / target |), each part's rows only when it ran.
"""


def _three(fig, unit=' µs'):
    """Return 'p50 / p99 / max' of a figure dict, rounded to integers ('n/a' without one)."""
    if not fig:
        return 'n/a'
    return ' / '.join(f'{fig.get(k, float("nan")):.0f}' for k in ('p50', 'p99', 'max')) + unit


def _pass(ok):
    return 'PASS' if ok else 'miss'


def writer_rows(label, run, floor, timer_window):
    """Return the rows of the writer's side of one stream run: period error, lateness."""
    win = run.get('writer_window', {})
    rows = [f'| period error at the writer (source timestamps), {label}, measurement window: '
            f'p50 / p99 / max | {_three(win.get("writer_period_error_us"))} | plain timer: '
            f'{_three(timer_window.get("writer_period_error_us"))} | |']
    wl, fl = win.get('writer_lateness_us'), (floor or {}).get('writer_lateness_us')
    ratio = f'p99 {wl["p99"] / fl["p99"]:.2f}× the floor\'s' if wl and fl else ''
    # A sample the stream skips (too late to send) is missing here, not late: both are shown.
    rows.append(f'| writer-side lateness, deadline (header stamp) → written (source timestamp), '
                f'{label}, measurement window: p50 / p99 / max; samples no listener got | '
                f'{_three(wl)}; {win.get("missing", "?")} missing | floor: {_three(fl)} | '
                f'{ratio} |')
    return rows


def target_rows(label, targets, floor, idle):
    """Return one row per writer-side lateness target, each with PASS or miss."""
    fl = floor['writer_lateness_us']
    t1, t2, t3 = targets['p99_vs_floor'], targets['max_vs_floor'], targets['p99_vs_idle']
    return [f"| target: writer-side lateness p99 {label} ≤ 2 × the floor's p99 | "
            f'{t1["value_us"]:.0f} µs | floor p99 {fl["p99"]:.0f} µs | {t1["ratio"]:.2f}× '
            f'(limit {t1["limit_us"]:.0f} µs): {_pass(t1["pass"])} |',
            f"| target: writer-side lateness max {label} ≤ the floor's max + 1 ms | "
            f'{t2["value_us"]:.0f} µs | floor max {fl["max"]:.0f} µs | limit '
            f'{t2["limit_us"]:.0f} µs: {_pass(t2["pass"])} |',
            f'| target: writer-side lateness p99 {label} ≤ 1.5 × idle p99 | '
            f'{t3["value_us"]:.0f} µs | idle p99 {idle["p99"]:.0f} µs | {t3["ratio"]:.2f}× '
            f'(limit {t3["limit_us"]:.0f} µs): {_pass(t3["pass"])} |']


def fifo_row(label, run, timer):
    """Return the row of the listener under chrt -f 60 beside the normal one."""
    fifo, tfifo = run.get('fifo_listener'), (timer or {}).get('fifo_listener') or {}
    normal = run.get('stream_window', run['stream'])['period_error_us']
    head = (f'| period error at a second listener under chrt -f {fifo.get("priority", "?")} '
            f'(receive times), {label}, measurement window: p50 / p99 / max |')
    if not fifo:
        return f'{head} n/a | | |'
    if 'window' not in fifo:
        return f'{head} not run: {fifo.get("error", "?")} | | |'
    rival = (f'plain timer, same listener: {_three(tfifo["window"]["period_error_us"])}'
             if 'window' in tfifo else '')
    return (f'{head} {_three(fifo["window"]["period_error_us"])} ({fifo["scheduling"]}, '
            f'{fifo["window"].get("missing", "?")} missing; the normal listener {_three(normal)}, '
            f'{run.get("stream_window", {}).get("missing", "?")} missing) | {rival} | |')


def bounds_cell(tb, thread):
    """Return what tail_bounds and a thread's counts (bench_proc.since) measured, as text."""
    wait = thread.get('runqueue_wait_ms')
    counted = (f'; preempted {thread.get("preempted", "?")} times, '
               f'{"?" if wait is None else f"{wait:.1f}"} ms run-queue delay')
    if not tb or 'error' in tb:
        return (tb or {}).get('error', 'n/a') + counted
    worst = tb['worst'][0] if tb['worst'] else {}
    return (f'{tb["late_samples"]} of {tb["samples"]} samples written > '
            f'{tb["late_threshold_us"]:.0f} µs late in {tb["late_episodes"]} episodes, '
            f'{tb["late_with_steal_near"]} samples / {tb["late_episodes_with_steal_near"]} '
            f'episodes with steal within {tb["near_ms"]:.0f} ms (by chance: '
            f'{100 * tb["all_with_steal_near_share"]:.0f} % of all samples); the latest '
            f'{worst.get("lateness_us", float("nan")):.0f} µs with '
            f'{worst.get("steal_ms_within_50ms", float("nan")):.0f} ms steal within 50 ms'
            + counted)


def load_text(load):
    """Return '; the CPUs N % busy, M % by processes outside this run' ('' without figures)."""
    if not load:
        return ''
    return (f'; the CPUs {100 * load["busy_share"]:.0f} % busy, '
            f'{100 * load["others_share"]:.0f} % by processes outside this run')


def bounds_rows(label, run):
    """Return what the run measured about its tail: steal, preemption, the stream's own view."""
    tb = run.get('tail_bounds')
    if tb is None:
        return []
    rows = [f'| what the writer-side tail met ({label}, measurement window): hypervisor steal '
            f'(/proc/stat, both CPUs); late samples and steal near them; the stream tick '
            f'thread preempted (a higher priority took its CPU), its run-queue delay; the '
            f'machine\'s load | {run["window_steal_ms"]:.0f} ms steal '
            f'({100 * run["window_steal_share"]:.1f} % of the CPUs\' time); '
            f'{bounds_cell(tb, run.get("stream_tick_thread", {}))}'
            f'{load_text(run.get("window_load"))} | | |']
    # Keys the controller may add (skipped samples, stalls): shown as they come.
    more = {k: v for k, v in sorted(run.get('diagnostics', {}).items())
            if any(w in k for w in ('skip', 'stall', 'watchdog', 'missed'))}
    maxima = (run['wake_lateness_max_us_at_window_start'], run['wake_lateness_max_us'],
              run['publish_lateness_max_us_at_window_start'], run['publish_lateness_us']['max'])
    names = ''.join(f'; {k}' for k in more)
    values = ''.join(f'; {v}' for v in more.values())
    rows.append(f"| the stream's own view ({label}; StreamStatus on /diagnostics, every tick "
                f"since the start): wake / publish lateness max at the window's start → end"
                f'{names} | ' + '{:.0f} → {:.0f} µs / {:.0f} → {:.0f} µs'.format(*maxima)
                + f'{values} | | |')
    return rows


def stream_rows(res):
    """Return the rows of the stream runs: idle, during plans, during plans without the spin."""
    s, sp = res['stream_run'], res['plan_run']
    lat = sp['plan_latency_paper_ms']
    tm = res.get('plain_timer') or {'received_in_window': 0, 'expected': 0,
                                    'period_error_us': {'max': float('nan')}}
    floor, targets = res.get('publish_floor'), res.get('writer_lateness_targets')
    rows = []
    runs = [('idle', s), (f'during {lat["calls"]} plans', sp)]
    if 'wait_run' in res:
        runs.append((f'during {res["wait_run"]["plan_latency_paper_ms"]["calls"]} plans, '
                     'spin_margin_us 0', res['wait_run']))
    for label, run in runs:
        st, win = run['stream'], run.get('stream_window', run['stream'])
        rows.append(f'| stream at 1 kHz with the recorder, {label}: {st["expected"]} samples '
                    f'expected, received by a listener / recorded | {st["received"]} / '
                    f'{st["recorded"]} | plain timer: received {tm["received_in_window"]} of '
                    f'{tm["expected"]} | |')
        rows.append(f'| stream missing / duplicated samples ({label}) | {st["missing"]} / '
                    f'{st["duplicated"]} | | target 0 / 0 |')
        pe = win['period_error_us']
        pt = tm.get('window', tm)['period_error_us'] if 'window' in tm else {}
        ratio = pe['p99'] / pt['p99'] if pt else float('nan')
        rows.append(f'| period error at the subscriber (receive times), {label}, measurement '
                    f'window: p50 / p99 / max | {_three(pe)} | {_three(pt)} '
                    f'| p99 ratio {ratio:.2f} (target ≤ 0.5); max target ≤ '
                    '2000 µs during plans |')
        rows.append(f'| the same from the first sample on (start-up matching included): max | '
                    f'{st["period_error_us"]["max"]:.0f} µs | '
                    f'{tm["period_error_us"]["max"]:.0f} µs | |')
        rows.append(fifo_row(label, run, res.get('plain_timer')))
        rows.extend(writer_rows(label, run, floor, tm.get('writer_window', {})))
        if targets and run is sp:
            rows.extend(target_rows(label, targets, floor,
                                    s['writer_window']['writer_lateness_us']))
        rows.extend(bounds_rows(label, run))
        rows.append(f'| recorder: JointStates the listener got but the file lacks ({label}) | '
                    f'{st["recorder_lost"]} | | target 0 |')
        pub = run.get('publish_lateness_us')
        if pub:
            rows.append(f'| publisher lateness, deadline → last publish returned ({label}, every '
                        f'tick) p50 / p99 / max | {pub["p50"]:.0f} / {pub["p99"]:.0f} / '
                        f'{pub["max"]:.0f} µs | | target p99 ≤ 50 µs, max ≤ 500 µs |')
        tc = run['tick_cost_us']
        rows.append(f'| stream per-tick cost, woke → published ({label}) p50 / p99 / max | '
                    f'{tc["p50"]:.0f} / {tc["p99"]:.0f} / {tc["max"]:.0f} µs | | of a 1000 µs '
                    'period |')
    return rows


def floor_rows(floor):
    """Return the rows of the floor: one publish's cost, its writer-side lateness, its tail."""
    rows = [f'| floor: one rclpy publish of the 116 B JointState row to one reader '
            f'({floor["scheduling"]}, 1 kHz) p50 / p99 / max | {floor["p50"]:.0f} / '
            f'{floor["p99"]:.0f} / {floor["max"]:.0f} µs | | what DDS costs here |']
    if 'writer_lateness_us' in floor:
        rows.append(f"| floor: that publisher's writer-side lateness as the stream's listener "
                    f'sees it (absolute deadlines, {floor["spin_margin_us"]:.0f} µs spin, '
                    f'{floor["samples"]} samples) p50 / p99 / max; its own publish lateness '
                    f'(deadline → returned) | {_three(floor["writer_lateness_us"])}; '
                    f'{_three(floor["publish_lateness_us"])} | | what the stream\'s writer-side '
                    'lateness is held to |')
        tb = floor['tail_bounds']
        rows.append(f'| floor: what its tail met: steal meanwhile; late samples and steal near '
                    'them; its publishing thread preempted, its run-queue delay; the load of '
                    f'the CPUs | {tb.get("steal_ms", 0):.0f} ms steal; '
                    f'{bounds_cell(tb, floor.get("tick_thread", {}))}'
                    f'{load_text(floor.get("load"))} | | |')
    return rows


def plan_latency_row(sp):
    """Return the row of the paper plans' latency."""
    lat, cb = sp['plan_latency_paper_ms'], sp['plan_callback_ms']
    conv = sp.get('response_conversion_in_caller_ms', {})
    return (f'| plan latency, paper request (1151 samples), ~/plan_trajectory, call to '
            f'response (stream and recorder running) | p50 {lat["p50"]:.1f} ms, p99 '
            f'{lat["p99"]:.1f} ms ({lat["calls"]} calls); inside the node p50 '
            f'{cb["p50"]:.1f} ms, p99 {cb["p99"]:.1f} ms; rclpy turning the 1151 poses '
            f'into Python objects in the caller p50 {conv.get("p50", float("nan")):.1f} ms '
            '| | target p50 ≤ 15 ms, p99 ≤ 40 ms |')


def catalogue_rows(cat):
    """Return the rows of the catalogue's torque throughput: the worst chain, Q and Q + terms."""
    worst = min(cat, key=lambda r: r['ratio_q'])
    rows = [f'| torque throughput Q, {len(cat)} real 6- and 7-joint chains (example-robot-'
            f'data), {cat[0]["samples"]} samples: worst ({worst["robot"]}) | '
            f'{worst["q_ns"]:.0f} ns/sample | pin.rnea {worst["pin_ns"]:.0f} ns/sample '
            f'| {worst["ratio_q"]:.2f}× (target ≥ 2×; all: '
            f'{min(r["ratio_q"] for r in cat):.2f}–'
            f'{max(r["ratio_q"] for r in cat):.2f}×) |']
    worst = min(cat, key=lambda r: r['ratio_terms'])
    rows.append(f'| the same, Q with its four terms (what a plan computes): worst '
                f'({worst["robot"]}) | {worst["terms_ns"]:.0f} ns/sample | pin.rnea '
                f'{worst["pin_ns"]:.0f} ns/sample (Q only) | {worst["ratio_terms"]:.2f}× '
                f'(all: {min(r["ratio_terms"] for r in cat):.2f}–'
                f'{max(r["ratio_terms"] for r in cat):.2f}×) |')
    return rows


def arms_row(arms):
    """Return the row of the Panda's and the UR5's plans."""
    pa, ur = arms['panda'], arms['ur5']
    return (f'| plan, 2 s line at 1 kHz (2001 samples), ~/check_trajectory inside the '
            f'node (answered after), Panda 7 joints / UR5 6 joints | p50 '
            f'{pa["answered_ms"]["p50"]:.1f} / {ur["answered_ms"]["p50"]:.1f} ms, p99 '
            f'{pa["answered_ms"]["p99"]:.1f} / {ur["answered_ms"]["p99"]:.1f} ms '
            f'(planning alone p50 {pa["planned_ms"]["p50"]:.1f} / '
            f'{ur["planned_ms"]["p50"]:.1f} ms) | | Panda ≤ 50 ms, Panda / UR5 '
            f'{arms["panda_over_ur5"]:.2f} (target ≤ 2) |')


def throughput_table_rows(throughput):
    """Return the rows of the torque throughput (bench_plans.throughput_rows), closed form too."""
    rows = []
    for r in throughput:
        rows.append(f'| torque throughput, {r["robot"]}, {r["samples"]} samples | '
                    f'{r["ours_ns"]:.0f} ns/sample | pin.rnea {r["pin_ns"]:.0f} ns/sample | '
                    f'{r["ratio"]:.2f}× (target ≥ {r["target"]}×) |')
        if r.get('closed_form_ns'):
            rows.append(f'| closed form eq. (20)-(24), {r["robot"]} | '
                        f'{r["closed_form_ns"]:.0f} ns/sample | | |')
    return rows


def fast_row(fast):
    """Return the row of the 5 kHz stream."""
    st = fast['stream']
    return (f'| stream at {fast["rate_hz"]:g} Hz for {fast["window_s"]:.0f} s during '
            f'{fast["plan_latency_paper_ms"]["calls"]} plans: missing / duplicated / '
            f'unrecorded of {st["expected"]} | {st["missing"]} / {st["duplicated"]} / '
            f'{st["recorder_lost"]} | | target 0 missing |')


def long_row(long):
    """Return the row of the 300 s check: the stream's longest pause, the memory."""
    m = long['rss_mb']
    return (f'| a 300 s ~/check_trajectory ({long["samples"]} samples, answered in '
            f'{long["call_s"]:.1f} s): the stream\'s longest pause meanwhile; the '
            f'controller\'s memory idle / peak / after | {long["longest_pause_ms"]:.1f} '
            f'ms; {m["idle"]:.0f} / {m["peak"]:.0f} / {m["after"]:.0f} MB (hypervisor '
            f'steal meanwhile {long["steal_ms"]:.0f} ms) | | pause ≤ 2 ms; after ≤ idle '
            '+ 50 MB |')


def recorder_rows(s):
    """Return the rows of the recorder in the idle stream run: CPU share, bytes on disk."""
    rec = (s or {}).get('recorder', {})
    rows = []
    if s:
        rows.append(f'| recorder CPU share of one core (idle stream) | '
                    f'{100 * s["recorder_cpu_share"]:.0f} % | | |')
    if rec:
        rows.append(f'| recorder bytes per message on disk (zstd); JointState CDR size | '
                    f'{rec["bytes_per_message_on_disk"]:.1f} B; {rec["joint_state_cdr_bytes"]} '
                    f'B | | |')
    return rows


def markdown(res):
    """Return the Markdown table of the results."""
    m = res['machine']
    rows = [f'Measured {res["date"]} on {m["cpu"]} ({m["cores"]} cores), Python {m["python"]}, '
            f'numpy {m["numpy"]}, Pinocchio {m.get("pinocchio", "?")}.', '',
            '| figure | ours | rival | ratio / target |', '|---|---|---|---|']
    if res.get('catalogue_throughput', []):
        rows.extend(catalogue_rows(res['catalogue_throughput']))
    if res.get('arm_plans'):
        rows.append(arms_row(res['arm_plans']))
    rows.extend(throughput_table_rows(res.get('throughput', [])))
    if res.get('sim_tracking'):
        import bench_sim
        rows.extend(bench_sim.markdown_rows(res['sim_tracking']))
    s, sp = res.get('stream_run'), res.get('plan_run')
    if sp:
        rows.append(plan_latency_row(sp))
    pl = res.get('puma_check_ms')
    if pl:
        rows.append(f'| plan latency, PUMA 560 10 s line (10001 samples), ~/check_trajectory | '
                    f'p50 {pl["p50"]:.0f} ms, p99 {pl["p99"]:.0f} ms ({pl["calls"]} calls) | | |')
    if s and sp:
        rows.extend(stream_rows(res))
    if res.get('fast_run'):
        rows.append(fast_row(res['fast_run']))
    if res.get('long_check'):
        rows.append(long_row(res['long_check']))
    if res.get('publish_floor'):
        rows.extend(floor_rows(res['publish_floor']))
    rows.extend(recorder_rows(s))
    return '\n'.join(rows) + '\n' + _stress_and_freeze(res)


def _stress_and_freeze(res):
    """Return the stress table (bench_stress) and the freeze lines, when they were run."""
    out = []
    if res.get('stress'):
        import bench_stress
        out += ['', 'Readers joining and leaving a motion (scripts/bench_stress.py):', '',
                bench_stress.table(res['stress'])]
    if res.get('freeze'):
        out += ['', 'Freezes of the stream (scripts/bench_freeze.py):', '']
        out += [f'- {line}' for line in res['freeze']]
    return '\n'.join(out) + ('\n' if out else '')
