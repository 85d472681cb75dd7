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
from ._params import positive_int
from .controllers.base import Controller
from .errors import ConfigError, DivergenceError, TdcacError
from .plant import MAX_HOLD_STEPS, Plant, hold_steps, joint_array
from .result import summary_row
from .robot import Robot
from .sensors import Encoder
from .simulation import SampledLoop, SimOptions, divergence_reason, limits_reason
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
        self.base, self.dt, self.n = base, base.dt, base.n
        self.batch = positive_int("batch", batch, min_value=1)
        if self.batch > 100_000:  # ~100 floats of state per joint and run
            raise ConfigError("batch", batch, "at most 100000 runs per batch")
        self.threads = min(positive_int("threads", threads), self.batch)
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
        """All runs at rest at ``q`` (n values, rad or m; ShapeError / ConfigError otherwise)."""
        self.Q[:] = joint_array("q", q, (self.n,), "rad or m")[None, :]
        self.V[:] = 0.0
        self.stick_state[:] = 0
        self.work[WORK_FRICTION:] = 0.0  # the friction row and its sums

    def hold(self, TAU: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` (>= 0) steps of every run under held torques TAU (B, n; N*m or N); returns
        the per-run sums of friction torque (N*m or N) and end velocity (rad/s or m/s), (B, n)
        views valid until the next call.

        TAU and ``steps`` are checked first (ShapeError, ConfigError), in about 2 us against
        the milliseconds of a batch step; the state is not (a frozen diverged run may hold
        any value)."""
        if not (isinstance(TAU, np.ndarray) and TAU.dtype == np.float64
                and TAU.shape == self.Q.shape and TAU.flags.c_contiguous
                and np.isfinite(TAU).all()):
            TAU = joint_array("TAU", TAU, self.Q.shape, "N*m or N")
        if steps.__class__ is not int or not 0 <= steps <= MAX_HOLD_STEPS:
            steps = hold_steps(steps)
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
    count, count_all = np.zeros(B), np.zeros(B)
    for k in range(steps):
        t, _, _, u, u_app, e = loop.sample(k, plant.Q)
        ae = np.abs(e)
        # the checks of simulate, in its order: the torque (finite exactly when the applied
        # command is) and the error bound, then the joint limits (simulate checks those on
        # its log, so the sample that left them is not counted either). A diverged run is
        # frozen: zero command, its errors no longer counted.
        tau = gain * u_app
        for b in np.flatnonzero(active & ~loop.within_bounds(ae, tau)):
            j, reason = divergence_reason(e[b], tau[b], opts.error_bound)
            div[b] = DivergenceError(t, robot.joint_names[j], reason)
            active[b] = False
        outside = active & ((plant.Q < robot.lower) | (plant.Q > robot.upper)).any(axis=1)
        for b in np.flatnonzero(outside):
            j, reason = limits_reason(plant.Q[b], robot)
            div[b] = DivergenceError(t, robot.joint_names[j], reason)
            active[b] = False
        u_app = np.where(active[:, None], u_app, 0.0)
        ae = np.where(active[:, None], ae, 0.0)
        np.maximum(emax_all, ae, out=emax_all)
        esq_all += ae * ae
        count_all += active
        if t >= settle:
            np.maximum(emax, ae, out=emax)
            esq += ae * ae
            count += active
        plant.hold(gain * u_app, sub)
        loop.u_prev = u_app
    rows = []
    for i, d in enumerate(div):
        if count_all[i] == 0:  # diverged at t = 0: no sample to measure (as Result.metrics)
            t0 = d.t if d is not None else 0.0
            rows.append(summary_row([None] * n, [None] * n, d, (
                f"no sample: the run diverged at t = {t0:g} s, before its first sample")))
            continue
        # as Result.metrics: no sample of this run after settle -> all its samples
        mx, sq, c = (emax[i], esq[i], count[i]) if count[i] else (emax_all[i], esq_all[i],
                                                                   count_all[i])
        rows.append(summary_row(mx.tolist(), np.sqrt(sq / c).tolist(), d))
    return rows
