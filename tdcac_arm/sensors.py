"""Joint sensors (encoder quantisation, noise, delay) and difference estimators.

What the controller sees at sample k (time t_k = k L):

* ``q_k``: the encoder reading ``res * round((q(t_{k-d}) + noise) / res)`` with an
  integer delay of ``d`` samples (``res = 0`` is an ideal sensor); for a continuous joint
  ``q`` is its multi-turn angle, which it reports as an absolute multi-turn encoder does
  (3.5 turns read 7 pi, to the nearest of its ``counts_per_rev``);
* ``qdot_k = (q_k - q_{k-1}) / L`` (backward difference);
* ``qddot_{k-1} = (q_k - 2 q_{k-1} + q_{k-2}) / L**2``, the second difference,
  i.e. the acceleration at the previous sample that the TDE pairs with the
  previous command ``tau_{k-1}`` (eq. 9 with L = one sample). It is exact for a
  quadratic q(t) and needs no sample beyond the current one.

Either estimate can be low-pass filtered (first order, cut-off in rad/s,
discretised exactly: ``y += (1 - exp(-w_c L)) (x - y)``). Before the first
sample the history holds ``q_0`` (the loop starts at rest).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._params import per_joint, positive_float
from .errors import ConfigError

__all__ = ["Encoder", "DifferenceEstimator", "MAX_DELAY"]

MAX_DELAY = 10**6  # samples (1000 s at 1 kHz); the delay line is a deque of that many readings
MIN_RESOLUTION = 1e-15  # rad or m: far below any encoder (2^48 counts/rev is 2e-14 rad)


@dataclass(frozen=True)
class Encoder:
    """Per-joint position sensor.

    Attributes:
        resolution: quantisation step, m or rad (0 = not quantised).
        noise_std: standard deviation of Gaussian noise added before quantising, m or rad.
        delay: measurement delay in whole controller samples (>= 0).
    """

    resolution: np.ndarray
    noise_std: np.ndarray
    delay: int = 0
    # derived once in __post_init__: read() runs every sample
    _noisy: bool = field(init=False, repr=False, compare=False)
    _quant: str = field(init=False, repr=False, compare=False)
    _inv_res: np.ndarray = field(init=False, repr=False, compare=False)

    @classmethod
    def create(cls, n: int, resolution: Any = 0.0, noise_std: Any = 0.0,
               delay: Any = 0) -> "Encoder":
        """Validated encoder: resolution and noise_std per joint (rad or m, scalars
        broadcast), delay in whole controller samples."""
        if isinstance(delay, bool) or not isinstance(delay, (int, float, np.integer)) \
                or not float(delay).is_integer() or not 0 <= delay <= MAX_DELAY:
            raise ConfigError("sensor.delay", delay, "an integer number of samples, 0 to "
                              f"{MAX_DELAY} (the delay line holds one reading per sample)")
        res = per_joint("sensor.resolution", resolution, n, min_value=0.0)
        if ((res > 0) & (res < MIN_RESOLUTION)).any():
            raise ConfigError("sensor.resolution", resolution, f"0 (ideal sensor) or >= "
                              f"{MIN_RESOLUTION:g} rad or m (1 / resolution must stay finite)")
        return cls(res, per_joint("sensor.noise_std", noise_std, n, min_value=0.0), int(delay))

    @classmethod
    def from_dict(cls, n: int, spec: dict) -> "Encoder":
        """From a robot file's [sensor] table: resolution (rad or m) or counts_per_rev,
        noise_std, delay; unknown keys are a ConfigError."""
        allowed = {"resolution", "counts_per_rev", "noise_std", "delay"}
        unknown = sorted(set(spec) - allowed)
        if unknown:
            raise ConfigError("sensor", unknown, f"unknown key(s); allowed: {', '.join(sorted(allowed))}")
        spec = dict(spec)
        if "counts_per_rev" in spec:
            if "resolution" in spec:
                raise ConfigError("sensor", "resolution and counts_per_rev", "give only one of them")
            cpr = per_joint("sensor.counts_per_rev", spec.pop("counts_per_rev"), n, min_value=0,
                            strict=True)
            if (cpr < 1).any():  # below one count per revolution is no encoder
                raise ConfigError("sensor.counts_per_rev", cpr.tolist(), "at least 1 count per "
                                  "revolution (or give resolution, rad or m)")
            spec["resolution"] = 2 * np.pi / cpr
        return cls.create(n, **spec)

    def __post_init__(self) -> None:
        res = self.resolution
        if ((res > 0) & (res < MIN_RESOLUTION)).any():
            raise ConfigError("sensor.resolution", res.tolist(), f"0 (ideal sensor) or >= "
                              f"{MIN_RESOLUTION:g} rad or m")
        object.__setattr__(self, "_noisy", bool(self.noise_std.any()))
        object.__setattr__(self, "_quant", "all" if (res > 0).all() else
                           "some" if res.any() else "none")
        object.__setattr__(self, "_inv_res", np.where(res > 0, 1.0 / np.where(res > 0, res, 1.0), 0.0))

    def read(self, q: np.ndarray, rng: Any) -> np.ndarray:
        """One reading of the true position ``q`` (noise, then rounding to the nearest
        count); always a new array. For a batch, ``q`` is (B, n) and ``rng`` a sequence of
        B generators, each drawing its run's noise as a single run would."""
        y = q
        if self._noisy:
            if rng is None:
                raise ConfigError("seed", None, "a noisy sensor needs a random generator")
            n = q.shape[-1]
            draw = (rng.standard_normal(n) if q.ndim == 1
                    else np.stack([g.standard_normal(n) for g in rng]))
            y = y + self.noise_std * draw
        return self.quantise(y) if self._quant != "none" else (y.copy() if y is q else y)

    def quantise(self, y: np.ndarray) -> np.ndarray:
        """Round to the nearest count (joints with resolution 0 pass through); new array."""
        if self._quant == "all":
            return np.rint(y * self._inv_res) * self.resolution
        if self._quant == "some":
            return np.where(self.resolution > 0, np.rint(y * self._inv_res) * self.resolution, y)
        return np.array(y, float)

    def to_dict(self) -> dict:
        """Plain data for metadata."""
        return {"resolution": self.resolution.tolist(), "noise_std": self.noise_std.tolist(),
                "delay": self.delay}


