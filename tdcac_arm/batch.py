"""Batched closed loops: B runs of one robot, scenario and controller type stepped together.

Used by the sweep's ``batch`` executor. The plant steps every run per call
(``pin.abaInParallel`` over a ``pin.ModelPool``, then the plant's own kernels on each
run, looped by the compiled ``batch_*`` functions here; hard stops and continuous joints
as in the single plant); the controllers are the ordinary ones with their per-joint gains stacked to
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

from ._jit import _compiled
from ._kernels import (LCP_MAX_ROUNDS, STOPPED, WORK_STOP_KIND, WORK_SUM_FRICTION,
                       WORK_SUM_STOP, WORK_SUM_V, WORK_TAU_TRY, joint_configuration, step_begin,
                       step_end_fast, step_end_lcp, step_free)
from ._params import positive_int
from .controllers.base import Controller
from .errors import ConfigError, DivergenceError, TdcacError
from .plant import MAX_HOLD_STEPS, Plant, hold_steps, joint_array
from .result import summary_row
from .robot import Robot
from .sensors import Encoder
from .simulation import (SampledLoop, SimOptions, check_run_reference, divergence_reason,
                         limits_reason)
from .trajectory import Trajectory

__all__ = ["BatchPlant", "stack_controllers", "simulate_batch"]


class BatchPlant:
    """``batch`` copies of :class:`Plant` (same robot, dt in s, friction and joint limits),
    rows = runs.

    State: ``Q`` (B, n) positions (rad or m), ``V`` (B, n) velocities, ``A`` (B, n) the last
    ABA accelerations; ``work`` (N_WORK_ROWS, B, n) (rows: see :mod:`tdcac_arm._kernels`) and
    ``stick_state`` (B, n) as in :class:`Plant`.

    ``pin.abaInParallel`` takes (n, B) column-major arrays: the (B, n) row-major state's
    transposes are exactly that, so nothing is copied and its output lands in place (with
    continuous joints the positions are first made Pinocchio configurations, (B, nq))."""

    def __init__(self, robot: Robot, dt: float, batch: int, *, friction: bool = True,
                 threads: int = 1, joint_limits: bool = True) -> None:
        # one source of the model and parameters
        base = Plant(robot, dt, friction=friction, joint_limits=joint_limits)
        if base.lugre is not None:  # the batch kernels hold the exact dry friction only
            raise ConfigError("robot.friction.model", "lugre", "the exact friction (model = "
                              "\"exact\") in a batch; run LuGre robots one at a time "
                              "(simulate, or sweep --executor process)")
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
        self.Q = np.repeat(base.state.q[None, :], B, axis=0)
        self.V = np.zeros((B, n))
        self.A = np.zeros((B, n))
        self._config = np.repeat(base._config[None, :], B, axis=0)  # (B, nq), continuous joints
        self._moving = np.zeros(B, np.int64)
        self._need = np.zeros(B, np.bool_)

    def reset(self, q: np.ndarray) -> None:
        """All runs at rest at ``q`` (n values, rad or m; ShapeError / ConfigError otherwise)."""
        self.Q[:] = joint_array("q", q, (self.n,), "rad or m")[None, :]
        self.V[:] = 0.0
        self.stick_state[:] = 0
        self.work[WORK_STOP_KIND:] = 0.0  # the stop scratch, friction and stop rows, sums

    def hold(self, TAU: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` (>= 0) steps of every run under held torques TAU (B, n; N*m or N); returns
        the per-run sums of friction torque (N*m or N) and end velocity (rad/s or m/s), (B, n)
        views valid until the next call (the stop torque's: :attr:`held_stop_torque`).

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
        continuous, config = base._continuous, self._config
        config_index, cos_sin = base._config_index, base._config_cos_sin
        work[WORK_SUM_FRICTION:] = 0.0  # the sums
        batch_begin(TAU, V, joint_params, work, varying, moving)
        # continuous joints: Pinocchio gets the (B, nq) configurations, refilled each step
        qT, vT, tT, aT = (config if continuous else Q).T, V.T, work[WORK_TAU_TRY].T, A.T
        for _ in range(steps):
            if continuous:
                batch_configuration(Q, config, config_index, cos_sin)
            pin.abaInParallel(threads, pool, qT, vT, tT, aT)
            if batch_end(Q, V, A, dt, joint_params, work, stick_state, TAU, varying, dry, moving,
                         need):
                idx = np.flatnonzero(need)
                minv = np.stack([pin.computeMinverse(model, data, (config if continuous else Q)[b])
                                 for b in idx])
                failed = batch_lcp(Q, V, A, dt, minv, idx, joint_params, work, stick_state, TAU,
                                   varying, moving)
                if failed >= 0:
                    raise TdcacError(f"friction LCP did not converge in run {failed}")
        return work[WORK_SUM_FRICTION], work[WORK_SUM_V]

    @property
    def held_stop_torque(self) -> np.ndarray:
        """Per-run sums (B, n) over the last hold of the hard-stop torque (N*m or N; see
        :attr:`Plant.stop_torque`), a view valid until the next hold."""
        return self.work[WORK_SUM_STOP]


# Batched plant: B runs side by side. Capitals are (B, n) stacks, one row per run (Q, V, A,
# TAU; MINV is (k, n, n)); stick_state is (B, n) and work (N_WORK_ROWS, B, n), so that
# work[WORK_TAU_TRY] (the trial torques) is one (B, n) block for pin.abaInParallel. Each run
# goes through the same per-run kernels of tdcac_arm._kernels, on views.
@_compiled
def batch_begin(TAU: np.ndarray, V: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
                varying: bool, moving: np.ndarray) -> None:
    """step_begin for every run (row b); ``moving[b]`` gets its result (1 or 0)."""
    for b in range(V.shape[0]):
        moving[b] = 1 if step_begin(TAU[b], V[b], joint_params, work[:, b, :], varying) else 0


@_compiled
def batch_end(Q: np.ndarray, V: np.ndarray, A: np.ndarray, dt: float, joint_params: np.ndarray,
              work: np.ndarray, stick_state: np.ndarray, TAU: np.ndarray, varying: bool,
              dry: bool, moving: np.ndarray, need_lcp: np.ndarray) -> int:
    """step_free / step_end_fast for every run; marks the runs that need the LCP (friction,
    or a hard stop) and returns how many do (the caller solves those with step_end_lcp)."""
    count = 0
    for b in range(Q.shape[0]):
        need_lcp[b] = False
        r = -1
        if not dry:
            r = step_free(Q[b], V[b], A[b], dt, joint_params, work[:, b, :], TAU[b], varying)
        elif moving[b] == 1:
            r = step_end_fast(Q[b], V[b], A[b], dt, joint_params, work[:, b, :], stick_state[b],
                              TAU[b], varying)
        if r >= 0:
            moving[b] = r
        else:
            need_lcp[b] = True
            count += 1
    return count


@_compiled
def batch_lcp(Q: np.ndarray, V: np.ndarray, A: np.ndarray, dt: float, MINV: np.ndarray,
              idx: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
              stick_state: np.ndarray, TAU: np.ndarray, varying: bool, moving: np.ndarray) -> int:
    """step_end_lcp for the runs ``idx`` (MINV[k] is run idx[k]'s M^-1); returns the first
    run whose LCP failed, or -1."""
    for k in range(idx.shape[0]):
        b = idx[k]
        r = step_end_lcp(Q[b], V[b], A[b], dt, MINV[k], joint_params, work[:, b, :],
                         stick_state[b], LCP_MAX_ROUNDS, TAU[b], varying)
        if r < 0:
            return b
        moving[b] = r - STOPPED if r >= STOPPED else r
    return -1


@_compiled
def batch_configuration(Q: np.ndarray, CONFIG: np.ndarray, iq: np.ndarray,
                        continuous: np.ndarray) -> None:
    """joint_configuration for every run: Q (B, n) -> CONFIG (B, model.nq)."""
    for b in range(Q.shape[0]):
        joint_configuration(Q[b], CONFIG[b], iq, continuous)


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
    if robot.actuator.driven:
        raise ConfigError("executor", "batch", "the batch executor has no drive-train elements "
                          "(actuator inductance, current loop, dead time, cogging, gears); use "
                          "the process executor")
    B, n = len(controllers), robot.n
    L, sub = opts.period, opts.substeps
    steps = int(round(duration / L))
    if steps < 1:
        raise ConfigError("duration / L", (duration, L), "must give at least one sample")
    check_run_reference(robot, trajectory, steps, L)  # simulate's checks of the reference
    ctl = stack_controllers(controllers)
    plant = BatchPlant(robot, L / sub, B, friction=opts.friction, threads=threads,
                       joint_limits=opts.joint_limits)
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
        # command is) and the error bound, then, without hard stops, the joint limits
        # (simulate checks those on its log, so the sample that left them is not counted
        # either). A diverged run is frozen: zero command, its errors no longer counted.
        tau = gain * u_app
        for b in np.flatnonzero(active & ~loop.within_bounds(ae, tau)):
            j, reason = divergence_reason(e[b], tau[b], opts.error_bound)
            div[b] = DivergenceError(t, robot.joint_names[j], reason)
            active[b] = False
        if not opts.joint_limits:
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
