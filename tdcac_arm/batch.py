"""Batched closed loops: B runs of one robot, scenario and controller type stepped together.

Used by the sweep's ``batch`` executor. The plant steps every run per call
(``pin.abaInParallel`` over a ``pin.ModelPool``, then the plant's own kernels on each
column); the controllers are the ordinary ones with their per-joint gains stacked to
shape (B, n) -- every TDE controller and PID is elementwise in its joint arrays, so the
same code runs a whole batch. Runs that diverge are frozen (zero command) and reported.

Physics and control are those of :func:`tdcac_arm.simulation.simulate`: on the tested
machine the max errors agree bit for bit and the RMS errors to 1e-12 (summation order).
Only metrics are kept (max and RMS |e| after ``settle``), not the full logs.
"""

from __future__ import annotations

import copy
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from ._kernels import (WORK_FRICTION, WORK_SUM_FRICTION, WORK_SUM_V, WORK_TAU_TRY, batch_begin,
                       batch_end, batch_lcp)
from .controllers.base import Controller
from .errors import ConfigError, DivergenceError, TdcacError
from .plant import Plant
from .result import summary_row
from .robot import Robot
from .sensors import Encoder
from .simulation import SampledLoop, SimOptions, divergence_reason
from .trajectory import Trajectory

__all__ = ["BatchPlant", "stack_controllers", "simulate_batch"]


