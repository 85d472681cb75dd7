"""Actuators: map a joint command (N*m, N or V) to a joint torque.

Every supported drive is affine in the command and the joint velocity,

    tau = gain * sat(u) - damping * qdot,

so one vectorised type covers them all:

* direct torque/force drive: gain = 1, damping = 0, limit = effort limit;
* voltage-driven DC motor with gear ratio N: tau = N K_T / R (u - K_E N qdot),
  i.e. gain = N K_T / R and damping = N^2 K_T K_E / R (back-EMF), limit = u_max.

The back-EMF term is a velocity damping, so the plant applies it implicitly
together with viscous friction (stable at any step).

Two optional drive-train elements (tdcac_arm.drive), off by default: a dc_motor's armature
inductance (``inductance`` H > 0 makes the current a state, with an optional
``current_limit`` A) and cogging / force ripple on any drive (``cogging_*``). A drive with
either is stepped by :class:`tdcac_arm.drive.DrivenPlant`.

Gears (tdcac_arm.gears), off by default, on any drive: ``motor_inertia`` J_m > 0 on a joint
puts a motor inertia behind a gear of ratio ``gear_ratio`` N (a dc_motor's own N; on a
torque drive the key is allowed only with the gears) with stiffness, damping, backlash,
motor-side friction and load-dependent friction. The drive torque (the command times the
gain, link side) then acts on the motor and the link gets the coupling torque.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ._params import per_joint
from .drive import Cogging, CurrentLoop, MotorElectrics
from .errors import ConfigError
from .gears import GEAR_KEYS, Gears

__all__ = ["Actuator", "COGGING_KEYS", "GEAR_KEYS"]

# the [actuator] keys of a ripple torque (tdcac_arm.drive.Cogging.create without the prefix)
COGGING_KEYS = ("cogging_amplitude", "cogging_period", "cogging_phase", "cogging_harmonics",
                "cogging_harmonic_phases")
_ANY_DRIVE_KEYS = COGGING_KEYS + GEAR_KEYS + ("dead_time",)  # [actuator] keys of every drive type


@dataclass(frozen=True)
class Actuator:
    """Per-joint affine drive.

    Attributes:
        kind: "torque" or "dc_motor".
        gain: torque per command unit (1 for torque drive; N*m/V for a motor).
        damping: back-EMF damping, N*m*s/rad (N*s/m for prismatic joints).
        limit: command saturation |u| <= limit, in command units (N*m, N or V).
        unit: command unit shown in reports.
        params: the parameters the drive was built from (for reports and metadata).
        electrics: armature circuit with the current as a state, or None (algebraic motor).
        cogging: position-periodic ripple torque, or None.
        current_loop: the amplifier's PI current loop (current mode), or None.
        dead_time: s, between the applied command and the drive (computation, PWM); a whole
            number of plant steps, at most one controller period (0: none).
        gears: motor inertia behind a flexible, backlashed gear (tdcac_arm.gears), or None.
    """

    kind: str
    gain: np.ndarray
    damping: np.ndarray
    limit: np.ndarray
    unit: str
    params: dict
    electrics: MotorElectrics | None = None
    cogging: Cogging | None = None
    current_loop: CurrentLoop | None = None
    dead_time: float = 0.0
    gears: Gears | None = None

    @property
    def driven(self) -> bool:
        """Whether a drive-train element (electrics and a current loop, cogging, a dead time)
        is on: the plant is then a :class:`tdcac_arm.drive.DrivenPlant`."""
        return (self.electrics is not None or self.cogging is not None or self.dead_time > 0
                or self.gears is not None)

    @classmethod
    def torque(cls, n: int, limit: Any = np.inf, unit: str = "N*m") -> "Actuator":
        """Direct torque (or force) drive with effort saturation ``|tau| <= limit``."""
        lim = per_joint("actuator.limit", limit, n, min_value=0.0, strict=True, allow_inf=True)
        return cls("torque", np.ones(n), np.zeros(n), lim, unit, {"limit": lim.tolist(),
                                                                   "unit": unit})

    @classmethod
    def dc_motor(cls, n: int, *, torque_constant: Any, resistance: Any, back_emf: Any,
                 gear_ratio: Any = 1.0, voltage_limit: Any = np.inf, inductance: Any = None,
                 current_limit: Any = None, current_loop_bandwidth: Any = None,
                 current_loop_period: Any = None) -> "Actuator":
        """Voltage-driven DC motor: tau = N K_T / R (u - K_E N qdot), |u| <= voltage_limit;
        with ``inductance`` L > 0, L di/dt = u - R i - K_E N qdot and tau = N K_T i.

        Args:
            torque_constant: K_T, N*m/A (N/A for a linear motor).
            resistance: R, ohm.
            back_emf: K_E, V*s/rad (V*s/m for a linear motor).
            gear_ratio: N (motor turns per joint turn), dimensionless.
            voltage_limit: u_max, V.
            inductance: L, H (None or 0: no current state; tdcac_arm.drive.MotorElectrics).
            current_limit: |i| <= i_max, A (needs inductance > 0; None: unlimited).
            current_loop_bandwidth: w_c, rad/s: an amplifier in current mode,
                i_ref = u / R under a PI loop (tdcac_arm.drive.CurrentLoop; needs inductance);
                None: voltage mode.
            current_loop_period: that loop's sample time, s (None: every plant step).
        """
        kt = per_joint("actuator.torque_constant", torque_constant, n, min_value=0.0, strict=True)
        r = per_joint("actuator.resistance", resistance, n, min_value=0.0, strict=True)
        ke = per_joint("actuator.back_emf", back_emf, n, min_value=0.0)
        gr = per_joint("actuator.gear_ratio", gear_ratio, n, min_value=0.0, strict=True)
        lim = per_joint("actuator.voltage_limit", voltage_limit, n, min_value=0.0, strict=True,
                        allow_inf=True)
        params = {"torque_constant": kt.tolist(), "resistance": r.tolist(),
                  "back_emf": ke.tolist(), "gear_ratio": gr.tolist(), "voltage_limit": lim.tolist()}
        with np.errstate(over="ignore"):
            gain, damping = gr * kt / r, gr * gr * kt * ke / r
        if not (np.isfinite(gain).all() and np.isfinite(damping).all()) or (gain <= 0).any():
            raise ConfigError("actuator", params, "N K_T / R and N^2 K_T K_E / R must be finite "
                              "and N K_T / R > 0 (a parameter is out of scale)")
        electrics = None
        if inductance is not None or current_limit is not None:  # keys recorded only when set
            electrics = MotorElectrics.create(
                n, inductance=0.0 if inductance is None else inductance, resistance=r,
                back_emf=gr * ke, torque_gain=gr * kt,
                current_limit=np.inf if current_limit is None else current_limit)
            params.update({k: getattr(electrics, k).tolist() for k, v in
                           (("inductance", inductance), ("current_limit", current_limit))
                           if v is not None})
            electrics = electrics if electrics.active.any() else None
        loop = None
        if current_loop_bandwidth is not None or current_loop_period is not None:
            if current_loop_bandwidth is None:  # name the key given, not the one missing
                raise ConfigError("actuator.current_loop_period", current_loop_period,
                                  "needs current_loop_bandwidth (rad/s) and inductance > 0")
            if electrics is None:
                raise ConfigError("actuator.current_loop_bandwidth", current_loop_bandwidth,
                                  "a bandwidth > 0, rad/s, with inductance > 0 (a current "
                                  "loop needs the current as a state)")
            period = 0.0 if current_loop_period is None else current_loop_period
            loop = CurrentLoop.create(electrics, bandwidth=current_loop_bandwidth,
                                      period=period, voltage_limit=lim)
            params["current_loop_bandwidth"] = loop.bandwidth.tolist()
            if current_loop_period is not None:
                params["current_loop_period"] = loop.period
        return cls("dc_motor", gain, damping, lim, "V", params, electrics, current_loop=loop)

    def with_cogging(self, **spec: Any) -> "Actuator":
        """This drive plus a ripple torque: :meth:`tdcac_arm.drive.Cogging.create`'s keywords
        (amplitude N*m or N, period rad or m, phase rad, harmonics, harmonic_phases)."""
        cog = Cogging.create(self.n, **spec)
        params = {**self.params, **{f"cogging_{k}": np.asarray(v, float).tolist()
                                    for k, v in spec.items()}}
        return replace(self, params=params, cogging=cog if cog.amplitude.any() else None)

    def with_dead_time(self, dead_time: Any) -> "Actuator":
        """This drive with a dead time (s, >= 0) between the applied command and the drive."""
        try:
            value = float(dead_time)
        except (TypeError, ValueError):
            value = float("nan")
        if not (np.isfinite(value) and value >= 0) or isinstance(dead_time, bool):
            raise ConfigError("actuator.dead_time", dead_time, "a time >= 0, s")
        return replace(self, params={**self.params, "dead_time": value}, dead_time=value)

    def with_gears(self, **spec: Any) -> "Actuator":
        """This drive with gears: :meth:`tdcac_arm.gears.Gears.create`'s keywords (gear_ratio
        defaults to a dc_motor's N, else 1); None where no joint has motor_inertia > 0."""
        spec = dict(spec)
        ratio = spec.pop("gear_ratio", self.params.get("gear_ratio", 1.0))
        g = Gears.create(self.n, gear_ratio=ratio, **spec)
        params = {**self.params, **g.to_params()}
        if self.kind != "dc_motor":  # a torque drive's N is the gears' alone
            if np.ndim(ratio) > 0 and (g.ratio[~g.active] != 1).any():
                raise ConfigError("actuator.gear_ratio", ratio, "1 on the rigid joints "
                                  "(motor_inertia = 0) of a torque drive: N is the gear "
                                  "model's; a scalar applies to the geared joints only")
            params["gear_ratio"] = np.where(g.active, g.ratio, 1.0).tolist()
        return replace(self, params=params, gears=g if g.active.any() else None)

    @classmethod
    def from_dict(cls, n: int, spec: dict, default_limit: np.ndarray) -> "Actuator":
        """Build from a robot TOML ``[actuator]`` table."""
        spec = dict(spec)
        kind = spec.pop("type", "torque")
        allowed = {"torque": {"limit", "unit"},
                   "dc_motor": {"torque_constant", "resistance", "back_emf", "gear_ratio",
                                "voltage_limit", "inductance", "current_limit",
                                "current_loop_bandwidth", "current_loop_period"}}
        if kind not in allowed:
            raise ConfigError("actuator.type", kind, "allowed: torque, dc_motor")
        unknown = sorted(set(spec) - allowed[kind] - set(_ANY_DRIVE_KEYS)
                         - ({"gear_ratio"} if kind == "torque" else set()))
        if unknown:
            raise ConfigError("actuator", unknown, f"unknown key(s) for a {kind} drive; "
                              f"allowed: {', '.join(sorted(allowed[kind] | set(_ANY_DRIVE_KEYS)))}")
        cogging = {k[len("cogging_"):]: spec.pop(k) for k in COGGING_KEYS if k in spec}
        gears = {k: spec.pop(k) for k in GEAR_KEYS if k in spec}
        if kind == "torque" and "gear_ratio" in spec:
            if "motor_inertia" not in gears:
                raise ConfigError("actuator.gear_ratio", spec["gear_ratio"], "on a torque drive "
                                  "only with motor_inertia (the gear model)")
            gears["gear_ratio"] = spec.pop("gear_ratio")
        dead_time = spec.pop("dead_time", None)
        if kind == "torque":
            act = cls.torque(n, spec.get("limit", default_limit), spec.get("unit", "N*m"))
        else:
            missing = sorted({"torque_constant", "resistance", "back_emf"} - set(spec))
            if missing:
                raise ConfigError("actuator", missing, "a dc_motor needs these keys")
            act = cls.dc_motor(n, **spec)
        if cogging:
            for key in ("amplitude", "period"):
                if key not in cogging:
                    raise ConfigError(f"actuator.cogging_{key}", None, "required with any "
                                      "cogging_* key (amplitude N*m or N, period rad or m)")
            act = act.with_cogging(**cogging)
        if gears:
            if "motor_inertia" not in gears:
                raise ConfigError("actuator.motor_inertia", None, "required with any gear key "
                                  f"({', '.join(sorted(gears))}): J_m, kg*m^2")
            act = act.with_gears(**gears)
        return act if dead_time is None else act.with_dead_time(dead_time)

    @property
    def n(self) -> int:
        """Number of joints driven."""
        return int(self.gain.shape[0])

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip the command to ``[-limit, limit]``."""
        return np.minimum(np.maximum(u, -self.limit), self.limit)

    def torque_of(self, u_applied: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Joint torque for an (already saturated) command at joint velocity ``qdot``."""
        return self.gain * u_applied - self.damping * qdot
