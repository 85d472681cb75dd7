"""The Trajectory contract every reference implements, and what the kinds share: the quintic
smooth step, the start-up ramp (blend-in) and the time argument of ``sample``."""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["Trajectory", "smoothstep", "smoothstep_integral", "blend_in", "ramp_length",
           "ramp_frequency", "with_ramp_frequency", "start_state", "MAX_RAMP"]

MAX_RAMP = 1e7  # s (~116 days): the longest ramp, also of a default one (1 / (2 f) for tiny f)


class Trajectory(abc.ABC):
    """A reference q_d(t), qdot_d(t), qddot_d(t) for ``n`` joints (rad or m, per s, per s^2).

    Subclass it and implement :attr:`n` and :meth:`sample`; the rest has defaults:

    * :attr:`max_frequency_hz` (None: not checked against the controller's Nyquist frequency),
    * :meth:`to_dict` (stored in every result's metadata; default ``{"type": "custom",
      "class": "module.Class"}``),
    * :meth:`describe` (one line of text, from :meth:`to_dict`).

    Looked up when present (not defined here, so a class without them is still checked
    sample by sample): ``bounds() -> (lower, upper)`` the range reached over all time (then
    ``simulate`` checks the joint limits from it instead of sampling every controller time),
    ``frequency_key`` (the file key named when the Nyquist check fails), ``time_range``
    ((t0, t1), s: the times the reference is defined at; a run longer is refused) and
    ``task_space`` (a :class:`tdcac_arm.references.paths.ToolPath` for end-effector references:
    the runner then reports task-space metrics).

    ``simulate``, the batch executor of sweeps and the viewer use exactly this: ``n``,
    ``sample`` on arrays of times of shape (N, 1), ``to_dict`` and the optional members. A
    class that does not subclass this one but has ``n``, ``sample`` and ``to_dict`` works too.
    """

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @abc.abstractmethod
    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qdot_d, qddot_d) at time t (s); with t of shape (N, 1), arrays of shape (N, n)."""

    @property
    def max_frequency_hz(self) -> float | None:
        """Highest frequency of the reference, Hz (compared with the Nyquist frequency 1/(2 L)
        of the controller period L); None: unknown, not checked."""
        return None

    def to_dict(self) -> dict:
        """Plain-data description (JSON-serialisable) with a ``type`` key."""
        cls = type(self)
        return {"type": "custom", "class": f"{cls.__module__}.{cls.__qualname__}"}

    def describe(self) -> str:
        """One line: the type and its settings."""
        d = self.to_dict()
        rest = ", ".join(f"{k} = {v}" for k, v in d.items() if k != "type")
        return f"{d.get('type', 'custom')}: {rest}" if rest else str(d.get("type", "custom"))


def smoothstep(t: Any, T: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """w(t) = 10 s^3 - 15 s^4 + 6 s^5 with s = t / T clipped to [0, 1], and dw/dt, d2w/dt2:
    0 -> 1 over T (s, > 0 per element) with zero first and second derivatives at both ends."""
    s = np.clip(np.asarray(t, float) / T, 0.0, 1.0)
    inside = (s > 0) & (s < 1)
    w = 10 * s**3 - 15 * s**4 + 6 * s**5
    dw = np.where(inside, (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
    ddw = np.where(inside, (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
    return w, dw, ddw


def smoothstep_integral(t: Any, T: float) -> np.ndarray:
    """The integral of :func:`smoothstep` from 0 to t, s: T (2.5 s^4 - 3 s^5 + s^6) for
    s = t / T <= 1, then T / 2 + (t - T)."""
    t = np.asarray(t, float)
    s = np.clip(t / T, 0.0, 1.0)
    return np.where(t <= T, T * (2.5 * s**4 - 3 * s**5 + s**6), T / 2 + (t - T))


def blend_in(t: Any, T: float, ref: tuple[np.ndarray, np.ndarray, np.ndarray],
             start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The start-up ramp: q = r0 + w (r - r0) with w the smooth step over T s and r0 = r(0).

    At t = 0, q = r0 and qdot = qddot = 0 (the robot starts at rest there); from t = T on
    q, qdot and qddot are r's; C2 everywhere (w, w', w'' are continuous and w' = w'' = 0 at both ends).
    With T = 0 ``ref`` is returned unchanged."""
    if T <= 0:
        return ref
    q, qd, qdd = ref
    w, dw, ddw = smoothstep(t, T)
    d = q - start
    return start + w * d, dw * d + w * qd, ddw * d + 2 * dw * qd + w * qdd


def ramp_length(field: str, ramp: Any, start_frequency_hz: float) -> float:
    """The start-up ramp's length, s: ``ramp`` (>= 0; 0 turns it off) or, for None (the
    default), half a period of the reference's starting frequency, 1 / (2 f(0))."""
    if ramp is None:  # capped: a tiny frequency must not give a ramp whose square overflows
        return min(0.5 / float(start_frequency_hz), MAX_RAMP)
    if isinstance(ramp, (bool, np.bool_)) or not isinstance(ramp, (int, float, np.floating,
                                                                    np.integer)):
        raise ConfigError(field, ramp, "a number of seconds >= 0 (0: no ramp), or absent for "
                          "half a period of the starting frequency")
    if not (np.isfinite(ramp) and ramp >= 0):
        raise ConfigError(field, ramp, "a finite number of seconds >= 0 (0: no ramp)")
    return float(ramp)


def ramp_frequency(ramp: float) -> float:
    """The frequency a start-up ramp of ``ramp`` s counts as in the Nyquist check, Hz:
    1 / (2 ramp), the smooth step being about half a period of a sine of that frequency
    (so a default ramp, half a period of f, counts as f); 0 for no ramp."""
    return 0.5 / ramp if ramp > 0 else 0.0


def with_ramp_frequency(highest: float, ramp: float, key: str) -> tuple[float, str]:
    """(highest frequency, key setting it): the reference's own ``highest`` (Hz, set by
    ``key``) or its ramp's :func:`ramp_frequency` when that is higher (then key "ramp"); a
    ramp counting as ``highest`` up to rounding leaves ``key``."""
    fr = ramp_frequency(ramp)
    if fr > highest * (1 + 1e-9):
        return fr, "ramp"
    return highest, key


def start_state(traj: Any) -> tuple[np.ndarray, np.ndarray]:
    """(qdot_d(0), qddot_d(0)) of any trajectory, as float arrays of shape (n,)."""
    _, qd, qdd = traj.sample(np.zeros((1, 1)))
    return np.asarray(qd, float).reshape(-1), np.asarray(qdd, float).reshape(-1)
