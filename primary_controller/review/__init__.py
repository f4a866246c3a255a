# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Offline review of recorded runs and the paper's case: comparison, figures, the demo.

`comparison` (a run against an independent reference, numpy), `run_file` (a recorded run file
read into arrays), `compare_run` (the CLI), `plots`,
`tracking` (plan vs plant), `arrays` (recorded messages -> arrays, the tracking input),
`demo_run` (`make demo`), `sim_demo` (`make sim`), `paper_demo` (the paper's case from the
engine alone).
"""
