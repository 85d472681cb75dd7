"""Drive-train elements between the applied command and the joint: motor electrics, current
loop, dead time and cogging.

* :class:`MotorElectrics` -- armature inductance with the current as a state. A voltage
  drive obeys ``L di/dt = u - R i - K_E N qdot`` and gives the joint torque ``N K_T i``.
  Over one plant step with the joint velocity held at its value at the step's start (as the
  plant holds every torque over its step), this is a linear first-order ODE in ``i`` and is
  integrated exactly: ``i(t) = i_inf + (i0 - i_inf) exp(-t R / L)``,
  ``i_inf = (u - K_E N qdot) / R``; the plant gets the step's mean current times ``N K_T``.
  A current limit ``|i| <= i_max`` (the amplifier lowering its voltage) is applied exactly
  too: the time the exponential reaches the limit is solved for and the current held there.
  With ``v = 0`` (a locked rotor, a sticking joint) the step response is the closed form to
  rounding; the back-EMF is then explicit over one plant step (0.1 ms against mechanical
  time constants of 0.1 s and more: first order in dt, see the energy-balance test).
* :class:`Cogging` -- a position-periodic torque (force ripple),
  ``tau_c(q) = sum_h A_h sin(2 pi h q / p + phi_h)``, held over each plant step at the
  step's start position (a symplectic-Euler force: a frictionless joint conserves the energy
  with the ripple potential ``V(q) = sum_h A_h p / (2 pi h) cos(2 pi h q / p + phi_h)`` to O(dt)).
* :class:`CurrentLoop` -- an amplifier in current mode: a sampled PI loop on the current.
* a dead time (``Actuator.dead_time``): the drive acts on the previous command for the
  first whole plant steps of each hold (computation and PWM delay below one sample).
* gears (:mod:`tdcac_arm.gears`): a motor inertia behind a flexible, backlashed gear, with
  motor-side and load-dependent friction; the link gets the coupling torque.
* :class:`DrivenPlant` -- a :class:`tdcac_arm.plant.Plant` stepped one step at a time with the
  torque these elements give; dry friction, stick and the stops stay the plant's exact LCP.

Every element is off by default (``Actuator.driven`` is False): a robot without them never
builds a DrivenPlant, so no bundled number changes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ._jit import _compiled
from ._params import per_joint
from .errors import ConfigError
from .gears import GearTrain

__all__ = ["MotorElectrics", "CurrentLoop", "Cogging", "DrivenPlant"]


@dataclass(frozen=True)
class MotorElectrics:
    """Per-joint armature circuit of a voltage drive (joints with ``inductance == 0`` keep
    the algebraic motor ``tau = N K_T / R (u - K_E N qdot)`` of :class:`Actuator`).

    Attributes:
        inductance: L, H (0: no electrical state on that joint).
        resistance: R, ohm.
        back_emf: K_E N, V*s/rad (V*s/m for a linear motor), referred to the joint.
        torque_gain: N K_T, N*m/A (N/A), referred to the joint.
        current_limit: |i| <= i_max, A (inf: none).
    """

    inductance: np.ndarray
    resistance: np.ndarray
    back_emf: np.ndarray
    torque_gain: np.ndarray
    current_limit: np.ndarray

    @classmethod
    def create(cls, n: int, *, inductance: Any, resistance: Any, back_emf: Any,
               torque_gain: Any, current_limit: Any = np.inf) -> "MotorElectrics":
        """Validated parameters per joint (scalars broadcast); units as the attributes."""
        lim = per_joint("actuator.current_limit", current_limit, n, min_value=0.0, strict=True,
                        allow_inf=True)
        ind = per_joint("actuator.inductance", inductance, n, min_value=0.0)
        if (np.isfinite(lim) & (ind == 0)).any():
            raise ConfigError("actuator.current_limit", lim.tolist(), "needs inductance > 0 on "
                              "the same joint (the current is a state only with L > 0)")
        return cls(ind, per_joint("actuator.resistance", resistance, n, min_value=0.0,
                                  strict=True),
                   per_joint("actuator.back_emf", back_emf, n, min_value=0.0),
                   per_joint("actuator.torque_gain", torque_gain, n, min_value=0.0, strict=True),
                   lim)

    @property
    def active(self) -> np.ndarray:
        """Joints with a current state (inductance > 0), bool (n,)."""
        return self.inductance > 0

    @property
    def time_constant(self) -> np.ndarray:
        """Electrical time constant L / R per joint, s."""
        return self.inductance / self.resistance

    def step(self, i: np.ndarray, u: np.ndarray, v: np.ndarray, dt: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """Exact step of ``L di/dt = u - R i - K_E N v`` over ``dt`` s with u (V) and v
        (rad/s or m/s) held; ``i`` (A) within the current limit. Returns (i at the end,
        mean i over the step), A. Only meaningful on :attr:`active` joints."""
        a = self.resistance / np.where(self.active, self.inductance, 1.0)  # 1/s
        i_inf = (u - self.back_emf * v) / self.resistance
        lim = np.minimum(np.maximum(i_inf, -self.current_limit), self.current_limit)
        decay = np.exp(-a * dt)
        c = i - i_inf
        i_end = i_inf + c * decay
        mean = i_inf + c * (-np.expm1(-a * dt)) / (a * dt)
        hits = (i_inf != lim) & (np.abs(i_end) > self.current_limit)
        if hits.any():  # the exponential reaches the limit at t* < dt and stays there
            with np.errstate(divide="ignore", invalid="ignore"):
                t_hit = np.log(np.where(hits, c / (lim - i_inf), 1.0)) / a
            t_hit = np.clip(t_hit, 0.0, dt)
            part = i_inf * t_hit + c * (-np.expm1(-a * t_hit)) / a
            mean = np.where(hits, (part + lim * (dt - t_hit)) / dt, mean)
            i_end = np.where(hits, lim, i_end)
        return i_end, mean


@dataclass(frozen=True)
class CurrentLoop:
    """Inner PI current loop of an amplifier in current mode (per joint).

    The amplifier samples the current every ``period`` s and holds its voltage in between:
    ``e = i_ref - i``, ``v = K_p e + K_i sum(e) period``, saturated at ``voltage_limit``
    (the integral stops while the voltage is saturated: anti-windup by clamping). The gains
    cancel the coil's pole, ``K_p = L w_c``, ``K_i = R w_c``, so that in continuous time
    i / i_ref = w_c / (s + w_c) (bandwidth w_c rad/s, the loop's stated bandwidth). The
    reference is ``i_ref = u / R``: the command keeps the voltage drive's units and its
    locked-rotor steady state (u volts give u / R amperes), the back-EMF is rejected
    within the bandwidth.

    Attributes:
        bandwidth: w_c, rad/s.
        period: the loop's own sample time, s (a whole number of plant steps; 0: every
            plant step).
        voltage_limit: the amplifier's |v| <= limit, V.
        kp: K_p = L w_c, V/A; ki: K_i = R w_c, V/(A s).
    """

    bandwidth: np.ndarray
    period: float
    voltage_limit: np.ndarray
    kp: np.ndarray
    ki: np.ndarray

    @classmethod
    def create(cls, electrics: MotorElectrics, *, bandwidth: Any, period: Any,
               voltage_limit: Any) -> "CurrentLoop":
        """The loop for ``electrics`` (every joint needs inductance > 0); bandwidth rad/s,
        period s, voltage_limit V."""
        n = electrics.inductance.shape[0]
        bw = per_joint("actuator.current_loop_bandwidth", bandwidth, n, min_value=0.0,
                       strict=True)
        if not electrics.active.all():
            raise ConfigError("actuator.current_loop_bandwidth", bw.tolist(), "needs "
                              "inductance > 0 on every joint (the loop controls the current)")
        try:
            per = float(period)
        except (TypeError, ValueError):
            per = float("nan")
        if not (np.isfinite(per) and per >= 0):
            raise ConfigError("actuator.current_loop_period", period, "a time >= 0, s (0: "
                              "every plant step)")
        lim = per_joint("actuator.voltage_limit", voltage_limit, n, min_value=0.0, strict=True,
                        allow_inf=True)
        return cls(bw, per, lim, electrics.inductance * bw, electrics.resistance * bw)


@dataclass(frozen=True)
class Cogging:
    """Position-periodic ripple torque per joint.

    Attributes:
        amplitude: A_h, (n, H), N*m or N (harmonic h = 1..H has spatial period p / h).
        period: p, (n,), rad or m (the fundamental's; e.g. a linear motor's magnet pitch).
        phase: phi_h, (n, H), rad.
    """

    amplitude: np.ndarray
    period: np.ndarray
    phase: np.ndarray

    @classmethod
    def create(cls, n: int, *, amplitude: Any, period: Any, phase: Any = 0.0,
               harmonics: Any = (1.0,), harmonic_phases: Any = None) -> "Cogging":
        """Fundamental ``amplitude`` (N*m or N), ``period`` (rad or m) and ``phase`` (rad)
        per joint; ``harmonics`` are the relative amplitudes of harmonics 1..H (same for
        every joint; default the fundamental alone), ``harmonic_phases`` their extra
        phases, rad (default 0)."""
        amp = per_joint("actuator.cogging_amplitude", amplitude, n, min_value=0.0)
        per = per_joint("actuator.cogging_period", period, n, min_value=0.0, strict=True)
        ph = per_joint("actuator.cogging_phase", phase, n)
        rel = _harmonic_list("actuator.cogging_harmonics", harmonics, None)
        hph = _harmonic_list("actuator.cogging_harmonic_phases",
                             np.zeros(rel.size) if harmonic_phases is None else harmonic_phases,
                             rel.size)
        return cls(amp[:, None] * rel[None, :], per, ph[:, None] + hph[None, :])

    def _arg(self, q: np.ndarray) -> np.ndarray:
        h = np.arange(1, self.amplitude.shape[1] + 1)
        return 2 * np.pi * h[None, :] * (q / self.period)[:, None] + self.phase

    def torque(self, q: np.ndarray) -> np.ndarray:
        """Ripple torque at positions q (n,), N*m or N (adds to the drive torque)."""
        return (self.amplitude * np.sin(self._arg(q))).sum(axis=1)

    def potential(self, q: np.ndarray) -> np.ndarray:
        """Ripple potential V(q) per joint (torque = -dV/dq), J."""
        h = np.arange(1, self.amplitude.shape[1] + 1)
        k = self.period[:, None] / (2 * np.pi * h[None, :])
        return (self.amplitude * k * np.cos(self._arg(q))).sum(axis=1)


def _harmonic_list(field: str, value: Any, size: int | None) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(value, float))
    except (TypeError, ValueError):
        arr = np.full(1, np.nan)
    if arr.ndim != 1 or arr.size == 0 or not np.isfinite(arr).all() or \
            (size is not None and arr.size != size):
        raise ConfigError(field, value, "a list of finite numbers, one per harmonic"
                          + (f" ({size})" if size is not None else ""))
    return arr


class DrivenPlant:
    """A plant whose drive torque comes from the motor electrics, cogging and gears, one plant
    step at a time (the joint's exact dry friction, stick and stops unchanged).

    Args:
        robot: the robot; its actuator's ``electrics`` / ``cogging`` are used.
        dt: plant step, s.
        **plant_kw: passed to :class:`tdcac_arm.plant.Plant` (friction, joint_limits).
    """

    def __init__(self, robot: Any, dt: float, **plant_kw: Any) -> None:
        from .plant import Plant

        act = robot.actuator
        self.electrics: MotorElectrics | None = act.electrics
        self.cogging: Cogging | None = act.cogging
        self._coil = (self.electrics.active if self.electrics is not None
                      else np.zeros(robot.n, bool))
        geared = act.gears.active if act.gears is not None else np.zeros(robot.n, bool)
        # the back-EMF of a joint with a current state acts through that state, and a geared
        # joint's on its motor: not as the plant's implicit damping of the link
        self._plain_damping = np.where(self._coil | geared, 0.0, act.damping)
        plain = replace(act, damping=self._plain_damping)
        self.plant = Plant(robot.with_params(actuator=plain), dt, **plant_kw)
        self.actuator, self.dt = act, float(dt)
        if self.electrics is not None:  # the exact step's constants at this dt
            el = self.electrics
            a = el.resistance / np.where(self._coil, el.inductance, 1.0)
            self._decay = np.exp(-a * self.dt)
            self._phi = -np.expm1(-a * self.dt) / (a * self.dt)
        self.loop: CurrentLoop | None = act.current_loop
        if self.loop is not None:
            ratio = self.loop.period / self.dt if self.loop.period > 0 else 1.0
            self._loop_steps = int(round(ratio))
            if self._loop_steps < 1 or abs(ratio - self._loop_steps) > 1e-9 * ratio:
                raise ConfigError("actuator.current_loop_period", self.loop.period,
                                  f"a whole multiple (>= 1) of the plant step {self.dt:g} s")
            # the sampled PI's spectral radius passes 1 between w_c T = 1 and 2 (0.91 at 1):
            # a faster loop is not a current loop but a numerical limit cycle
            T = self._loop_steps * self.dt
            fast = self.loop.bandwidth * T > 1.0
            if np.any(fast):
                raise ConfigError("actuator.current_loop_bandwidth",
                                  float(np.max(self.loop.bandwidth)),
                                  f"at most 1 / (current loop sample time) = {1 / T:g} rad/s "
                                  f"(a sampled PI beyond it is unstable)")
        self._voltage = np.zeros(robot.n)  # V, the current loop's held output
        self._integral = np.zeros(robot.n)  # V, the PI's integral part
        self._loop_phase = 0  # plant steps since the loop's last sample
        ratio = act.dead_time / self.dt
        self._dead_steps = int(round(ratio))
        if abs(ratio - self._dead_steps) > 1e-9 * max(ratio, 1.0):
            raise ConfigError("actuator.dead_time", act.dead_time,
                              f"a whole multiple of the plant step {self.dt:g} s")
        self._u_before = np.zeros(robot.n)  # the command applied before the current one
        self.gears: GearTrain | None = (None if act.gears is None else GearTrain(
            act.gears, self.plant, np.where(self._coil, 0.0, act.damping),
            plant_kw.get("friction", True)))
        self._torque_gain = (self.electrics.torque_gain if self.electrics is not None
                             else np.zeros(robot.n))
        cg = self.cogging
        self._cog = ((cg.amplitude, cg.period, cg.phase) if cg is not None else
                     (np.zeros((robot.n, 0)), np.ones(robot.n), np.zeros((robot.n, 0))))
        self.current = np.zeros(robot.n)  # A, on joints with a current state
        self.mean_current = np.zeros(robot.n)  # A, over the last step
        self.applied_torque = np.zeros(robot.n)  # N*m or N, mean over the last hold
        self.held_stop_torque = np.zeros(robot.n)  # N*m or N, sum over the last hold
        self.held_at_stop = False

    @property
    def state(self) -> Any:
        """The plant's state (t, q, v)."""
        return self.plant.state

    @property
    def sensed_position(self) -> np.ndarray:
        """What the encoders see, rad or m: q, or q_m / N on a geared joint with its encoder
        on the motor (a new array)."""
        q = self.plant.state.q
        g = self.gears
        return q.copy() if g is None else np.where(g.gears.encoder_on_motor, g.theta, q)

    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None,
              current: np.ndarray | None = None, motor_q: np.ndarray | None = None,
              motor_v: np.ndarray | None = None) -> None:
        """Plant state as :meth:`Plant.reset`; current (A) default 0; the geared joints'
        motor angle and velocity divided by N (rad, rad/s), default the link's."""
        self.plant.reset(q, v)
        if self.gears is not None:
            s = self.plant.state
            self.gears.reset(s.q, s.v, motor_q, motor_v)
        self.current = np.zeros(self.plant.n) if current is None else np.array(current, float)
        self._voltage[:] = self._integral[:] = 0.0
        self._u_before = np.zeros(self.plant.n)
        self._loop_phase = 0

    def hold(self, u_app: np.ndarray, steps: int, w: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` plant steps under the held, saturated command ``u_app`` (command units)
        plus an external torque ``w`` (N*m or N); returns the sums over them of the friction
        torque and of the end-of-step velocity, as :meth:`Plant.hold` (the stop torque's sum
        is :attr:`held_stop_torque`, the mean drive torque :attr:`applied_torque`: on a
        geared joint the coupling torque the link gets, plus ``w``)."""
        plant, el, coil = self.plant, self.electrics, self._coil
        n = plant.n
        s = plant.state
        ext = np.zeros(n) if w is None else np.asarray(w, float)
        dead = self._dead_steps
        if dead > steps:
            raise ConfigError("actuator.dead_time", self.actuator.dead_time, f"at most one "
                              f"hold ({steps} plant steps); whole controller samples of delay "
                              "are sensor.delay")
        u_now, u_dead = u_app, self._u_before
        gain = self.actuator.gain
        sums = np.zeros((3, n))  # friction torque, end-of-step velocity, drive torque
        tau = np.zeros(n)
        self.held_stop_torque = np.zeros(n)
        self.held_at_stop = False
        cog, current, mean, gears = self._cog, self.current, self.mean_current, self.gears
        if gears is not None:
            gears.refresh_mobility()
            geared = gears.gears.active
        for k in range(steps):
            u_app = u_dead if k < dead else u_now  # the dead time: the previous command
            base = gain * u_app + ext
            if el is not None:
                volts = self._loop_voltage(u_app) if self.loop is not None else u_app
                vel = s.v if gears is None else np.where(geared, gears.w, s.v)
                if not _coil_step(volts, vel, current, coil, el.resistance, el.back_emf,
                                  self._decay, self._phi, el.current_limit, mean):
                    # a joint reaches its current limit within the step: the exact hit time
                    i_end, i_mean = el.step(current, volts, vel, self.dt)
                    current[:], mean[:] = np.where(coil, i_end, 0.0), np.where(coil, i_mean, 0.0)
            # the ripple of a geared joint's motor follows the motor's angle
            pos = s.q if gears is None else np.where(geared, gears.theta, s.q)
            _drive_torque(base, ext, coil, self._torque_gain, mean, pos, *cog, tau)
            link = tau if gears is None else gears.step(tau, ext, self.dt)
            f, v = plant._hold(link, 1)
            # the algebraic joints' back-EMF acts at the end-of-step velocity (implicit)
            _accumulate(f, v, link, self._plain_damping, sums)
            if plant.held_at_stop:
                self.held_stop_torque += plant.held_stop_torque
                self.held_at_stop = True
        self.applied_torque = sums[2] / max(steps, 1)
        self._u_before = np.array(u_now, float)
        return sums[0], sums[1]

    def _loop_voltage(self, u_app: np.ndarray) -> np.ndarray:
        """The current loop's voltage for the next plant step (CurrentLoop: a new sample
        every ``period``, held in between)."""
        loop = self.loop
        assert loop is not None and self.electrics is not None
        if self._loop_phase == 0:
            e = u_app / self.electrics.resistance - self.current
            integral = self._integral + loop.ki * e * (self._loop_steps * self.dt)
            raw = loop.kp * e + integral
            v = np.minimum(np.maximum(raw, -loop.voltage_limit), loop.voltage_limit)
            # clamping: keep the integral only where the output is not saturated
            self._integral = np.where(v == raw, integral, self._integral)
            self._voltage = v
        self._loop_phase = (self._loop_phase + 1) % self._loop_steps
        return self._voltage


@_compiled
def _coil_step(volts: np.ndarray, v: np.ndarray, current: np.ndarray, coil: np.ndarray,
               resistance: np.ndarray, back_emf: np.ndarray, decay: np.ndarray,
               phi: np.ndarray, limit: np.ndarray, mean: np.ndarray) -> bool:
    """MotorElectrics.step at a fixed dt (``decay`` = exp(-dt R/L), ``phi`` = (1 - decay) L
    / (R dt)), in place: ``current`` to the step's end, ``mean`` its mean (0 off the coil
    joints); False, writing nothing, when a joint would pass its current limit (the caller
    then takes the exact step)."""
    n = v.shape[0]
    for j in range(n):
        if coil[j]:
            i_inf = (volts[j] - back_emf[j] * v[j]) / resistance[j]
            if abs(i_inf + (current[j] - i_inf) * decay[j]) > limit[j]:
                return False
    for j in range(n):
        if coil[j]:
            i_inf = (volts[j] - back_emf[j] * v[j]) / resistance[j]
            c = current[j] - i_inf
            current[j] = i_inf + c * decay[j]
            mean[j] = i_inf + c * phi[j]
        else:
            current[j] = 0.0
            mean[j] = 0.0
    return True


@_compiled
def _drive_torque(base: np.ndarray, ext: np.ndarray, coil: np.ndarray, torque_gain: np.ndarray,
                  mean_current: np.ndarray, q: np.ndarray, amplitude: np.ndarray,
                  period: np.ndarray, phase: np.ndarray, tau: np.ndarray) -> None:
    """The step's drive torque into ``tau``: N K_T i_mean + w on coil joints, gain u + w on
    the others, plus the ripple (Cogging.torque; ``amplitude`` of H = 0 columns: none)."""
    n, harmonics = q.shape[0], amplitude.shape[1]
    for j in range(n):
        t = torque_gain[j] * mean_current[j] + ext[j] if coil[j] else base[j]
        for h in range(harmonics):
            t += amplitude[j, h] * np.sin(2 * np.pi * (h + 1) * q[j] / period[j] + phase[j, h])
        tau[j] = t


@_compiled
def _accumulate(f: np.ndarray, v: np.ndarray, tau: np.ndarray, damping: np.ndarray,
                sums: np.ndarray) -> None:
    """Add one step's friction torque, end velocity and drive torque (tau - damping v) to
    the rows of ``sums``."""
    for j in range(f.shape[0]):
        sums[0, j] += f[j]
        sums[1, j] += v[j]
        sums[2, j] += tau[j] - damping[j] * v[j]
