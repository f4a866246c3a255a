# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
Drive a `Plant` with a torque stream: simulation time follows the samples' stamps.

No rclpy. A stream is a sequence of samples (stamp t_k in ns, effort Q_k (n,), and for the
optional joint PD the planned q_k, q'_k). The plant starts at the state given for the first
sample; when sample k arrives the simulation is integrated from t_(k-1) to t_k and its state
at t_k is the output for sample k. Wall time and DDS jitter never enter: only the stamps.

Between two samples the effort is (`hold`):

- 'linear' (default): Q(t) = Q_(k-1) + (Q_k - Q_(k-1)) (t - t_(k-1)) / (t_k - t_(k-1)). The
  samples are values of a smooth Q(t) (the plan), so linear interpolation follows it to
  O(h^2 Q''), where a hold follows it to O(h Q') with a systematic half-period lag; it is
  causal here because the interval is integrated once its end sample has arrived (the output
  for sample k is the state at t_k). The offline check of issue 14 used it.
- 'zero': Q_(k-1) held over [t_(k-1), t_k), as a DAC that applies each command until the
  next one.

Each interval is cut into ceil((t_k - t_(k-1)) / max_step_s) equal steps; within a step the
applied force is constant (MuJoCo's qfrc_applied), at the value of the hold rule at the step's
midpoint (exact impulse for a linear Q over the step). The joint PD around the feedforward,
Q + kp (q_ref - q) + kd (q'_ref - q'), is evaluated at every step from the simulated state
and the reference interpolated by the same rule: a joint servo at the simulation rate.
"""
import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .plant import PlantError

HOLDS = ('linear', 'zero')


@dataclass(frozen=True)
class SimulatedRun:
    """
    The plant's samples at the stream's stamps.

    t_ns (N,) int ns; q, dq (N, n) rad or m and rad/s or m/s; effort (N, n) N m or N applied at
    t_k (feedforward plus PD); tip_x (N, 3) m and tip_R (N, 3, 3) in the base frame.
    """

    t_ns: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray
    tip_x: np.ndarray
    tip_R: np.ndarray


@dataclass(frozen=True)
class PlantSample:
    """One output: stamp t_ns, q, dq, applied effort (n,), tip x (3,) m, R (3, 3)."""

    t_ns: int
    q: np.ndarray
    dq: np.ndarray
    effort: np.ndarray
    tip_x: np.ndarray
    tip_R: np.ndarray


def _gains(plant, name, value):
    if value is None or len(value) == 0:
        return np.zeros(plant.n)
    value = np.asarray(value, dtype=float).ravel()
    if value.shape != (plant.n,) or not np.all(np.isfinite(value)) or np.any(value < 0.0):
        raise PlantError(f'{name}={value.tolist()}: expected {plant.n} finite values >= 0 '
                         f'(joints {list(plant.joint_names)})')
    return value


def _held(hold, a, b, steps):
    """Return the hold rule's values (steps, n) at the integration steps from sample a to b."""
    if hold == 'zero':
        return np.broadcast_to(a, (steps,) + a.shape)       # a, until the next sample
    s = (np.arange(steps) + 0.5) / steps        # 'linear': at the step midpoints
    return a + s[:, None] * (b - a)


class Simulator:
    """
    A plant in motion (MuJoCo data), advanced sample by sample; what the plant node runs.

    hold: 'linear' or 'zero' (module docstring); kp (n,) N m/rad, kd (n,) N m s/rad (N/m, N s/m
    for prismatic joints), default zeros: the pure feedforward of the paper.
    """

    def __init__(self, plant, hold='linear', kp=None, kd=None):
        if hold not in HOLDS:
            raise PlantError(f'hold={hold!r}: expected one of {", ".join(HOLDS)}')
        self.plant = plant
        self.hold = hold
        self.kp = _gains(plant, 'kp', kp)
        self.kd = _gains(plant, 'kd', kd)
        self.feedback = bool(np.any(self.kp) or np.any(self.kd))
        self.model = copy.copy(plant.model)      # its own timestep
        self.data = mujoco.MjData(self.model)
        self.qi, self.vi = plant.qpos_index, plant.dof_index
        self.t_ns = None
        self.previous = None     # (effort, q_ref, dq_ref) of the last sample

    @property
    def started(self):
        """Return True once reset (the first sample) has set the state."""
        return self.t_ns is not None

    def reset(self, t_ns, q, dq=None, effort=None, q_ref=None, dq_ref=None):
        """Set the state q, dq (n,) at t_ns (int ns) with that sample; return its output."""
        n = self.plant.n
        self.data = mujoco.MjData(self.model)
        self.data.qpos[self.qi] = np.asarray(q, dtype=float)
        self.data.qvel[self.vi] = np.zeros(n) if dq is None else np.asarray(dq, dtype=float)
        self.t_ns = int(t_ns)
        self.previous = self._sample(effort, q_ref, dq_ref)
        return self._output()

    def _sample(self, effort, q_ref, dq_ref):
        n = self.plant.n
        effort = np.zeros(n) if effort is None else np.asarray(effort, dtype=float)
        if effort.shape != (n,):
            raise PlantError(f'effort: expected {n} values, got {effort.size}')
        if self.feedback and (q_ref is None or dq_ref is None):
            raise PlantError('kp or kd given: every sample needs the planned q and dq')
        if not self.feedback:       # the references only serve the PD
            return effort, None, None
        return effort, np.asarray(q_ref, dtype=float), np.asarray(dq_ref, dtype=float)

    def state(self):
        """Return the simulated q, dq (n,) now."""
        return self.data.qpos[self.qi].copy(), self.data.qvel[self.vi].copy()

    def _applied(self, effort, q_ref=None, dq_ref=None, state=None):
        """Return the applied effort (n,): the feedforward, plus the PD at state (q, dq) or now."""
        if not self.feedback:
            return effort
        q, dq = self.state() if state is None else state
        return effort + self.kp * (q_ref - q) + self.kd * (dq_ref - dq)

    def _output(self):
        mujoco.mj_kinematics(self.model, self.data)
        q, dq = self.state()
        effort = self._applied(*self.previous, state=(q, dq))
        body = self.plant.tip_body
        return PlantSample(self.t_ns, q, dq, effort, self.data.xpos[body].copy(),
                           self.data.xmat[body].reshape(3, 3).copy())

    def advance(self, t_ns, effort, q_ref=None, dq_ref=None):
        """
        Integrate to the stamp t_ns (int ns, after the last one) under the rule of `hold`.

        effort (n,) N m or N, q_ref, dq_ref (n,) the planned state of the same stamp (needed
        with PD). Return the `PlantSample` at t_ns.
        """
        if not self.started:
            raise PlantError('advance before reset: the first sample sets the state')
        t_ns = int(t_ns)
        if t_ns <= self.t_ns:
            raise PlantError(f'stamp {t_ns} ns is not after the last one ({self.t_ns} ns)')
        current = self._sample(effort, q_ref, dq_ref)
        interval = (t_ns - self.t_ns) * 1e-9
        steps = max(1, math.ceil(interval / self.plant.max_step_s - 1e-9))
        self.model.opt.timestep = interval / steps
        # Per step: the feedforward (and the PD's references) by the hold rule.
        held = [_held(self.hold, a, b, steps)
                for a, b in zip(self.previous, current) if a is not None]
        frc = self.data.qfrc_applied
        if self.hold == 'zero' and not self.feedback:     # one force over the interval
            frc[self.vi] = held[0][0]
            mujoco.mj_step(self.model, self.data, nstep=steps)
        else:
            for values in zip(*held):
                frc[self.vi] = self._applied(*values)
                mujoco.mj_step(self.model, self.data)
        if not math.isfinite(float(self.data.qpos.sum() + self.data.qvel.sum())):
            raise PlantError(f'the simulation diverged before {t_ns} ns (non-finite state)')
        self.t_ns = t_ns
        self.previous = current
        return self._output()


def simulate(plant, t_ns, effort, q0, dq0=None, hold='linear', kp=None, kd=None, q_ref=None,
             dq_ref=None):
    """
    Return the `SimulatedRun` of the plant driven by samples (t_ns (N,) int ns, effort (N, n)).

    The state at t_ns[0] is q0, dq0 (n,) (dq0 default zeros); hold, kp, kd as `Simulator`;
    q_ref, dq_ref (N, n): the planned states for the PD. Pure: the plant is not modified.
    """
    t_ns = np.asarray(t_ns, dtype=np.int64)
    effort = np.asarray(effort, dtype=float)
    if effort.shape != (len(t_ns), plant.n) or len(t_ns) == 0:
        raise PlantError(f'effort: expected shape ({len(t_ns)}, {plant.n}), got {effort.shape}')
    if np.any(np.diff(t_ns) <= 0):
        raise PlantError('t_ns: stamps must increase')
    sim = Simulator(plant, hold, kp, kd)
    ref = (lambda k: (None, None)) if q_ref is None else (lambda k: (q_ref[k], dq_ref[k]))
    out = [sim.reset(t_ns[0], q0, dq0, effort[0], *ref(0))]
    for k in range(1, len(t_ns)):
        out.append(sim.advance(t_ns[k], effort[k], *ref(k)))
    return SimulatedRun(t_ns=t_ns.copy(), q=np.array([s.q for s in out]),
                        dq=np.array([s.dq for s in out]),
                        effort=np.array([s.effort for s in out]),
                        tip_x=np.array([s.tip_x for s in out]),
                        tip_R=np.array([s.tip_R for s in out]))
