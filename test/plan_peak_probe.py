# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The planner's peak memory per model, traced in a process of its own (`python plan_peak_probe.py`).

tracemalloc counts every thread of a process; a test process that also runs nodes (executor
threads, listeners) would add their allocations to the plan's peak. Prints one JSON list of
[model name, peak bytes of plan_line for a 20 s line (20001 samples), plan_memory_bytes].
"""
import json
import math
import tracemalloc

import numpy as np

from chains import paper_model, seven_r_chain, six_r_chain
from primary_controller.core import planner
from primary_controller.core.planner import PlannerSettings, plan_line, tip_pose


def main():
    rows = []
    for model in (paper_model(), six_r_chain().model(), seven_r_chain().model()):
        q0 = np.full(model.n, 0.3) if model.n > 2 else np.array([0.0, math.pi / 2])
        x0, R0 = tip_pose(model, q0)
        goal = x0 + np.array([0.0, 0.01, 0.0])
        six = model.task_dim == 6
        settings = PlannerSettings(max_duration=1e4)
        plan_line(model, q0, x0, goal, 0.5, settings, R0 if six else None,
                  R0 if six else None)      # warm: the kernels are compiled once per model
        tracemalloc.start()
        plan_line(model, q0, x0, goal, 20.0, settings, R0 if six else None, R0 if six else None)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append([model.name, peak, planner.plan_memory_bytes(model, 20001)])
    print(json.dumps(rows))


if __name__ == '__main__':
    main()
