"""Gears: a motor-side inertia joined to the link through a flexible, backlashed gear.

Coordinates (per geared joint, everything referred to the link side):

* ``q``, ``v``: the link joint (the rigid-body model's coordinate, stepped by the plant);
* ``theta = q_m / N``, ``w = v_m / N``: the motor angle and velocity divided by the gear
  ratio N (motor turns per link turn), so that a rigid gear has ``theta = q``;
* the coupling angle ``delta = theta - q`` (the gear's twist plus its play), and
  ``nu = w - v``;
* backlash: a dead zone of total width ``2 b`` (``backlash`` = 2 b, the lost motion a data
  sheet quotes), centred on ``delta = 0``: the teeth touch when ``|delta| > b``.

The coupling torque on the link (minus it, on the motor: N times the motor shaft's torque) is

    tau_c = s * max(0, s * (k (delta - s b) + c nu))   when s delta > b, s = sign(delta),
    tau_c = 0                                           in the gap (|delta| <= b),

i.e. a spring-damper in contact that can only push (its damper cannot pull the teeth
together). The motor side, referred to the link: inertia ``J_r = N^2 J_m``, viscous
``N^2 b_m`` (plus a dc_motor's back-EMF damping, which acts on the motor), Coulomb
``N F_m``, and the drive torque (the actuator's joint torque, already N times the shaft's).

One plant step h (semi-implicit as the plant: forces from end-of-step velocities, positions
``x+ = x + h v+``), implicit in k and c: with ``v+ = v + dv_o + h m tau_c`` the link's
response (``m`` the diagonal of the plant's ``(M + h D)^-1``, refreshed each controller
sample; ``dv_o`` the velocity change the link's other forces gave over the last step, so
that a link at rest under a load is predicted at rest), the contact torque
``tau_c = k (delta_s + h nu+) + c nu+`` is affine in the motor's end velocity, so the motor's
own equation ``J_r (w+ - w) = h (tau_d - tau_c - b_r w+ - f)`` with dry friction
``|f| <= N F_m`` is a 1-DOF box LCP solved in closed form (exact stick: ``w+ = 0`` exactly
while the torque needed to hold the motor is within the Coulomb level). The link is then
stepped by the plant's exact LCP under ``tau_c`` (motor first, link second within a step).
The relative motion is backward Euler: stable for any k, c and h (no step-size bound), with a
frequency error ``(w_r h)^2 / 3`` and a numerical damping ``w_r^2 h / 2`` (first order in h).

Load-dependent friction (strain-wave gears): the link's Coulomb and static levels grow by
``mu |tau_c|`` of the step (the plant's exact LCP, so the link sticks exactly too).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._params import per_joint
from .errors import ConfigError

__all__ = ["Gears", "GEAR_KEYS", "ENCODER_PLACES"]

# the [actuator] keys of the gear model (Gears.create's keywords)
GEAR_KEYS = ("motor_inertia", "gear_stiffness", "gear_damping", "backlash",
             "motor_friction_coulomb", "motor_viscous", "load_friction", "encoder_on")
ENCODER_PLACES = ("link", "motor")
MAX_BACKLASH = 2 * np.pi  # rad: a dead zone of a whole turn is not a gear


@dataclass(frozen=True)
class Gears:
    """Per-joint gear model (joints with ``motor_inertia == 0`` are rigid: no motor state).

    Attributes:
        active: geared joints, bool (n,).
        ratio: N, motor turns per link turn.
        motor_inertia: J_m, kg*m^2 (motor shaft).
        stiffness: k, N*m/rad of the coupling angle (link side).
        damping: c, N*m*s/rad (link side).
        half_gap: b = backlash / 2, rad (link side).
        motor_coulomb: F_m, N*m (motor shaft).
        motor_viscous: b_m, N*m*s/rad (motor shaft).
        load_friction: mu, dimensionless (link Coulomb level += mu |tau_c|).
        encoder_on_motor: joints whose encoder sits on the motor (it reports q_m / N =
            theta), bool (n,); the others' on the link (reports q).
    """

    active: np.ndarray
    ratio: np.ndarray
    motor_inertia: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    half_gap: np.ndarray
    motor_coulomb: np.ndarray
    motor_viscous: np.ndarray
    load_friction: np.ndarray
    encoder_on_motor: np.ndarray

    @classmethod
    def create(cls, n: int, *, gear_ratio: Any, motor_inertia: Any, gear_stiffness: Any = None,
               gear_damping: Any = 0.0, backlash: Any = 0.0, motor_friction_coulomb: Any = 0.0,
               motor_viscous: Any = 0.0, load_friction: Any = 0.0,
               encoder_on: Any = "link") -> "Gears":
        """Validated parameters per joint; units as the attributes, ``backlash`` the total
        dead-zone width 2 b, rad (below 2 pi). A scalar applies to the geared joints
        (``motor_inertia > 0``) only, a list must hold 0 on the rigid ones (a value there
        would be silently ignored). ``gear_stiffness`` (> 0) is required on every geared
        joint; ``load_friction`` is below 1; ``encoder_on`` "link" or "motor" (a string: every
        geared joint's encoder, rigid joints read the link) or a list of one per joint (a
        rigid joint's must be "link")."""
        jm = per_joint("actuator.motor_inertia", motor_inertia, n, min_value=0.0)
        active = jm > 0
        if gear_stiffness is None:
            raise ConfigError("actuator.gear_stiffness", None, "required with motor_inertia: "
                              "k > 0, N*m/rad (link side)")
        k = _geared("actuator.gear_stiffness", gear_stiffness, active)
        if (active & (k <= 0)).any():
            raise ConfigError("actuator.gear_stiffness", gear_stiffness, "k > 0 on every "
                              "joint with motor_inertia > 0, N*m/rad")
        gr = per_joint("actuator.gear_ratio", gear_ratio, n, min_value=0.0, strict=True)
        gap = _geared("actuator.backlash", backlash, active)
        if (gap >= MAX_BACKLASH).any():
            raise ConfigError("actuator.backlash", backlash, f"a total dead-zone width below "
                              f"2 pi = {MAX_BACKLASH:.6g} rad (a whole turn of play)")
        mu = _geared("actuator.load_friction", load_friction, active)
        if (mu >= 1).any():
            raise ConfigError("actuator.load_friction", load_friction, "mu < 1: at mu >= 1 "
                              "the link's friction grows at least as fast as the coupling "
                              "torque, so the gear could never move the link")
        return cls(active, gr, jm, k,
                   _geared("actuator.gear_damping", gear_damping, active), gap / 2,
                   _geared("actuator.motor_friction_coulomb", motor_friction_coulomb, active),
                   _geared("actuator.motor_viscous", motor_viscous, active), mu,
                   _encoder_places(encoder_on, active))

    def to_params(self) -> dict:
        """The [actuator] keys this model was built from (gear_ratio is the drive's)."""
        on, act = self.encoder_on_motor, self.active
        places: Any = ("motor" if on.any() and (on == act).all() else "link" if not on.any()
                       else ["motor" if m else "link" for m in on])
        return {"motor_inertia": self.motor_inertia.tolist(),
                "gear_stiffness": self.stiffness.tolist(), "gear_damping": self.damping.tolist(),
                "backlash": (2 * self.half_gap).tolist(),
                "motor_friction_coulomb": self.motor_coulomb.tolist(),
                "motor_viscous": self.motor_viscous.tolist(),
                "load_friction": self.load_friction.tolist(), "encoder_on": places}

    @property
    def reflected_inertia(self) -> np.ndarray:
        """J_r = N^2 J_m, the motor inertia seen at the link, kg*m^2."""
        return self.ratio**2 * self.motor_inertia

    @property
    def reflected_coulomb(self) -> np.ndarray:
        """N F_m, the motor's Coulomb level at the link, N*m."""
        return self.ratio * self.motor_coulomb

    @property
    def reflected_viscous(self) -> np.ndarray:
        """N^2 b_m, the motor's viscous coefficient at the link, N*m*s/rad."""
        return self.ratio**2 * self.motor_viscous

    def coupling_torque(self, delta: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """tau_c(delta, nu) of the module docstring (delta rad, nu rad/s), N*m."""
        s = np.sign(delta)
        push = np.maximum(0.0, s * (self.stiffness * (delta - s * self.half_gap)
                                    + self.damping * nu))
        return np.where(np.abs(delta) > self.half_gap, s * push, 0.0)

    def spring_energy(self, delta: np.ndarray) -> np.ndarray:
        """Elastic energy 1/2 k (|delta| - b)^2 in contact, 0 in the gap, J."""
        pen = np.maximum(np.abs(delta) - self.half_gap, 0.0)
        return 0.5 * self.stiffness * pen**2


def _geared(field: str, value: Any, active: np.ndarray) -> np.ndarray:
    """A gear parameter per joint (>= 0): a scalar on the geared joints (0 on the rigid
    ones), a list with 0 on the rigid joints (ConfigError otherwise: it would be ignored)."""
    arr = per_joint(field, value, active.shape[0], min_value=0.0)
    if np.ndim(value) > 0 and (arr[~active] != 0).any():
        rigid = np.flatnonzero(~active & (arr != 0)).tolist()
        raise ConfigError(field, value, f"0 on the rigid joints (motor_inertia = 0): joint "
                          f"index(es) {rigid}; a scalar applies to the geared joints only")
    return np.where(active, arr, 0.0)


def _encoder_places(encoder_on: Any, active: np.ndarray) -> np.ndarray:
    """encoder_on (Gears.create) as a bool per joint: True where the encoder is on the motor."""
    n = active.shape[0]
    if isinstance(encoder_on, str) and encoder_on in ENCODER_PLACES:
        if encoder_on == "motor" and not active.any():
            raise ConfigError("actuator.encoder_on", encoder_on, "'motor' needs a joint with "
                              "motor_inertia > 0 (a rigid joint has no motor state)")
        return active & (encoder_on == "motor")  # every geared joint's; rigid: the link
    places = list(encoder_on) if isinstance(encoder_on, (list, tuple)) else None
    if places is None or len(places) != n or any(
            not isinstance(p, str) or p not in ENCODER_PLACES for p in places):
        raise ConfigError("actuator.encoder_on", encoder_on, f"'link' or 'motor', or a "
                          f"list of {n} of them")
    on_motor = np.array([p == "motor" for p in places])
    if (on_motor & ~active).any():
        raise ConfigError("actuator.encoder_on", encoder_on, "'motor' only on joints with "
                          "motor_inertia > 0 (a rigid joint has no motor state)")
    return on_motor


def gear_step(j: int, g: Gears, viscous: float, coulomb: float, h: float, mobility: float,
              tau_d: float, q: float, v: float, theta: float, w: float
              ) -> tuple[float, float, float]:
    """One step of geared joint ``j`` (module docstring): drive torque ``tau_d`` (N*m, link
    side) on the motor, link at q (rad) with ``v`` (rad/s) its end velocity predicted
    without the coupling torque and mobility ``mobility`` = (M + h D)^-1_jj (1/(kg*m^2)),
    motor at (theta, w) (link side, rad and rad/s), its viscous coefficient
    ``viscous`` (N*m*s/rad, link side, with any back-EMF) and Coulomb level ``coulomb`` (N*m,
    link side). Returns (w+, tau_c, f): the
    motor's end velocity (rad/s), the coupling torque held over the step and the motor's dry
    friction torque (N*m, opposing positive motion)."""
    jr, fc = float(g.reflected_inertia[j]), coulomb
    b, k, c = float(g.half_gap[j]), float(g.stiffness[j]), float(g.damping[j])
    delta = theta - q
    # the gap branch: no coupling torque
    w_end, f = _stick_slip(jr + h * viscous, jr * w + h * tau_d, h, fc)
    d_end = delta + h * (w_end - v)
    if abs(d_end) <= b:
        return w_end, 0.0, f
    s = 1.0 if d_end > 0 else -1.0
    kk = k * h + c
    den = 1.0 + kk * h * mobility
    beta = kk / den
    alpha = (k * (delta - s * b) - kk * v) / den
    w_c, f_c = _stick_slip(jr + h * (viscous + beta), jr * w + h * (tau_d - alpha), h, fc)
    tau_c = alpha + beta * w_c
    if s * tau_c <= 0.0:  # the damper would pull: the teeth separate
        return w_end, 0.0, f
    return w_c, tau_c, f_c


def _stick_slip(inertia: float, momentum: float, h: float, coulomb: float
                ) -> tuple[float, float]:
    """Exact 1-DOF box LCP ``inertia w+ = momentum - h f``, ``|f| <= coulomb``: stick (w+ = 0
    exactly) when the torque needed, ``momentum / h``, is within the level, else slide.
    Returns (w+, f)."""
    need = momentum / h
    if abs(need) <= coulomb:
        return 0.0, need
    f = coulomb if need > 0 else -coulomb
    return (momentum - h * f) / inertia, f


class GearTrain:
    """The motor states of a plant's geared joints and their step (used by
    :class:`tdcac_arm.drive.DrivenPlant`).

    Args:
        gears: the model; plant: the :class:`tdcac_arm.plant.Plant` of the links;
        back_emf_damping: a dc_motor's algebraic back-EMF damping per joint (N*m*s/rad), which
            acts on the motor velocity of a geared joint.
        friction: False: a friction-free run (SimOptions.friction), without the motor's
            dry friction and the load-dependent friction too.
    """

    def __init__(self, gears: Gears, plant: Any, back_emf_damping: np.ndarray,
                 friction: bool = True) -> None:
        import pinocchio as pin

        from ._kernels import PARAM_COULOMB, PARAM_COULOMB_NEG, PARAM_STATIC, WORK_HI, WORK_LO

        self.gears, self.plant = gears, plant
        self.joints = np.flatnonzero(gears.active)
        # play wider than the joint's travel: the motor would sweep the link's whole range
        # without touching it (checked here, where the model's limits are known)
        travel = plant.robot.upper - plant.robot.lower  # inf for a continuous joint
        wide = gears.active & (2 * gears.half_gap >= travel)
        if wide.any():
            j = int(np.flatnonzero(wide)[0])
            raise ConfigError("actuator.backlash", (2 * gears.half_gap).tolist(),
                              f"below the travel upper - lower = {travel[j]:.6g} rad or m "
                              f"of joint {plant.robot.joint_names[j]!r}")
        self.viscous = gears.reflected_viscous + back_emf_damping
        self.theta = plant.state.q.copy()  # rad, motor angle / N
        self.w = np.zeros(plant.n)  # rad/s, motor velocity / N
        self.tau_c = np.zeros(plant.n)  # N*m, the last step's coupling torque
        self.motor_friction = np.zeros(plant.n)  # N*m (link side), the last step's dry part
        self._data = plant.model.createData()
        self._minverse = pin.computeMinverse
        self._mobility = np.zeros(plant.n)
        # the link's velocity change over a step from its forces other than tau_c, taken
        # from the last step: without it the motor step assumes the link yields to tau_c
        # even at rest under a load (gravity held, a stop, stick), a static twist
        # tau (1/k + (k h + c) h m) instead of tau / k
        self._v_last = plant.state.v.copy()
        self._dv_other = np.zeros(plant.n)
        # load-dependent friction: the plant's Coulomb/static rows and bounds are raised by
        # mu |tau_c| each step, from these base values
        self._load = gears.load_friction * gears.active * bool(friction)
        self._coulomb = gears.reflected_coulomb * bool(friction)
        if self._load.any() and plant.lugre is not None:
            raise ConfigError("actuator.load_friction", gears.load_friction.tolist(), "0 with "
                              "LuGre friction (it raises the exact dry friction's levels)")
        if self._load.any():
            rows = (PARAM_COULOMB, PARAM_COULOMB_NEG, PARAM_STATIC)
            self._rows, self._wrows = rows, (WORK_LO, WORK_HI)
            self._base = plant._joint_params[list(rows)].copy()
            self._wbase = plant._work[[WORK_LO, WORK_HI]].copy()
            if plant._varying_bounds:  # step_begin refreshes the bounds from the rows
                self._wbase = None
            plant._dry = True  # the LCP path even when the link has no dry friction

    def reset(self, q: np.ndarray, v: np.ndarray, theta: np.ndarray | None = None,
              w: np.ndarray | None = None) -> None:
        """Motor state (link side, rad and rad/s); default the link's (no twist)."""
        self.theta = np.array(q if theta is None else theta, float)
        self.w = np.array(v if w is None else w, float)
        self.tau_c[:] = 0.0
        self._v_last = np.array(v, float)
        self._dv_other = np.zeros(len(self._v_last))

    def refresh_mobility(self) -> None:
        """m = (M + h D)^-1_jj at the plant's configuration (once per controller sample)."""
        plant = self.plant
        cfg = plant.robot.configuration(plant.state.q)
        self._mobility = np.diag(self._minverse(plant.model, self._data, cfg)).copy()

    def step(self, tau: np.ndarray, ext: np.ndarray, h: float) -> np.ndarray:
        """One step: ``tau`` the drive torques (N*m, link side; with ``ext`` included), ``ext``
        the external torque on the links. Advances the motor states; returns the link torques
        (the coupling torque plus ``ext`` on geared joints, ``tau`` elsewhere)."""
        s = self.plant.state
        out = tau.copy()
        m = self._mobility
        # the last step's link velocity change less the coupling torque's part h m tau_c
        self._dv_other = s.v - self._v_last - h * m * self.tau_c
        for j in self.joints:
            w_end, tc, f = gear_step(int(j), self.gears, float(self.viscous[j]),
                                     float(self._coulomb[j]), h, float(m[j]),
                                     float(tau[j] - ext[j]), float(s.q[j]),
                                     float(s.v[j] + self._dv_other[j]), float(self.theta[j]),
                                     float(self.w[j]))
            self.w[j] = w_end
            self.theta[j] += h * w_end
            self.tau_c[j], self.motor_friction[j] = tc, f
            out[j] = ext[j] + tc
        self._v_last = s.v.copy()
        if self._load.any():
            self._raise_link_friction()
        return out

    def _raise_link_friction(self) -> None:
        plant, extra = self.plant, self._load * np.abs(self.tau_c)
        for r, row in enumerate(self._rows):
            plant._joint_params[row] = self._base[r] + extra
        if self._wbase is not None:
            plant._work[self._wrows[0]] = self._wbase[0] - extra
            plant._work[self._wrows[1]] = self._wbase[1] + extra