class BatchPlant:
    """``batch`` copies of :class:`Plant` (same robot, dt in s and friction), rows = runs.

    State: ``Q`` (B, n) positions (rad or m), ``V`` (B, n) velocities, ``A`` (B, n) the last
    ABA accelerations; ``work`` (N_WORK_ROWS, B, n) (rows: see :mod:`tdcac_arm._kernels`) and
    ``stick_state`` (B, n) as in :class:`Plant`.

    ``pin.abaInParallel`` takes (n, B) column-major arrays: the (B, n) row-major state's
    transposes are exactly that, so nothing is copied and its output lands in place."""

    def __init__(self, robot: Robot, dt: float, batch: int, *, friction: bool = True,
                 threads: int = 1) -> None:
        base = Plant(robot, dt, friction=friction)  # one source of the model and parameters
        self.base, self.dt, self.n, self.batch = base, base.dt, base.n, int(batch)
        self.threads = max(1, min(int(threads), self.batch))
        # one data per run (a pool smaller than the batch measured 2-10x slower)
        self.pool = pin.ModelPool(base.model, max(self.batch, self.threads))
        n, B = self.n, self.batch
        self.work = np.ascontiguousarray(np.repeat(base._work[:, None, :], B, axis=1))
        self.stick_state = np.zeros((B, n), np.int8)
        self.Q = np.repeat(robot.home[None, :], B, axis=0)
        self.V = np.zeros((B, n))
        self.A = np.zeros((B, n))
        self._moving = np.zeros(B, np.int64)
        self._need = np.zeros(B, np.bool_)

    def reset(self, q: np.ndarray) -> None:
        """All runs at rest at ``q`` (n,)."""
        self.Q[:] = np.asarray(q, float)[None, :]
        self.V[:] = 0.0
        self.stick_state[:] = 0
        self.work[WORK_FRICTION:] = 0.0  # the friction row and its sums

    def hold(self, TAU: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` steps of every run under held torques TAU (B, n; N*m or N); returns the
        per-run sums of friction torque (N*m or N) and end velocity (rad/s or m/s), (B, n)
        views valid until the next call."""
        base = self.base
        Q, V, A, work, stick_state = self.Q, self.V, self.A, self.work, self.stick_state
        joint_params, varying, dry, dt = base._joint_params, base._varying_bounds, base._dry, self.dt
        moving, need = self._moving, self._need
        model, data, pool, threads = base.model, base.data, self.pool, self.threads
        work[WORK_SUM_FRICTION:] = 0.0  # both sums
        batch_begin(TAU, V, joint_params, work, varying, moving)
        qT, vT, tT, aT = Q.T, V.T, work[WORK_TAU_TRY].T, A.T
        for _ in range(steps):
            pin.abaInParallel(threads, pool, qT, vT, tT, aT)
            if batch_end(Q, V, A, dt, joint_params, work, stick_state, TAU, varying, dry, moving,
                         need):
                idx = np.flatnonzero(need)
                minv = np.stack([pin.computeMinverse(model, data, Q[b]) for b in idx])
                failed = batch_lcp(Q, V, A, dt, minv, idx, joint_params, work, stick_state, TAU,
                                   varying, moving)
                if failed >= 0:
                    raise TdcacError(f"friction LCP did not converge in run {failed}")
        return work[WORK_SUM_FRICTION], work[WORK_SUM_V]


def stack_controllers(controllers: Sequence[Controller]) -> Controller:
    """One controller whose gains (``gain_names``) are the runs' stacked to (B, n).

    All must be the same decentralised class (TDE family, PID)."""
    first = controllers[0]
    if not first.decentralised or any(type(c) is not type(first) for c in controllers):
        raise ConfigError("batch controllers", sorted({type(c).__name__ for c in controllers}),
                          "one decentralised controller type (TDE family or PID) per batch")
    out = copy.copy(first)
    for gain in first.gain_names:
        setattr(out, gain, np.stack([getattr(c, gain) for c in controllers]))
    return out


def simulate_batch(robot: Robot, controllers: Sequence[Controller], trajectory: Trajectory,
                   duration: float, *, options: SimOptions | None = None,
                   encoder: Encoder | None = None, settle: float = 0.0,
                   threads: int = 1) -> list[dict[str, Any]]:
    """Run every controller on its own copy of the plant for ``duration`` s; return per-run
    rows as :func:`tdcac_arm.result.summary_row` (max and RMS |e| per joint after
    ``settle`` s, rad or m; divergence)."""
    opts = options or SimOptions()
    B, n = len(controllers), robot.n
    L, sub = opts.period, opts.substeps
    steps = int(round(duration / L))
    if steps < 1:
        raise ConfigError("duration / L", (duration, L), "must give at least one sample")
    ctl = stack_controllers(controllers)
    plant = BatchPlant(robot, L / sub, B, friction=opts.friction, threads=threads)
    plant.reset(trajectory.sample(0.0)[0])
    loop = SampledLoop(robot, ctl, trajectory, steps, opts, encoder or robot.encoder, plant.Q,
                       [np.random.default_rng(opts.seed) for _ in range(B)])
    gain = robot.actuator.gain
    active = np.ones(B, bool)
    div: list[DivergenceError | None] = [None] * B
    emax_all, esq_all = np.zeros((B, n)), np.zeros((B, n))
    emax, esq = np.zeros((B, n)), np.zeros((B, n))
    count = np.zeros(B)
    for k in range(steps):
        t, _, _, u, u_app, e = loop.sample(k, plant.Q)
        ae = np.abs(e)
        # a diverged run is frozen: zero command, its errors no longer counted
        for b in np.flatnonzero(active & ~loop.within_bounds(ae, u)):
            j, reason = divergence_reason(e[b], u[b], opts.error_bound)
            div[b] = DivergenceError(t, robot.joint_names[j], reason)
            active[b] = False
        u_app = np.where(active[:, None], u_app, 0.0)
        ae = np.where(active[:, None], ae, 0.0)
        np.maximum(emax_all, ae, out=emax_all)
        esq_all += ae * ae
        if t >= settle:
            np.maximum(emax, ae, out=emax)
            esq += ae * ae
            count += active
        plant.hold(gain * u_app, sub)
        loop.u_prev = u_app
    if not count.any():  # as Result.metrics: no sample after settle -> all samples
        emax, esq, count = emax_all, esq_all, np.full(B, float(steps))
    rms = np.sqrt(esq / np.maximum(count, 1)[:, None])
    return [summary_row(emax[b].tolist(), rms[b].tolist(), div[b]) for b in range(B)]
