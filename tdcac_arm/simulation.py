"""The sampled-data loop: measure -> estimate -> control -> hold (ZOH) -> plant substeps.

Every controller period L, at t_k = k L:

1. the encoder reads the true position (quantisation, noise, ``delay`` samples);
2. backward differences give qdot_k and qddot_{k-1} (tdcac_arm.sensors);
3. the controller computes u_k from that observation and the reference at t_k;
4. the actuator saturates it; the applied u_k is held over [t_k, t_k + L) while the
   plant takes ``substeps`` steps of dt = L / substeps, and it is what the TDE
   controllers see as u_{k-1} at the next sample.

Logged per sample (arrays of shape (N, n)): the true state at t_k, the reference,
the requested and the applied command, the joint torque applied by the drive
(gain u - back-EMF, averaged over the period; with drive-train elements, the motor
current's torque plus cogging, tdcac_arm.drive), the friction torque and the hard-stop
torque (both averaged), and the controller's internal signals (H_hat, eps_hat).

:func:`simulate` checks its input once, before the loop (the loop itself only adds what is
free): argument types and joint counts, a whole number of periods, a reference below the
Nyquist frequency and inside the joint limits, q0, and the disturbance's first value. The
plant stops the joints at their limits (``SimOptions.joint_limits``); with the stops off, a
run whose logged position leaves the limits has diverged there.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ._params import positive_float, positive_int
from .controllers.base import Controller, Observation
from .errors import ConfigError, DivergenceError
from .checks import (check_inside_limits, check_reference_block, left_limits, limits_reason,
                     whole_periods)
from .drive import DrivenPlant
from .plant import Plant, joint_array
from .result import Result
from .robot import Robot
from .sensors import DifferenceEstimator, Encoder
from .references.checks import check_reference
from .trajectory import Trajectory, check_within_limits

__all__ = ["simulate", "check_run_reference", "SimOptions", "SampledLoop", "options_with",
           "divergence_reason", "limits_reason"]


@dataclass(frozen=True)
class SimOptions:
    """Loop settings.

    Attributes:
        period: controller period L, s.
        substeps: plant steps per period (dt = L / substeps).
        seed: seed of the sensor noise generator.
        error_bound: |e| beyond this (rad or m) on any joint counts as divergence.
        friction: False runs the plant without friction.
        joint_limits: True (default) makes the joint limits hard stops of the plant
            (inelastic, exact; tdcac_arm.plant); False lets the joints pass them, and a run
            whose logged position leaves them has diverged there.
        log_every: keep every k-th sample in the result (1 = all; memory for long runs).
        velocity_cutoff, acceleration_cutoff: optional first-order low-pass (rad/s) on the
            estimated qdot and qddot (None: raw backward differences).
    """

    period: float = 1e-3
    substeps: int = 10
    seed: int = 0
    error_bound: float = 1.0
    friction: bool = True
    joint_limits: bool = True
    log_every: int = 1
    velocity_cutoff: float | None = None
    acceleration_cutoff: float | None = None

    def __post_init__(self) -> None:
        positive_float("L (period)", self.period)
        if positive_int("substeps", self.substeps) > 100_000:
            raise ConfigError("substeps", self.substeps, "must be <= 100000")
        positive_int("log_every", self.log_every)
        positive_float("error_bound", self.error_bound)
        for name in ("friction", "joint_limits"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(name, getattr(self, name), "True or False")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ConfigError("seed", self.seed, "an integer >= 0")
        for name in ("velocity_cutoff", "acceleration_cutoff"):
            if getattr(self, name) is not None:
                positive_float(name, getattr(self, name))


def options_with(options: SimOptions | None, overrides: dict[str, Any]) -> SimOptions:
    """``options`` (default SimOptions()) with some fields replaced; ConfigError for an
    unknown field."""
    if options is not None and not isinstance(options, SimOptions):
        raise ConfigError("options", type(options).__name__,
                          "a SimOptions (or keyword arguments such as period=...)")
    opts = options or SimOptions()
    unknown = sorted(set(overrides) - set(opts.__dict__))
    if unknown:
        raise ConfigError("simulate option", unknown[0],
                          f"unknown; allowed: {', '.join(sorted(opts.__dict__))}")
    return SimOptions(**{**opts.__dict__, **overrides}) if overrides else opts


def divergence_reason(e: np.ndarray, u: np.ndarray, bound: float) -> tuple[int, str]:
    """(joint index, reason) for one run whose error left ``bound`` or whose command (or the
    torque it gives) is not finite."""
    joint = int(np.argmax(~np.isfinite(e) | (np.abs(e) > bound) | ~np.isfinite(u)))
    if not np.isfinite(u).all() or not np.isfinite(e).all():
        return joint, "non-finite command or state"
    return joint, f"|error| {abs(e[joint]):.3g} > bound {bound:g}"


_REF_BLOCK = 4096  # reference samples computed per vectorised call


class SampledLoop:
    """Steps 1-4 of the module docstring for one sample: the one loop body of
    :func:`simulate` and of the batch executor (tdcac_arm.batch).

    Arrays are (n,) for one run or (B, n) for B runs stepped together (then ``rng`` is a
    sequence of B generators and the controller holds (B, n) gains). The caller owns the
    plant: it passes the true position at each sample, holds ``u_app`` over the period and
    stores it in :attr:`u_prev` (a batch zeroes the rows of runs it froze).
    """

    def __init__(self, robot: Robot, controller: Controller, trajectory: Trajectory, steps: int,
                 opts: SimOptions, encoder: Encoder, q_start: np.ndarray, rng: Any) -> None:
        self.controller, self.trajectory, self.encoder, self.rng = controller, trajectory, encoder, rng
        self.period, self.steps, self.error_bound = opts.period, steps, opts.error_bound
        self.actuator = robot.actuator
        self._limited = bool(np.isfinite(self.actuator.limit).any())
        if encoder.delay >= steps:
            raise ConfigError("sensor.delay", encoder.delay, f"must be below the {steps} samples "
                              "of the run (the controller would never see the robot move)")
        first = encoder.read(q_start, rng)
        self._pending: deque[np.ndarray] = deque([first] * encoder.delay)  # delay line
        self.estimator = DifferenceEstimator(opts.period, first, opts.velocity_cutoff,
                                             opts.acceleration_cutoff)
        controller.reset(opts.period)
        self.u_prev = np.zeros_like(first)  # applied command of the previous period
        self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] = trajectory.sample(
            (np.arange(0, min(_REF_BLOCK, steps)) * opts.period)[:, None])
        check_reference_block(self._ref, min(_REF_BLOCK, steps), robot, 0, opts.period)

    def sample(self, k: int, q_true: np.ndarray, q_sensed: np.ndarray | None = None
               ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample k at t = k L from the true position: ``(t, q_d, qdot_d, u, u_app, e)`` with
        u the requested and u_app the saturated command (command units) and e = q_d - q.
        ``q_sensed``: what the encoders see when it is not q (an encoder on a geared
        joint's motor reads q_m / N); the error stays the link's."""
        L = self.period
        r = k % _REF_BLOCK
        if r == 0 and k:
            self._ref = self.trajectory.sample(
                (np.arange(k, min(k + _REF_BLOCK, self.steps)) * L)[:, None])
        y = self.encoder.read(q_true if q_sensed is None else q_sensed, self.rng)
        if self.encoder.delay:
            self._pending.append(y)
            y = self._pending.popleft()
        qdot_est, qddot_prev = self.estimator.update(y)
        q_d, qdot_d, qddot_d = self._ref[0][r], self._ref[1][r], self._ref[2][r]
        t = k * L
        u = self.controller.update(Observation(t, y, qdot_est, qddot_prev, q_d, qdot_d, qddot_d,
                                               self.u_prev))
        u_app = self.actuator.saturate(u) if self._limited else u
        return t, q_d, qdot_d, u, u_app, q_d - q_true

    def within_bounds(self, abs_e: np.ndarray, u: np.ndarray) -> Any:
        """Per run: every |e| within the error bound and every command ``u`` (or the torque
        it gives) finite (a bool for one run, a (B,) array for a batch)."""
        return (abs_e.max(axis=-1) <= self.error_bound) & np.isfinite(u).all(axis=-1)


