"""Time-stepping plant on Pinocchio with exact dry friction.

One step of length dt (semi-implicit, velocity level):

1. damping D = viscous friction + actuator back-EMF is applied implicitly by
   stepping with the inertia M + dt D (Pinocchio's armature plus dt D), which is
   exact for ``(M + dt D) v+ = M v + dt (tau - h - lambda)``;
2. free velocity ``v_f = v + dt ABA'(q, v, tau - D v)``;
3. dry friction impulse: find ``lambda`` in the box ``[lo, hi]`` (the friction
   bounds; see :func:`tdcac_arm._kernels.step_end_lcp` for how a joint that
   reaches or leaves rest inside the step gets its static or kinetic bound) with
   ``v+ = v_f - W lambda``, ``W = dt (M + dt D)^-1`` (the Delassus matrix), such
   that each joint either sticks (``v+_i = 0`` exactly, ``lo_i <= lambda_i <= hi_i``)
   or slides against its bound (maximal dissipation). This box LCP on an SPD
   matrix has a unique solution, found exactly by principal pivoting
   (closed form for one joint);
   hard stops (the joint limits) are unilateral constraints of the same LCP: a joint on
   its lower stop has ``v+ >= 0`` and one that would pass it within the step
   ``v+ >= (lower - q) / dt`` (it lands on it: an inelastic impact), each by making one
   side of its box infinite (and shifting its velocity); mirrored for the upper stop;
4. ``q+ = q + dt v+``: one coordinate per joint, the multi-turn angle of a continuous
   joint too (each Pinocchio call gets its (cos, sin) pair, Robot.configuration's map
   compiled as ``joint_configuration``; adding dt v+ to the angle is ``pin.integrate`` on
   that pair). Continuous joints have no stops.

Fast path: when every joint with friction is sliding, the guess "every joint
keeps sliding against its bound" is checked with a single ABA call and kept
if every velocity keeps its sign and no joint would pass a stop; it is then the unique
LCP solution. A step far from the stops is computed exactly as without them.

The plant knows nothing about controllers: it takes the drive torque
``gain * u`` (N*m or N) and returns the state.

Owns :class:`Plant` (one run: model copy, parameters, state, the per-step Python loop) and
:func:`solve_box_lcp`; the per-step arithmetic and the layout of the packed arrays it hands
to it (``joint_params``, ``work``, ``stick_state``) are in :mod:`tdcac_arm._kernels`.
The public entry points (reset, step, hold, run) check shapes, types and finiteness before
the compiled kernels see an array; the sampled loop calls the unchecked ``_hold``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ._params import positive_float, positive_int
from .errors import ConfigError, DivergenceError, TdcacError
from .friction import Friction, LuGre
from .checks import check_inside_limits, joint_array
from ._kernels import (LCP_MAX_ROUNDS, N_PARAM_ROWS, N_WORK_ROWS, PARAM_COULOMB, PARAM_COULOMB_NEG,
                       PARAM_DAMPING, PARAM_LOWER, PARAM_STATIC, PARAM_STRIBECK_EXP,
                       PARAM_STRIBECK_V, PARAM_UPPER, PARAM_VISCOUS, STOPPED, WORK_FRICTION,
                       WORK_HI, WORK_LO, WORK_STOP, WORK_STOP_KIND, WORK_SUM_FRICTION,
                       WORK_SUM_STOP, WORK_SUM_V, WORK_TAU_TRY, box_lcp, joint_configuration,
                       step_begin, step_end_fast, step_end_lcp, step_free)
from .robot import Robot

__all__ = ["Plant", "PlantState", "solve_box_lcp", "joint_array", "hold_steps", "MAX_HOLD_STEPS",
           "stop_positions"]


MAX_HOLD_STEPS = 10**9  # per call: hours of wall time (as a scenario's cap on a whole run)


def hold_steps(steps: Any) -> int:
    """``steps`` of a hold as an int, 0 to MAX_HOLD_STEPS; ConfigError otherwise."""
    steps = positive_int("steps", steps, min_value=0)
    if steps > MAX_HOLD_STEPS:
        raise ConfigError("steps", steps, f"at most {MAX_HOLD_STEPS:.0e} per call (hours of "
                          "wall time); hold in several calls")
    return steps


@dataclass
class PlantState:
    """Plant state: time t (s), joint positions q (rad or m), velocities v."""

    t: float
    q: np.ndarray
    v: np.ndarray


def solve_box_lcp(W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  state: np.ndarray, max_iter: int = LCP_MAX_ROUNDS
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the box LCP ``w = b - W lam``, ``lo <= lam <= hi`` with complementarity.

    Per index i exactly one of: ``state 0`` (stick) ``w_i = 0, lo_i <= lam_i <= hi_i``;
    ``state +1`` ``lam_i = hi_i, w_i >= 0``; ``state -1`` ``lam_i = lo_i, w_i <= 0``.
    Indices with ``lo_i == hi_i`` are fixed at that value. ``W`` must be SPD; only
    its upper triangle is read. ``state`` is the warm start.

    Returns:
        (lam, w, state) with ``w`` exactly 0 on sticking indices.
    """
    n = b.shape[0]
    stick_state = np.array(state, dtype=np.int8)  # a copy: the kernel updates it in place
    lam, w = np.empty(n), np.empty(n)
    its = box_lcp(np.ascontiguousarray(W, float), 1.0, np.asarray(b, float),
                  np.asarray(lo, float), np.asarray(hi, float), stick_state, lam, w, max_iter)
    if its < 0:
        raise TdcacError(f"friction LCP did not converge in {max_iter} pivots (W not SPD?)")
    return lam, w, stick_state