class DifferenceEstimator:
    """Backward-difference velocity and previous-sample acceleration from sampled positions."""

    def __init__(self, period: float, q0: np.ndarray, velocity_cutoff: float | None = None,
                 acceleration_cutoff: float | None = None) -> None:
        self.L = positive_float("L", period)
        self._velocity_alpha = self._alpha("estimator.velocity_cutoff", velocity_cutoff)
        self._acceleration_alpha = self._alpha("estimator.acceleration_cutoff", acceleration_cutoff)
        q0 = np.asarray(q0, float)
        self.q1 = q0.copy()  # q_{k-1}
        self.q2 = q0.copy()  # q_{k-2}
        self.qdot = np.zeros_like(q0)
        self.qddot_prev = np.zeros_like(q0)

    def _alpha(self, field: str, cutoff: float | None) -> float:
        if cutoff is None:
            return 1.0
        return 1.0 - float(np.exp(-positive_float(field, cutoff) * self.L))

    def update(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feed sample q_k; return (qdot_k, qddot_{k-1})."""
        inv = 1.0 / self.L
        v = (q - self.q1) * inv
        a = (q - 2.0 * self.q1 + self.q2) * (inv * inv)
        av, aa = self._velocity_alpha, self._acceleration_alpha
        self.qdot = v if av == 1.0 else self.qdot + av * (v - self.qdot)
        self.qddot_prev = a if aa == 1.0 else self.qddot_prev + aa * (a - self.qddot_prev)
        self.q2, self.q1 = self.q1, q
        return self.qdot, self.qddot_prev
