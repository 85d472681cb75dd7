"""Non-TDE references: decentralised PID and centralised computed torque."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from .._params import per_joint
from .base import Controller, Observation

__all__ = ["PID", "ComputedTorque"]


class PID(Controller):
    """Per-joint PID in command units with conditional-integration anti-windup.

    u = K_p e + K_i int(e) + K_d edot. The integrator is frozen on a joint while the
    previous command was clipped by the actuator (applied != requested) and the error
    would push it further into saturation.

    Gains: K_p in command units per rad (or m), K_i per rad*s, K_d per rad/s.
    """

    name = "pid"
    gain_names = ("kp", "ki", "kd")

    def __init__(self, n: int, *, kp: Any, ki: Any = 0.0, kd: Any = 0.0) -> None:
        super().__init__(n)
        self.kp = per_joint("pid.kp", kp, n, min_value=0.0)
        self.ki = per_joint("pid.ki", ki, n, min_value=0.0)
        self.kd = per_joint("pid.kd", kd, n, min_value=0.0)

    def reset(self, period: float) -> None:
        """Run state: ``_int_e``, the integral of e (rad*s or m*s), and ``_u_req``, the
        previous requested command (command units), both zero."""
        super().reset(period)
        self._int_e = np.zeros(self.n)
        self._u_req = np.zeros(self.n)

    def update(self, obs: Observation) -> np.ndarray:
        """u = K_p e + K_i int(e) + K_d edot, with conditional integration."""
        e = obs.q_d - obs.q
        clipped = obs.u_prev != self._u_req
        winding = clipped & (np.sign(e) == np.sign(self._u_req))
        self._int_e = np.where(winding, self._int_e, self._int_e + self.period * e)
        u = self.kp * e + self.ki * self._int_e + self.kd * (obs.qdot_d - obs.qdot)
        self._u_req = u
        return u


class ComputedTorque(Controller):
    """Centralised computed torque on the controller's own model (which may be wrong).

    tau = M_hat(q) (qddot_d + K_D edot + K_P e) + h_hat(q, qdot) [+ friction feedforward
    at qdot_d], converted to command units with the model's actuator
    (u = (tau + damping qdot) / gain).

    Args:
        model_robot: the Robot the controller believes in.
        friction_compensation: add the model's kinetic friction at the reference velocity.
    """

    name = "computed_torque"
    gain_names = ("kp", "kd")
    decentralised = False

    def __init__(self, n: int, *, model_robot: Any, kp: Any = 100.0, kd: Any = 20.0,
                 friction_compensation: bool = False) -> None:
        super().__init__(n)
        from ..errors import ConfigError

        if model_robot.n != n:
            raise ConfigError("computed_torque.model_robot", model_robot.n, f"needs {n} joints")
        self.robot = model_robot
        self._model = model_robot.model
        self._data = self._model.createData()
        self.kp = per_joint("computed_torque.kp", kp, n, min_value=0.0)
        self.kd = per_joint("computed_torque.kd", kd, n, min_value=0.0)
        self.friction_compensation = bool(friction_compensation)

    def update(self, obs: Observation) -> np.ndarray:
        """The drive command realising the model's torque for qddot_d + K_D edot + K_P e."""
        a_ref = obs.qddot_d + self.kd * (obs.qdot_d - obs.qdot) + self.kp * (obs.q_d - obs.q)
        tau = pin.rnea(self._model, self._data, self.robot.configuration(obs.q), obs.qdot, a_ref)
        if self.friction_compensation:
            tau = tau + self.robot.friction.kinetic(obs.qdot_d)
        act = self.robot.actuator
        return (tau + act.damping * obs.qdot) / act.gain

    def params(self) -> dict[str, Any]:
        """Gains plus the model's name and whether friction is compensated."""
        return {**super().params(), "model": self.robot.name,
                "friction_compensation": self.friction_compensation}