def stop_positions(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The hard stops per joint, (lower, upper) of shape (n,), rad or m: the joint limits
    (Robot.lower, Robot.upper), -inf / +inf where a joint has none (a non-finite limit, a
    continuous joint)."""
    lower, upper = robot.lower, robot.upper
    return np.where(np.isfinite(lower), lower, -np.inf), np.where(np.isfinite(upper), upper, np.inf)


class Plant:
    """Pinocchio plant with exact per-joint dry friction and hard stops at the joint limits.

    Args:
        robot: the robot (model, friction, actuator damping, joint limits).
        dt: step, s.
        friction: False runs friction-free (pure ABA, actuator damping kept).
        lugre: optional LuGre model used *instead of* the exact dry friction
            (the smooth alternative; explicit bristle torque, implicit sigma2). Default: the
            robot's own when its friction is a :class:`LuGre` (``model = "lugre"``).
        joint_limits: True enforces the position limits as hard stops (see
            :func:`stop_positions`); False lets the joints pass them.
    """

    def __init__(self, robot: Robot, dt: float, *, friction: bool = True,
                 lugre: LuGre | None = None, joint_limits: bool = True) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a Robot, e.g. Robot.load(name)")
        for name, flag in (("friction", friction), ("joint_limits", joint_limits)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ConfigError(name, flag, "True or False")
        if lugre is not None and not isinstance(lugre, LuGre):
            raise ConfigError("lugre", type(lugre).__name__, "a LuGre model or None")
        self.robot = robot
        self.dt = positive_float("dt", dt)
        n = robot.n
        self.n = n
        if lugre is None and friction and isinstance(robot.friction, LuGre):
            lugre = replace(robot.friction, z=np.zeros(n))  # the robot's LuGre, own bristles
        fr = robot.friction if friction and lugre is None and isinstance(robot.friction, Friction) \
            else Friction.none(n)
        if lugre is not None and lugre.z.shape != (n,):
            raise ConfigError("lugre", lugre.z.shape, f"parameters for {n} joints are needed")
        self.friction = fr
        self.lugre = lugre
        self._viscous = fr.viscous + (lugre.sigma2 if lugre is not None else 0.0)
        self._damping = self._viscous + robot.actuator.damping
        model = robot.model.copy()
        if self._damping.any():  # implicit damping: step with the inertia M + dt D
            model.armature = model.armature + self.dt * self._damping
        self.model = model
        # continuous joints: Pinocchio is given (cos, sin) of the angle (Robot.configuration,
        # compiled: joint_configuration), in a buffer refilled before each ABA call
        self._continuous = model.nq != model.nv
        self._config = np.array(robot.configuration(robot.home), float)
        self._config_index = np.empty(n, np.int64)
        self._config_cos_sin = np.zeros(n, np.bool_)
        for j in range(1, model.njoints):
            self._config_index[model.idx_vs[j]] = model.idx_qs[j]
            self._config_cos_sin[model.idx_vs[j]] = model.nqs[j] == 2
        self.data = model.createData()
        self._dry = fr.has_dry
        self._varying_bounds = fr.has_stribeck
        # the kernels' packed arrays; rows and units are documented in tdcac_arm._kernels
        self._joint_params = params = np.empty((N_PARAM_ROWS, n))
        params[PARAM_DAMPING] = self._damping
        params[PARAM_VISCOUS] = self._viscous
        params[PARAM_COULOMB] = fr.coulomb
        params[PARAM_COULOMB_NEG] = fr.coulomb_negative
        params[PARAM_STATIC] = fr.static
        params[PARAM_STRIBECK_V] = fr.stribeck_velocity
        params[PARAM_STRIBECK_EXP] = fr.stribeck_exponent
        self.joint_limits = bool(joint_limits)
        if joint_limits:
            params[PARAM_LOWER], params[PARAM_UPPER] = stop_positions(robot)
        else:
            params[PARAM_LOWER], params[PARAM_UPPER] = -np.inf, np.inf
        self._work = np.zeros((N_WORK_ROWS, n))
        # bounds that do not depend on v are set once here; step_begin refreshes the others
        self._work[WORK_LO], self._work[WORK_HI] = fr.bounds(np.ones(n))
        self._tau_try = self._work[WORK_TAU_TRY]  # a view: what the next ABA call gets
        self._stick_state = np.zeros(n, np.int8)  # active set of the last LCP (warm start)
        self.state = PlantState(0.0, robot.home.copy(), np.zeros(n))
        self.fast_steps = 0
        self.lcp_steps = 0
        self.stop_steps = 0  # steps with a hard stop in play
        self.held_at_stop = False  # whether the last hold had one (else its stop torque is 0)

    @property
    def friction_torque(self) -> np.ndarray:
        """Friction torque applied over the last step (dry impulse / dt plus viscous, N*m or
        N, positive when opposing positive motion). A view: copy it to keep it."""
        return self._work[WORK_FRICTION]

    @property
    def stop_torque(self) -> np.ndarray:
        """Hard-stop torque applied over the last step (stop impulse / dt, N*m or N), with the
        friction torque's sign convention (it enters ``M a = tau - h - friction - stop``): a
        lower stop's is <= 0, an upper stop's >= 0. A view: copy it to keep it."""
        return self._work[WORK_STOP]

    @property
    def held_stop_torque(self) -> np.ndarray:
        """Sum over the steps of the last hold of :attr:`stop_torque` (N*m or N), as
        :meth:`hold` returns the friction's. A view valid until the next hold."""
        return self._work[WORK_SUM_STOP]

    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None, t: float = 0.0) -> None:
        """Set the state: q (rad or m, default robot home), v (rad/s or m/s, default rest),
        t (s); ShapeError or ConfigError for a wrong shape, a non-finite value or a q outside
        the joint limits."""
        n = self.n
        if q is None:
            q = self.robot.home.copy()
        else:  # as simulate's q0: a state beyond a stop is not physical
            q = joint_array("q", q, (n,), "rad or m").copy()
            check_inside_limits("q", q, self.robot)
        v = np.zeros(n) if v is None else joint_array("v", v, (n,), "rad/s or m/s").copy()
        t = positive_float("t", t, strict=False)
        self.state = PlantState(t, q, v)
        self._work[WORK_STOP_KIND:] = 0.0  # the stop scratch, friction and stop rows, sums
        self._stick_state[:] = np.sign(v)
        if self.lugre is not None:
            self.lugre.reset()

    def step(self, tau: np.ndarray) -> PlantState:
        """Advance one dt under drive torque ``tau`` (n values, N*m or N, before back-EMF).

        The state arrays are updated in place (copy them to keep a snapshot).
        """
        self.hold(tau, 1)
        return self.state

    def hold(self, tau: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Take ``steps`` (>= 0) steps under a held torque ``tau`` (n values, N*m or N); return
        the sums over those steps of the friction torque (N*m or N) and of the end-of-step
        velocity (rad/s or m/s), as views valid until the next call (the stop torque's sum
        is :attr:`held_stop_torque`).

        ``tau``, ``steps`` and the state are checked first (ShapeError, ConfigError: the
        compiled kernels would read out of bounds, or take NaN for rest and freeze q), and a
        state that is not finite afterwards is a DivergenceError.
        """
        tau = joint_array("tau", tau, (self.n,), "N*m or N")
        steps = hold_steps(steps)
        s = self.state
        if self._bad_joint() is not None:
            raise ConfigError(f"plant state on joint {self._bad_joint()}", (s.q.tolist(),
                              s.v.tolist()), "finite q and v; set them with reset()")
        out = self._hold(tau, steps)
        if self._bad_joint() is not None:
            raise DivergenceError(s.t, str(self._bad_joint()), "non-finite plant state (a "
                                  "torque too large for the model?)")
        return out

    def _bad_joint(self) -> str | None:
        """Name of the first joint whose q or v is not finite, or None."""
        s = self.state
        bad = ~(np.isfinite(s.q) & np.isfinite(s.v))
        return self.robot.joint_names[int(np.argmax(bad))] if bad.any() else None

    def _hold(self, tau: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`hold` without the checks: the sampled loop's path, whose ``tau`` is a finite
        float64 (n,) array by construction.

        This is the hot loop (~10^5 iterations per simulated second): locals only.
        """
        s = self.state
        q, v, dt = s.q, s.v, self.dt
        joint_params, work, stick_state = self._joint_params, self._work, self._stick_state
        model, data, tau_try, lugre = self.model, self.data, self._tau_try, self.lugre
        varying, dry, continuous = self._varying_bounds, self._dry, self._continuous
        aba, minverse, world = pin.aba, pin.computeMinverse, pin.Convention.WORLD
        config, config_index, cos_sin = self._config, self._config_index, self._config_cos_sin
        stopped_flag = STOPPED  # a local: read in every LCP step
        work[WORK_SUM_FRICTION:] = 0.0  # the sums
        fast = stopped = at_stop = 0  # fast-path steps, frictionless LCP steps, steps at a stop
        moving: int = step_begin(tau, v, joint_params, work, varying)  # then 1, 0 or -1
        f_bristle: Any = 0.0  # LuGre's bristle torque in the last step and summed, N*m
        bristle_sum: Any = 0.0
        for _ in range(steps):
            if lugre is not None:
                f_bristle = lugre.step(v, dt)
                tau_try -= f_bristle
                bristle_sum = bristle_sum + f_bristle
            # WORLD convention so that computeMinverse(model, data) can reuse this pass
            if continuous:
                joint_configuration(q, config, config_index, cos_sin)
                a = aba(model, data, config, v, tau_try, world)
            else:
                a = aba(model, data, q, v, tau_try, world)
            if not dry:
                moving = step_free(q, v, a, dt, joint_params, work, tau, varying)
                if moving >= 0:
                    continue
                stopped += 1
            elif moving:
                moving = step_end_fast(q, v, a, dt, joint_params, work, stick_state, tau, varying)
                if moving >= 0:
                    fast += 1
                    continue
            moving = step_end_lcp(q, v, a, dt, minverse(model, data), joint_params, work,
                                  stick_state, LCP_MAX_ROUNDS, tau, varying)
            if moving >= stopped_flag:
                moving -= stopped_flag
                at_stop += 1
            elif moving < 0:
                raise TdcacError(f"friction LCP did not converge at t = {s.t} s (inertia not SPD?)")
        if lugre is not None:  # friction torque = sigma2 v (in the kernels) + bristles
            work[WORK_FRICTION] += f_bristle
            work[WORK_SUM_FRICTION] += bristle_sum
        s.t += steps * dt
        self.stop_steps += at_stop
        self.held_at_stop = at_stop > 0
        self.fast_steps += fast
        self.lcp_steps += (steps - fast) if dry else stopped
        return work[WORK_SUM_FRICTION], work[WORK_SUM_V]

    def run(self, tau: np.ndarray, steps: int) -> PlantState:
        """Take ``steps`` steps under a constant drive torque ``tau`` (n values, N*m or N)."""
        self.hold(tau, steps)
        return self.state
