"""Actuators: map a joint command (N*m, N or V) to a joint torque.

Every supported drive is affine in the command and the joint velocity,

    tau = gain * sat(u) - damping * qdot,

so one vectorised type covers them all:

* direct torque/force drive: gain = 1, damping = 0, limit = effort limit;
* voltage-driven DC motor with gear ratio N: tau = N K_T / R (u - K_E N qdot),
  i.e. gain = N K_T / R and damping = N^2 K_T K_E / R (back-EMF), limit = u_max.

The back-EMF term is a velocity damping, so the plant applies it implicitly
together with viscous friction (stable at any step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._params import per_joint
from .errors import ConfigError

__all__ = ["Actuator"]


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
    """

    kind: str
    gain: np.ndarray
    damping: np.ndarray
    limit: np.ndarray
    unit: str
    params: dict

    @classmethod
    def torque(cls, n: int, limit: Any = np.inf, unit: str = "N*m") -> "Actuator":
        """Direct torque (or force) drive with effort saturation ``|tau| <= limit``."""
        lim = per_joint("actuator.limit", limit, n, min_value=0.0, strict=True, allow_inf=True)
        return cls("torque", np.ones(n), np.zeros(n), lim, unit, {"limit": lim.tolist(),
                                                                   "unit": unit})

    @classmethod
    def dc_motor(cls, n: int, *, torque_constant: Any, resistance: Any, back_emf: Any,
                 gear_ratio: Any = 1.0, voltage_limit: Any = np.inf) -> "Actuator":
        """Voltage-driven DC motor: tau = N K_T / R (u - K_E N qdot), |u| <= voltage_limit.

        Args:
            torque_constant: K_T, N*m/A (N/A for a linear motor).
            resistance: R, ohm.
            back_emf: K_E, V*s/rad (V*s/m for a linear motor).
            gear_ratio: N (motor turns per joint turn), dimensionless.
            voltage_limit: u_max, V.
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
        return cls("dc_motor", gain, damping, lim, "V", params)

    @classmethod
    def from_dict(cls, n: int, spec: dict, default_limit: np.ndarray) -> "Actuator":
        """Build from a robot TOML ``[actuator]`` table."""
        spec = dict(spec)
        kind = spec.pop("type", "torque")
        allowed = {"torque": {"limit", "unit"},
                   "dc_motor": {"torque_constant", "resistance", "back_emf", "gear_ratio",
                                "voltage_limit"}}
        if kind not in allowed:
            raise ConfigError("actuator.type", kind, "allowed: torque, dc_motor")
        unknown = sorted(set(spec) - allowed[kind])
        if unknown:
            raise ConfigError("actuator", unknown, f"unknown key(s) for a {kind} drive; "
                              f"allowed: {', '.join(sorted(allowed[kind]))}")
        if kind == "torque":
            return cls.torque(n, spec.get("limit", default_limit), spec.get("unit", "N*m"))
        missing = sorted({"torque_constant", "resistance", "back_emf"} - set(spec))
        if missing:
            raise ConfigError("actuator", missing, "a dc_motor needs these keys")
        return cls.dc_motor(n, **spec)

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
