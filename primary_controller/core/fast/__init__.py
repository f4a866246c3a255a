# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Compiled kernels of the core's algorithms: speed only, each tested against `core`.

`tracer` (trace an algorithm once per model, emit a straight-line numpy program), `chain`
(arithmetic on floats, arrays or traced symbols; the per-model cache), `kinematics` (tip pose,
Jacobian, J' q', one DLS iteration), `dynamics` (Q and its four terms; Q alone).
"""
