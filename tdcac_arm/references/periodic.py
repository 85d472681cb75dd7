"""Periodic joint references: :class:`Sine` and :class:`Chirp` (linear or logarithmic sweep),
each with the start-up ramp of :func:`.base.blend_in` on by default."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._params import per_joint, positive_float
from ..errors import ConfigError
from .base import Trajectory, blend_in, ramp_length, with_ramp_frequency

__all__ = ["Sine", "Chirp"]


class _Oscillation(Trajectory):
    """offset + amplitude sin(angle(t) + phase), blended in over ``ramp`` s: what Sine and
    Chirp share (each gives :meth:`raw`, its closed form without the ramp, and the fields
    ``amplitude``, ``phase``, ``offset`` per joint and ``ramp``)."""

    amplitude: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    ramp: float

    def raw(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); see :class:`Trajectory`."""
        return blend_in(t, self.ramp, self.raw(t), self.offset + self.amplitude * np.sin(self.phase))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Range reached over all time (the ramp blends between r(0) and r: inside it)."""
        r = np.abs(self.amplitude) * 1.0001
        return self.offset - r, self.offset + r


@dataclass(frozen=True)
class Sine(_Oscillation):
    """q_d = offset + A sin(2 pi f t + phase) per joint, blended in over ``ramp`` s.

    Attributes:
        amplitude: A per joint, rad or m.
        frequency_hz: f per joint, Hz (> 0).
        phase: per joint, rad.
        offset: per joint, rad or m.
        ramp: start-up ramp length, s (0: none; the reference then starts moving at t = 0).
    """

    amplitude: np.ndarray
    frequency_hz: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    ramp: float

    @classmethod
    def create(cls, n: int, amplitude: Any, frequency_hz: Any, phase: Any = 0.0,
               offset: Any = 0.0, ramp: Any = None) -> "Sine":
        """Validated sine for ``n`` joints (scalars broadcast). ``ramp`` None: half a period of
        the lowest frequency, 1 / (2 min f)."""
        f = per_joint("trajectory.frequency_hz", frequency_hz, n, min_value=0.0, strict=True)
        return cls(per_joint("trajectory.amplitude", amplitude, n), f,
                   per_joint("trajectory.phase", phase, n), per_joint("trajectory.offset", offset, n),
                   ramp_length("trajectory.ramp", ramp, float(f.min())))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.amplitude.shape[0])

    @property
    def max_frequency_hz(self) -> float:
        """The largest f over the joints, Hz, or the ramp's 1 / (2 ramp) when higher (a ramp
        shorter than a controller period would start the sine almost with a jump)."""
        return with_ramp_frequency(float(self.frequency_hz.max()), self.ramp, "frequency_hz")[0]

    @property
    def frequency_key(self) -> str:
        """The key that sets :attr:`max_frequency_hz` (named when the Nyquist check fails)."""
        return with_ramp_frequency(float(self.frequency_hz.max()), self.ramp, "frequency_hz")[1]

    def raw(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The sine without the ramp, closed form."""
        w = 2 * np.pi * self.frequency_hz
        arg = w * np.asarray(t, float) + self.phase
        s, c = np.sin(arg), np.cos(arg)
        a = self.amplitude
        return self.offset + a * s, a * w * c, -a * w * w * s

    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file (``ramp`` as used, s)."""
        return {"type": "sine", "amplitude": self.amplitude.tolist(),
                "frequency_hz": self.frequency_hz.tolist(), "phase": self.phase.tolist(),
                "offset": self.offset.tolist(), "ramp": self.ramp}


CHIRP_METHODS = ("linear", "logarithmic")


@dataclass(frozen=True)
class Chirp(_Oscillation):
    """q_d = offset + A sin(phi(t) + phase), phi = 2 pi int_0^t f, with the instantaneous
    frequency f sweeping from f0 to f1 over ``sweep_time`` s: linearly, f = f0 + (f1 - f0) t / T,
    or logarithmically, f = f0 (f1 / f0)^(t / T); after T it stays f1 (phase continuous).
    Blended in over ``ramp`` s.

    Attributes:
        amplitude, offset: per joint, rad or m.
        f0, f1: start and end frequency per joint, Hz (> 0).
        sweep_time: T, s.
        method: "linear" or "logarithmic".
        phase: per joint, rad.
        ramp: start-up ramp length, s.
    """

    amplitude: np.ndarray
    f0: np.ndarray
    f1: np.ndarray
    sweep_time: float
    method: str
    phase: np.ndarray
    offset: np.ndarray
    ramp: float

    @classmethod
    def create(cls, n: int, amplitude: Any, frequency_start_hz: Any, frequency_end_hz: Any,
               sweep_time: Any, method: str = "linear", phase: Any = 0.0, offset: Any = 0.0,
               ramp: Any = None) -> "Chirp":
        """Validated chirp for ``n`` joints. ``ramp`` None: half a period of the lowest start
        frequency, at most ``sweep_time`` but at least half a period of the highest
        frequency (a sweep shorter than that would start the chirp almost with a jump)."""
        f0 = per_joint("trajectory.frequency_start_hz", frequency_start_hz, n, min_value=0.0,
                       strict=True)
        f1 = per_joint("trajectory.frequency_end_hz", frequency_end_hz, n, min_value=0.0,
                       strict=True)
        if method not in CHIRP_METHODS:
            raise ConfigError("trajectory.method", method, "one of: " + ", ".join(CHIRP_METHODS))
        T = positive_float("trajectory.sweep_time", sweep_time)
        ramp_s = ramp_length("trajectory.ramp", ramp, float(f0.min()))
        return cls(per_joint("trajectory.amplitude", amplitude, n), f0, f1, T, method,
                   per_joint("trajectory.phase", phase, n), per_joint("trajectory.offset", offset, n),
                   min(ramp_s, max(T, 0.5 / float(max(f0.max(), f1.max()))))
                   if ramp is None else ramp_s)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.amplitude.shape[0])

    @property
    def frequency_start_hz(self) -> np.ndarray:
        """f0 per joint, Hz (named by the Nyquist check when it is the highest)."""
        return self.f0

    @property
    def frequency_end_hz(self) -> np.ndarray:
        """f1 per joint, Hz (named by the Nyquist check when it is the highest)."""
        return self.f1

    def _highest(self) -> tuple[float, str]:
        f0, f1 = float(self.f0.max()), float(self.f1.max())
        key = "frequency_start_hz" if f0 > f1 else "frequency_end_hz"  # a downward sweep: f0
        return with_ramp_frequency(max(f0, f1), self.ramp, key)

    @property
    def max_frequency_hz(self) -> float:
        """The largest of f0 and f1 over the joints, Hz, or the ramp's 1 / (2 ramp) when higher."""
        return self._highest()[0]

    @property
    def frequency_key(self) -> str:
        """The key that sets :attr:`max_frequency_hz` (named when the Nyquist check fails)."""
        return self._highest()[1]

    def frequency(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi(t), f(t), df/dt): the phase without ``phase`` (rad), the instantaneous
        frequency (Hz) and its rate (Hz/s) at t (s)."""
        t = np.asarray(t, float)
        T, f0, f1 = self.sweep_time, self.f0, self.f1
        tc = np.minimum(t, T)
        after = t > T
        if self.method == "linear":
            rate = (f1 - f0) / T
            f = f0 + rate * tc
            cycles = f0 * tc + 0.5 * rate * tc**2
            dfdt = np.where(after, 0.0, rate)
        else:
            lnk = np.log(f1 / f0)
            safe = np.where(lnk == 0, 1.0, lnk)
            f = f0 * np.exp(lnk * tc / T)
            cycles = np.where(lnk == 0, f0 * tc, f0 * T * np.expm1(lnk * tc / T) / safe)
            dfdt = np.where(after, 0.0, f * lnk / T)
        cycles = cycles + np.where(after, f1 * (t - T), 0.0)
        return 2 * np.pi * cycles, f, dfdt

    def raw(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The chirp without the ramp, closed form."""
        phi, f, dfdt = self.frequency(t)
        arg = phi + self.phase
        s, c = np.sin(arg), np.cos(arg)
        a, w = self.amplitude, 2 * np.pi * f
        return self.offset + a * s, a * w * c, a * (2 * np.pi * dfdt * c - w * w * s)

    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file (``ramp`` as used, s)."""
        return {"type": "chirp", "amplitude": self.amplitude.tolist(),
                "frequency_start_hz": self.f0.tolist(), "frequency_end_hz": self.f1.tolist(),
                "sweep_time": self.sweep_time, "method": self.method,
                "phase": self.phase.tolist(), "offset": self.offset.tolist(), "ramp": self.ramp}
