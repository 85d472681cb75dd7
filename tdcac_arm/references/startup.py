"""Start-up of a run: the default ``settle`` from the error dynamics, and the transient a
reference that does not start at rest causes.

The TDE controllers impose e'' + K_D e' + K_P e = 0 (e = q_d - q). The robot starts at rest
on q_d(0); a reference starting with velocity v0 is the initial condition e(0) = 0,
e'(0) = v0, whose solution is v0 h(t) with h the impulse response of the error dynamics.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["time_constant", "default_settle", "startup_transient", "SETTLE_TIME_CONSTANTS",
           "TRANSIENT_WARN"]

SETTLE_TIME_CONSTANTS = 5.0  # e^-5 < 1 %: what is left of a start-up transient
TRANSIENT_WARN = 1e-6  # rad or m: a smaller expected transient is not warned about


def _roots(kp: float, kd: float) -> np.ndarray:
    return np.roots([1.0, kd, kp])


def time_constant(kp: Any, kd: Any) -> float:
    """The slowest time constant of s^2 + K_D s + K_P (s): 1 / min |Re(root)| over the joints;
    inf if a joint's error dynamics has no decay (K_P = 0 or K_D = 0)."""
    kp, kd = np.broadcast_arrays(np.atleast_1d(np.asarray(kp, float)),
                                 np.atleast_1d(np.asarray(kd, float)))
    slow = np.inf
    for p, d in zip(kp, kd):
        if p <= 0 or d <= 0:
            return float("inf")
        slow = min(slow, float(np.min(-_roots(p, d).real)))
    return 1.0 / slow if slow > 0 else float("inf")


def default_settle(gains: list[tuple[Any, Any]], duration: float) -> tuple[float, str]:
    """``settle`` when a scenario gives none: five time constants of the slowest error
    dynamics among ``gains`` ((K_P, K_D) per controller that has them), at most half the run;
    (value s, the sentence saying so). 0 with no such controller."""
    all_taus = [time_constant(kp, kd) for kp, kd in gains]
    taus = [t for t in all_taus if np.isfinite(t)]
    if not taus:
        why = ("their K_P, K_D error dynamics do not decay (K_P = 0 or K_D = 0 on a joint), so "
               "no settling time follows from them; set settle" if all_taus else
               "no controller with K_P, K_D error dynamics")
        return 0.0, f"settle = 0 s (default: {why})"
    tau = max(taus)
    value = min(SETTLE_TIME_CONSTANTS * tau, duration / 2)
    cap = " (capped at half the run)" if value < SETTLE_TIME_CONSTANTS * tau else ""
    return value, (f"settle = {value:.4g} s (default: {SETTLE_TIME_CONSTANTS:g} time constants "
                   f"tau = {tau:.4g} s of the K_P, K_D error dynamics{cap})")


def _impulse_peak(kp: float, kd: float) -> float:
    """max_t |h(t)| of h'' + kd h' + kp h = 0, h(0) = 0, h'(0) = 1 (s)."""
    r = _roots(kp, kd)
    if not np.isfinite(r).all() or np.min(-r.real) <= 0:
        return float("inf")
    if abs(r[0] - r[1]) < 1e-9 * max(1.0, abs(r[0])):  # critically damped: t e^(r t)
        return float(1.0 / (abs(r[0].real) * np.e))
    tau = 1.0 / np.min(-r.real)
    t = np.linspace(0.0, 10 * tau, 4001)
    h = ((np.exp(r[0] * t) - np.exp(r[1] * t)) / (r[0] - r[1])).real
    return float(np.abs(h).max())


def startup_transient(traj: Any, kp: Any, kd: Any) -> np.ndarray:
    """Expected peak |e| per joint (rad or m) from the reference's velocity at t = 0 under the
    error dynamics (K_P, K_D per joint): |qdot_d(0)| max_t |h(t)|."""
    from .base import start_state

    v0, _ = start_state(traj)
    kp, kd = np.broadcast_to(np.asarray(kp, float), v0.shape), np.broadcast_to(
        np.asarray(kd, float), v0.shape)
    moving = v0 != 0
    peak = np.array([_impulse_peak(p, d) if m and p > 0 and d > 0 else (np.inf if m else 0.0)
                     for p, d, m in zip(kp, kd, moving)])
    return np.where(moving, np.abs(v0) * np.where(moving, peak, 0.0), 0.0)
