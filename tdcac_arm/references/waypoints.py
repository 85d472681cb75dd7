"""Joint waypoints: positions at given times joined C2, at rest at the first and last one."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._params import all_real, per_joint
from ..errors import ConfigError
from .base import Trajectory, smoothstep

__all__ = ["Waypoints", "INTERPOLATIONS"]

# quintic_spline: one quintic spline through every waypoint (C4), velocity and acceleration
#   zero at the first and last waypoint only;
# cubic_spline: a cubic spline (C2), velocity zero at the ends (acceleration not);
# stops: a rest-to-rest quintic per segment (C2: velocity and acceleration zero at every waypoint).
INTERPOLATIONS = ("quintic_spline", "cubic_spline", "stops")


@dataclass(frozen=True)
class Waypoints(Trajectory):
    """Joint positions ``positions[i]`` at ``times[i]`` (s, increasing), interpolated by
    ``interpolation`` (:data:`INTERPOLATIONS`); the first position is held before the
    first time, the last after the last time.

    Attributes:
        times: (k,) s, k >= 2, strictly increasing, >= 0.
        positions: (k, n) rad or m.
        interpolation: one of :data:`INTERPOLATIONS`.
        names: optional name per waypoint, for messages (default: its index).
    """

    times: np.ndarray
    positions: np.ndarray
    interpolation: str = "quintic_spline"
    names: tuple[str, ...] = ()
    _spline: Any = field(default=None, repr=False, compare=False)
    frequency_key: ClassVar[str] = "times"

    @classmethod
    def create(cls, n: int, times: Any, positions: Any, interpolation: str = "quintic_spline",
               names: tuple[str, ...] = ()) -> "Waypoints":
        """Validated waypoints for ``n`` joints: ``positions`` is (k, n) (or (k,) for n = 1)."""
        if not all_real(times) or np.ndim(times) != 1 or len(times) < 2:
            raise ConfigError("trajectory.times", times, "at least two waypoint times, s")
        t = np.array(times, float)
        label = list(names) or [str(i) for i in range(len(t))]
        if not np.isfinite(t).all() or t[0] < 0:
            raise ConfigError("trajectory.times", t.tolist(), "finite times >= 0, s")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ConfigError(f"trajectory.times[{label[i]}]", float(t[i]),
                              f"waypoint times must increase: > {t[i - 1]:g} s (the one "
                              "before)")
        if not all_real(positions):
            raise ConfigError("trajectory.positions", positions, "numbers, rad or m")
        p = np.array(positions, float)
        if p.ndim == 1 and n == 1:
            p = p[:, None]
        if p.shape != (len(t), n):
            raise ConfigError("trajectory.positions", list(p.shape), f"one position per joint ({n}) at "
                              f"each of the {len(t)} waypoints")
        for i, row in enumerate(p):
            per_joint(f"trajectory.positions[waypoint {label[i]}]", row, n)
        if interpolation not in INTERPOLATIONS:
            raise ConfigError("trajectory.interpolation", interpolation,
                              "one of: " + ", ".join(INTERPOLATIONS))
        return cls(t, p, interpolation, tuple(names), _build(t, p, interpolation))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.positions.shape[1])

    @property
    def max_frequency_hz(self) -> float:
        """1 / (shortest segment), Hz, as for a quintic move (a segment shorter than two
        controller periods is refused)."""
        return float(1.0 / np.diff(self.times).min())

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); see :class:`Trajectory`."""
        t = np.asarray(t, float)
        t0, t1 = self.times[0], self.times[-1]
        tc = np.clip(t, t0, t1)
        inside = ((t > t0) & (t < t1))
        if self.interpolation == "stops":
            q, qd, qdd = _stops(self.times, self.positions, tc)
        else:
            sp = self._spline
            flat = tc.reshape(-1)
            q, qd, qdd = (sp(flat, nu).reshape(tc.shape[:-1] + (self.n,)) if tc.ndim else
                          sp(float(tc), nu) for nu in (0, 1, 2))
        return q, np.where(inside, qd, 0.0), np.where(inside, qdd, 0.0)

    def to_dict(self) -> dict:
        """Plain data (times and positions as lists)."""
        return {"type": "waypoints", "times": self.times.tolist(),
                "positions": self.positions.tolist(), "interpolation": self.interpolation}


def _build(t: np.ndarray, p: np.ndarray, how: str) -> Any:
    """The scipy spline of ``how`` through (t, p), or None for "stops"."""
    from scipy.interpolate import CubicSpline, make_interp_spline

    if how == "quintic_spline":
        rest = [(1, np.zeros(p.shape[1])), (2, np.zeros(p.shape[1]))]
        return make_interp_spline(t, p, k=5, bc_type=(rest, rest))
    if how == "cubic_spline":
        return CubicSpline(t, p, bc_type="clamped")
    return None


def _stops(t: np.ndarray, p: np.ndarray, tc: np.ndarray) -> tuple[np.ndarray, ...]:
    """Rest-to-rest quintic per segment at times ``tc`` (clipped to the waypoints' span)."""
    i = np.clip(np.searchsorted(t, tc, side="right") - 1, 0, len(t) - 2)
    if tc.ndim:
        i = i[..., 0]
    T = (t[i + 1] - t[i])[..., None] if tc.ndim else t[i + 1] - t[i]
    start = t[i][..., None] if tc.ndim else t[i]
    w, dw, ddw = smoothstep(tc - start, T)
    d = p[i + 1] - p[i]
    return p[i] + w * d, dw * d, ddw * d
