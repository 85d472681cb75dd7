"""The time-delay-estimation family: one TDE core, one extra term per variant.

Every controller here is decentralised (diagonal M_bar, per-joint gains) and, at
sample k, commands (eqs. 9-11, 15-19)

    H_hat_k = u_{k-1} - M_bar * qddot_{k-1}                      (TDE, eq. 9)
    u_k     = H_hat_k + M_bar * (qddot_d + K_D edot + K_P e + extra_k),

with e = q_d - q, u_{k-1} the *applied* (saturated) command and qddot_{k-1} the
second difference of the measured positions. The variants differ in ``extra``:

* TDC (eq. 11): 0.
* TDCAC (eqs. 18-19): eps_hat, the adaptive compensator. Eq. 18,
  d eps_hat/dt = gamma (e_ddot + K_D edot + K_P e), is integrated exactly over each
  sample with backward differences,
      eps_hat_k = eps_hat_{k-1} + gamma [(edot_k - edot_{k-1}) + K_D (e_k - e_{k-1}) + K_P L e_k],
  so eps_hat_k = gamma (edot_k - edot_0 + K_D (e_k - e_0) + K_P sum_j L e_j).
  gamma is the continuous-time gain in rad/s (the cut-off of eq. 22); a gain quoted
  "per sample" g corresponds to gamma = g / L.
* TDCSA (Chang & Park 2001): K sat(s / Phi), s = edot + K_D e + K_P int(e).
* TDC-IVF, ideal velocity feedback (Jin, Kang & Chang 2008): Gamma s on the same s.
  With e(0) = edot(0) = 0 it coincides with TDCAC for Gamma = gamma.

Units: M_bar in command units per acceleration (N*m*s^2/rad, or V*s^2/m for the
voltage-driven linear motor), K_D in 1/s, K_P in 1/s^2, gamma and Gamma in 1/s,
K in rad/s^2 (or m/s^2), Phi in rad/s (or m/s).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .._params import per_joint
from .base import Controller, Observation

__all__ = ["TDEController", "TDC", "TDCAC", "TDCSA", "TDCIVF"]


class TDEController(Controller):
    """The shared TDE core; ``extra`` is zero here (plain TDC)."""

    name: ClassVar[str] = "tdc"
    gain_names: ClassVar[tuple[str, ...]] = ("mbar", "kp", "kd")
    signal_names: ClassVar[tuple[str, ...]] = ("H_hat",)

    def __init__(self, n: int, *, mbar: Any, kp: Any = 100.0, kd: Any = 20.0) -> None:
        super().__init__(n)
        self.mbar = per_joint(f"{self.name}.mbar", mbar, n, min_value=0.0, strict=True)
        self.kp = per_joint(f"{self.name}.kp", kp, n, min_value=0.0)
        self.kd = per_joint(f"{self.name}.kd", kd, n, min_value=0.0)

    def update(self, obs: Observation) -> np.ndarray:
        """u_k = H_hat_k + M_bar (qddot_d + K_D edot + K_P e + extra_k); sets ``H_hat``."""
        e = obs.q_d - obs.q
        edot = obs.qdot_d - obs.qdot
        h_hat = obs.u_prev - self.mbar * obs.qddot_prev
        self.signals["H_hat"] = h_hat
        accel = obs.qddot_d + self.kd * edot + self.kp * e + self.extra(e, edot)
        return h_hat + self.mbar * accel

    def extra(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray | float:
        """Additional desired acceleration of the variant (rad/s^2 or m/s^2)."""
        return 0.0


class TDC(TDEController):
    """Time Delay Control, eq. 11 (eq. 26 for the voltage-driven motor)."""

    name = "tdc"


class _SlidingVariable(TDEController):
    """TDE core plus s = edot + K_D e + K_P int(e) (integral: rectangle rule, L e_k)."""

    def reset(self, period: float) -> None:
        """Run state: ``_int_e``, the running integral of e (rad*s or m*s), zero."""
        super().reset(period)
        self._int_e = np.zeros(self.n)

    def sliding_variable(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
        """Advance int(e) by one sample and return s (rad/s or m/s)."""
        self._int_e = self._int_e + self.period * e
        return edot + self.kd * e + self.kp * self._int_e


class TDCAC(TDEController):
    """TDC with Adaptive Compensator, eqs. 18-19; ``gamma`` in rad/s (>= 0)."""

    name = "tdcac"
    gain_names = (*TDEController.gain_names, "gamma")
    signal_names = ("H_hat", "eps_hat")

    def __init__(self, n: int, *, mbar: Any, kp: Any = 100.0, kd: Any = 20.0,
                 gamma: Any = 300.0) -> None:
        super().__init__(n, mbar=mbar, kp=kp, kd=kd)
        self.gamma = per_joint("tdcac.gamma", gamma, n, min_value=0.0)

    def reset(self, period: float) -> None:
        """Run state: ``_eps_hat`` (the compensator, rad/s^2 or m/s^2) zero, and ``_prev``,
        the previous sample's (e, edot), None until the first update."""
        super().reset(period)
        self._eps_hat = np.zeros(self.n)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None

    def extra(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
        """eps_hat_k (eq. 18 integrated over one sample); sets ``eps_hat``."""
        e_prev, edot_prev = self._prev if self._prev is not None else (e, edot)
        self._eps_hat = self._eps_hat + self.gamma * (
            (edot - edot_prev) + self.kd * (e - e_prev) + self.kp * self.period * e)
        self._prev = (e, edot)
        self.signals["eps_hat"] = self._eps_hat
        return self._eps_hat


class TDCSA(_SlidingVariable):
    """TDC with switching action K sat(s / Phi) (Chang & Park 2001)."""

    name = "tdcsa"
    gain_names = (*TDEController.gain_names, "K", "phi")

    def __init__(self, n: int, *, mbar: Any, kp: Any = 100.0, kd: Any = 20.0, K: Any = 1.0,
                 phi: Any = 0.01) -> None:
        super().__init__(n, mbar=mbar, kp=kp, kd=kd)
        self.K = per_joint("tdcsa.K", K, n, min_value=0.0)
        self.phi = per_joint("tdcsa.phi", phi, n, min_value=0.0, strict=True)

    def extra(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
        """K sat(s / Phi), rad/s^2 or m/s^2."""
        s = self.sliding_variable(e, edot)
        return self.K * np.clip(s / self.phi, -1.0, 1.0)


class TDCIVF(_SlidingVariable):
    """TDC with ideal velocity feedback Gamma s (Jin, Kang & Chang 2008)."""

    name = "tdc_ivf"
    gain_names = (*TDEController.gain_names, "Gamma")

    def __init__(self, n: int, *, mbar: Any, kp: Any = 100.0, kd: Any = 20.0,
                 Gamma: Any = 100.0) -> None:
        super().__init__(n, mbar=mbar, kp=kp, kd=kd)
        self.Gamma = per_joint("tdc_ivf.Gamma", Gamma, n, min_value=0.0)

    def extra(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
        """Gamma s, rad/s^2 or m/s^2."""
        return self.Gamma * self.sliding_variable(e, edot)