def simulate(robot: Robot, controller: Controller, trajectory: Trajectory, duration: float, *,
             options: SimOptions | None = None, encoder: Encoder | None = None,
             q0: np.ndarray | None = None, on_divergence: str = "raise",
             progress: Callable[[float], None] | None = None,
             disturbance: Callable[[float], np.ndarray] | None = None, **kw: Any) -> Result:
    """Run the closed loop for ``duration`` seconds.

    Args:
        robot: the true plant (model, friction, actuator).
        controller: sees only measurements and the reference.
        trajectory: reference (must have ``robot.n`` joints).
        duration: simulated time, s.
        options: loop settings; keyword arguments (period=..., substeps=..., seed=...)
            override fields of it.
        encoder: sensor model (default: the robot's).
        q0: initial position (default: the reference at t = 0), at rest.
        on_divergence: "raise" a DivergenceError, or "return" a truncated Result
            whose ``diverged`` field holds the error.
        progress: called with the fraction done, about 100 times.
        disturbance: external joint torque w(t) (N*m or N, eq. 1), evaluated at each
            sample and held over the period like the command.
    """
    opts = options_with(options, kw)
    if on_divergence not in ("raise", "return"):
        raise ConfigError("on_divergence", on_divergence, "allowed: raise, return")
    steps = _check_run(robot, controller, trajectory, duration, opts, encoder, progress)
    n, L, sub = robot.n, opts.period, opts.substeps
    duration = float(duration)  # checked by _check_run
    enc = encoder or robot.encoder
    keep_bytes = 10 * 8 * n * ((steps + opts.log_every - 1) // opts.log_every)
    if keep_bytes > 16 * 2**30:
        raise ConfigError("log_every", opts.log_every, f"the log would take {keep_bytes / 2**30:.0f} "
                          "GiB; raise log_every (decimated logging) for such a long run")
    driven = robot.actuator.driven  # electrics or cogging: stepped by tdcac_arm.drive
    plant: Any = (DrivenPlant(robot, L / sub, friction=opts.friction,
                              joint_limits=opts.joint_limits) if driven else
                  Plant(robot, L / sub, friction=opts.friction, joint_limits=opts.joint_limits))
    if q0 is None:
        q_start = joint_array("trajectory q_d(0)", trajectory.sample(0.0)[0], (n,), "rad or m")
    else:
        q_start = joint_array("q0", q0, (n,), "rad or m")
        check_inside_limits("q0", q_start, robot)
    loop = plant.loop if driven else None  # a DrivenPlant's current loop
    if loop is not None and loop.period > L * (1 + 1e-9):
        raise ConfigError("actuator.current_loop_period", loop.period,
                          f"at most the controller period {L:g} s (an inner loop is faster)")
    plant.reset(q=q_start)
    act = robot.actuator
    state = plant.state
    stop_sum = plant.held_stop_torque  # a view, refilled by each hold (not for a DrivenPlant)
    w: Any = _first_disturbance(disturbance, n)
    loop = SampledLoop(robot, controller, trajectory, steps, opts, enc, state.q,
                       np.random.default_rng(opts.seed))

    keep = (steps + opts.log_every - 1) // opts.log_every
    log = {k: np.empty((keep, n)) for k in (
        "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
        "friction_torque")}
    log["stop_torque"] = np.zeros((keep, n))  # written only after a hold at a stop
    sig = {k: np.empty((keep, n)) for k in controller.signal_names}
    t_log = np.empty(keep)
    diverged: DivergenceError | None = None
    last_good = state.q.copy()
    tick = max(1, steps // 100)
    j = 0
    k = 0
    err_max, err_sq = np.zeros(n), np.zeros(n)  # over every sample, whatever log_every
    on_motor = driven and act.gears is not None and bool(act.gears.encoder_on_motor.any())
    for k in range(steps):
        q_true = state.q
        t, q_d, qdot_d, u, u_app, e = loop.sample(k, q_true,
                                                  plant.sensed_position if on_motor else None)
        tau = act.gain * u_app
        if disturbance is not None:
            if k:  # w(0) was checked before the loop; the shape check costs ~0.1 us
                w = _disturbance_at(disturbance, t, n)
            tau = tau + w
        ae = np.abs(e)
        # tau, not u: finite exactly when the command and the disturbance are (no extra cost)
        if not loop.within_bounds(ae, tau):
            if np.isfinite(u).all() and disturbance is not None and not np.isfinite(w).all():
                raise ConfigError("disturbance", w.tolist(), f"finite values at every sample "
                                  f"(here t = {t:g} s), N*m or N")
            joint, reason = divergence_reason(e, tau, opts.error_bound)
            diverged = DivergenceError(t, robot.joint_names[joint], reason, last_good)
            break
        last_good = q_true.copy()
        np.maximum(err_max, ae, out=err_max)
        err_sq += ae * ae
        log_now = k % opts.log_every == 0
        if log_now:
            t_log[j] = t
            log["q"][j] = q_true
            log["qdot"][j] = state.v
            log["q_ref"][j] = q_d
            log["qdot_ref"][j] = qdot_d
            log["command"][j] = u
            log["applied_command"][j] = u_app
            for name in controller.signal_names:
                sig[name][j] = controller.signals[name]
        if driven:
            fsum, vsum = plant.hold(u_app, sub, w)
            stop_sum = plant.held_stop_torque
        else:
            fsum, vsum = plant._hold(tau, sub)  # checked once above: no per-sample cost
        if log_now:
            log["friction_torque"][j] = fsum / sub
            if plant.held_at_stop:
                log["stop_torque"][j] = stop_sum / sub
            log["applied_torque"][j] = (plant.applied_torque if driven else
                                        act.torque_of(u_app, vsum / sub))
            j += 1
        loop.u_prev = u_app
        if progress is not None and k % tick == 0:
            progress(k / steps)
    samples = k + (diverged is None)
    # with the stops on, the true state cannot leave the limits: nothing to check
    left = None if opts.joint_limits else left_limits(t_log[:j], log["q"][:j], robot, q_start)
    if left is not None:  # earlier than any divergence the loop found: the run ends there
        j, diverged = left
        e_kept = np.abs(log["q_ref"][:j] - log["q"][:j])
        err_max, err_sq, samples = e_kept.max(axis=0, initial=0.0), (e_kept**2).sum(axis=0), j
    if diverged is not None and on_divergence == "raise":
        raise diverged
    if progress is not None:
        progress(1.0)
    meta = {
        "robot": robot.describe(), "controller": {"name": controller.name, **controller.params()},
        "trajectory": trajectory.to_dict(), "duration": duration,
        "options": dict(opts.__dict__),
        "encoder": enc.to_dict(), "command_unit": act.unit,
        "all_samples": {"samples": samples, "max_abs_error": err_max.tolist(),
                        "rms_error": np.sqrt(err_sq / max(1, samples)).tolist()},
    }
    return Result(t=t_log[:j], **{k2: v[:j] for k2, v in log.items()},
                  signals={k2: v[:j] for k2, v in sig.items()}, joint_names=robot.joint_names,
                  metadata=meta, diverged=diverged)


def _check_run(robot: Robot, controller: Controller, trajectory: Trajectory, duration: Any,
               opts: SimOptions, encoder: Encoder | None, progress: Any) -> int:
    """Everything :func:`simulate` checks once before its loop; returns the number of samples.

    The arguments' types and joint counts, ``duration`` (a whole number >= 1 of controller
    periods, at most 1e10), and the reference: below the Nyquist frequency 1/(2 L), its
    samples finite and of shape (n,), and inside the joint limits -- from its ``bounds()``
    when it has one, otherwise by sampling it at every controller time, in blocks.
    """
    for what, obj, typ, example in (("robot", robot, Robot, "Robot.load(name)"),
                                    ("controller", controller, Controller, "TDC(n, mbar=...)"),
                                    ("encoder", encoder, (Encoder, type(None)), "Encoder.create(n)")):
        if not isinstance(obj, typ):
            raise ConfigError(what, type(obj).__name__, f"expected a {example}")
    if encoder is not None and encoder.resolution.shape != (robot.n,):
        raise ConfigError("encoder joints", encoder.resolution.shape[0],
                          f"robot {robot.name} has {robot.n} joints")
    if progress is not None and not callable(progress):
        raise ConfigError("progress", type(progress).__name__, "a function of the fraction done")
    n = robot.n
    if controller.n != n:
        raise ConfigError("controller joints", controller.n, f"robot {robot.name} has {n} joints")
    L = opts.period
    steps = whole_periods(duration, L)
    check_run_reference(robot, trajectory, steps, L)
    return steps


def check_run_reference(robot: Robot, trajectory: Trajectory, steps: int, L: float) -> None:
    """The reference of a run of ``steps`` controller periods ``L`` (s), checked before it
    (by :func:`simulate` and :func:`tdcac_arm.batch.simulate_batch` alike): the Trajectory
    contract, joint count, Nyquist and time range
    (:func:`tdcac_arm.references.checks.check_reference`), its samples finite and of shape
    (n,), and inside the joint limits -- from its ``bounds()`` when it has one, otherwise by
    sampling it at every controller time, in blocks."""
    check_reference(trajectory, robot.n, steps * L, L)
    if hasattr(trajectory, "bounds"):
        check_reference_block(trajectory.sample(np.zeros((1, 1))), 1, robot, 0, L)
        check_within_limits(trajectory, robot.lower, robot.upper, robot.joint_names)
        return
    for k in range(0, steps, _REF_BLOCK):  # the loop's own sample times and blocks
        count = min(_REF_BLOCK, steps - k)
        block = trajectory.sample((np.arange(k, k + count) * L)[:, None])
        check_reference_block(block, count, robot, k, L)
        outside = ((block[0] < robot.lower) | (block[0] > robot.upper)).any(axis=1)
        if outside.any():
            r = int(np.argmax(outside))
            check_inside_limits(f"trajectory at t = {(k + r) * L:g} s", block[0][r], robot)












def _first_disturbance(disturbance: Any, n: int) -> np.ndarray | None:
    """w(0) of a disturbance, checked (shape (n,), finite numbers), or None without one."""
    if disturbance is None:
        return None
    if not callable(disturbance):
        raise ConfigError("disturbance", type(disturbance).__name__,
                          "a function of t (s) returning n joint torques, N*m or N")
    return joint_array("disturbance", disturbance(0.0), (n,), "N*m or N")


def _disturbance_at(disturbance: Callable[[float], Any], t: float, n: int) -> np.ndarray:
    """w(t) as a float array, with the one check that is free per sample: its shape."""
    raw = disturbance(t)
    try:
        w = np.asarray(raw, float)
    except (TypeError, ValueError):
        w = None
    if w is None or w.shape != (n,):  # joint_array raises the typed error
        return joint_array(f"disturbance (at t = {t:g} s)", raw, (n,), "N*m or N")
    return w
