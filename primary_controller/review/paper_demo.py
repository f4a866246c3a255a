# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
paper_demo: compute the paper's case with the general engine and print a summary.

The URDF model (config/paper_2dof.urdf + the motor inertias of paper_2dof.yaml) follows
(0.5, 0.3) -> (0.5, 0.5) m in 1.15 s (eq. (14)-(15)); the torques of eq. (7) are checked against
the closed forms of eq. (20)-(24), and the peaks of M_1m and M_2m (figures 3 and 4) printed.
"""
import argparse
import sys

import numpy as np

from ..control.controller_config import config_from_file
from ..core import paper_2dof
from ..core.planner import plan_line, PlannerSettings
from ..paths import config_file
from .options import BadOption, number


def peak_table(t, Q, names):
    """Return lines: per joint the peak |Q| with its time, the max and min with theirs."""
    lines = [f'{"joint":<10}{"peak |Q| N m":>14}{"at t s":>9}{"max N m":>12}{"at t s":>9}'
             f'{"min N m":>12}{"at t s":>9}']
    for j, name in enumerate(names):
        k_abs, k_max, k_min = np.argmax(np.abs(Q[:, j])), np.argmax(Q[:, j]), np.argmin(Q[:, j])
        lines.append(f'{name:<10}{abs(Q[k_abs, j]):>14.6f}{t[k_abs]:>9.3f}{Q[k_max, j]:>12.6f}'
                     f'{t[k_max]:>9.3f}{Q[k_min, j]:>12.6f}{t[k_min]:>9.3f}')
    return lines


def main(argv=None):
    """Print the paper case's summary; exit 1 if the engine disagrees with eq. (20)-(24)."""
    p = argparse.ArgumentParser(prog='paper_demo', description=__doc__.split('\n\n')[0])
    p.add_argument('--rate', default='1000', help='sample rate, Hz (default 1000)')
    args = p.parse_args(argv)
    try:
        rate = number('--rate', args.rate, 'a sample rate in Hz', low=1.0, high=10000.0)
    except BadOption as exc:     # one line, exit 2, as compare_run and size_motors
        print(f'paper_demo: {exc}', file=sys.stderr)
        return 2
    args.rate = rate
    config = config_from_file()     # config/paper_2dof.yaml, as the node starts
    model = config.model
    plan = plan_line(model, config.initial_positions, paper_2dof.PAPER_START + (0.0,),
                     paper_2dof.PAPER_GOAL + (0.0,), paper_2dof.PAPER_DURATION,
                     PlannerSettings(rate_hz=args.rate))
    _, _, _, _, Q_ref = paper_2dof.paper_case(args.rate)
    error = float(np.max(np.abs(plan.terms.Q - Q_ref)))
    print(f'Paper case (Badoiu, fig. 2): O_s (0.5, 0.3) -> (0.5, 0.5) m in '
          f'{plan.duration:g} s, {len(plan.t)} samples at {args.rate:g} Hz')
    print(f'model: {config_file("paper_2dof.urdf")} ({model.n} joints {list(model.joint_names)}, '
          f'motor inertias {model.motor_inertias.tolist()} kg m^2, gravity '
          f'{model.gravity.tolist()} m/s^2)')
    print('M_1m = Q[joint1], M_2m = Q[joint2] (figures 3 and 4):')
    for line in peak_table(plan.t, plan.terms.Q, model.joint_names):
        print('  ' + line)
    print(f'general engine vs closed form eq. (20)-(24): max |dQ| = {error:.3g} N m')
    if error > 1e-9:
        print('FAILED: the engine disagrees with the closed forms', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
