# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
make bench rows: how closely the MuJoCo plant follows the plan open loop (issue 14's bounds).

No DDS and no node: each robot's demo request is planned by `core.planner.plan_line` and its
torques are applied to the plant `plant_node` builds (`review.sim_demo.offline`: the same
URDF, motor inertias as armature, gravity, linear hold between the 1 kHz samples). The figure
is the max distance of the simulated tip from the planned line (eq. (14)); `make sim` measures
the same over DDS. Run alone: `python scripts/bench_sim.py` (exit 1 when a bound is missed).
"""
import sys

# (robot of review.sim_demo, label of the row)
CASES = (('paper', 'paper 2-DOF, 1.15 s line (1151 samples)'),
         ('puma560', 'PUMA 560 with gravity, 3 s line (3001 samples)'))


def tracking_rows():
    """Return one dict per case: max tip deviation from the line, bound, errors, verdict."""
    from primary_controller.review.sim_demo import offline
    from primary_controller.review.tracking import tracking_ok
    rows = []
    for robot, label in CASES:
        report, bound = offline(robot)
        rows.append({'robot': robot, 'label': label, 'samples': report.planned_samples,
                     'missing': report.missing_samples,
                     'max_line_deviation_mm': report.max_line_deviation * 1e3,
                     'max_tip_error_mm': report.max_tip_error * 1e3,
                     'final_position_error_mm': report.final_position_error * 1e3,
                     'bound_mm': bound * 1e3, 'pass': tracking_ok(report, bound)})
    return rows


def markdown_rows(rows):
    """Return the table rows (Markdown) of `tracking_rows`."""
    return [f'| plant tracking open loop (MuJoCo, offline), {r["label"]}: max tip deviation '
            f'from the planned line | {1e3 * r["max_line_deviation_mm"]:.3g} µm (same-stamp '
            f'error {1e3 * r["max_tip_error_mm"]:.3g} µm, final '
            f'{1e3 * r["final_position_error_mm"]:.3g} µm) | | '
            f'target ≤ {r["bound_mm"]:g} mm: {"PASS" if r["pass"] else "FAIL"} |'
            for r in rows]


def main():
    """Print the rows; return 0 when every case is within its bound, else 1."""
    rows = tracking_rows()
    print('| figure | ours | rival | ratio / target |\n|---|---|---|---|')
    print('\n'.join(markdown_rows(rows)))
    return 0 if all(r['pass'] for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
