"""Reference trajectories q_d(t), qdot_d(t), qddot_d(t), vectorised over joints.

Bundled definitions live in trajectories/*.toml and are found by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ._data import bundled_names, data_dir
from ._params import call_with_keywords, per_joint, positive_float
from .errors import ConfigError, UnknownNameError

__all__ = ["Trajectory", "DecayingSine", "Quintic", "load_trajectory", "trajectory_from_dict"]


class Trajectory(Protocol):
    """Anything with ``n``, ``sample(t) -> (q_d, qdot_d, qddot_d)`` (rad or m, per s, per s^2)
    and ``to_dict()`` (its plain-data description, stored in result metadata)."""

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); with an array of shape (N, 1), arrays of shape (N, n)."""
        ...

    def to_dict(self) -> dict:
        """Plain-data description (JSON-serialisable), with a ``type`` key."""
        ...


@dataclass(frozen=True)
class DecayingSine:
    """Eq. 28 per joint: q_d = offset + A (1 - exp(-w t)) sin(w t), w = 2 pi f.

    The paper's "omega_n = 0.25 Hz" is read as f = 0.25 Hz, i.e. w = pi/2 rad/s,
    used both in the envelope and in the sine. Starts at rest on the offset.

    Attributes:
        amplitude: A per joint, rad or m.
        frequency_hz: f per joint, Hz.
        offset: per joint, rad or m.
    """

    amplitude: np.ndarray
    frequency_hz: np.ndarray
    offset: np.ndarray

    @classmethod
    def create(cls, n: int, amplitude: Any, frequency_hz: Any, offset: Any = 0.0) -> "DecayingSine":
        """Validated eq. 28 for ``n`` joints (scalars broadcast); f > 0 in Hz."""
        return cls(per_joint("trajectory.amplitude", amplitude, n),
                   per_joint("trajectory.frequency_hz", frequency_hz, n, min_value=0.0, strict=True),
                   per_joint("trajectory.offset", offset, n))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.amplitude.shape[0])

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); see :class:`Trajectory`."""
        w = 2 * np.pi * self.frequency_hz
        e, s, c = np.exp(-w * t), np.sin(w * t), np.cos(w * t)
        a = self.amplitude
        q = self.offset + a * (1 - e) * s
        qd = a * w * (e * s + (1 - e) * c)
        qdd = a * w * w * (2 * e * c - s)
        return q, qd, qdd

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Range reached over all time (the envelope tends to |A|)."""
        r = np.abs(self.amplitude) * 1.0001
        return self.offset - r, self.offset + r

    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file."""
        return {"type": "decaying_sine", "amplitude": self.amplitude.tolist(),
                "frequency_hz": self.frequency_hz.tolist(), "offset": self.offset.tolist()}


@dataclass(frozen=True)
class Quintic:
    """Point-to-point quintic from ``start`` to ``goal`` in ``duration`` s, at rest at both ends,
    then holding ``goal``."""

    start: np.ndarray
    goal: np.ndarray
    duration: float

    @classmethod
    def create(cls, n: int, start: Any, goal: Any, duration: Any) -> "Quintic":
        """Validated quintic for ``n`` joints: start and goal in rad or m, duration > 0 in s."""
        return cls(per_joint("trajectory.start", start, n), per_joint("trajectory.goal", goal, n),
                   positive_float("trajectory.duration", duration))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.start.shape[0])

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); see :class:`Trajectory`."""
        T = self.duration
        s = np.clip(np.asarray(t, float) / T, 0.0, 1.0)
        inside = (s > 0) & (s < 1)
        d = self.goal - self.start
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = np.where(inside, (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
        ddp = np.where(inside, (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
        return self.start + d * p, d * dp, d * ddp

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Range reached over all time, rad or m."""
        return np.minimum(self.start, self.goal), np.maximum(self.start, self.goal)

    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file."""
        return {"type": "quintic", "start": self.start.tolist(), "goal": self.goal.tolist(),
                "duration": self.duration}


_TYPES: dict[str, Any] = {"decaying_sine": DecayingSine, "quintic": Quintic}


def trajectory_from_dict(spec: dict, n: int) -> Trajectory:
    """Build a trajectory for ``n`` joints from a dict with a ``type`` key."""
    spec = dict(spec)
    kind = spec.pop("type", None)
    spec.pop("description", None)
    if not isinstance(kind, str) or kind not in _TYPES:
        raise UnknownNameError("trajectory type", str(kind), _TYPES)
    return call_with_keywords(f"trajectory ({kind})", _TYPES[kind].create, n, spec)


def load_trajectory(name: str | Path, n: int) -> Trajectory:
    """A bundled trajectory by name (trajectories/<name>.toml) or a TOML path."""
    from .io import load_toml

    s = str(name)
    if s in bundled_names("trajectories"):
        path = data_dir("trajectories") / f"{s}.toml"
    elif s.endswith(".toml"):
        path = Path(s)
    else:
        raise UnknownNameError("trajectory", s, bundled_names("trajectories"))
    return trajectory_from_dict(load_toml(path, "trajectory file"), n)


def check_within_limits(traj: Any, lower: np.ndarray, upper: np.ndarray, joint_names: list[str]) -> None:
    """Raise ConfigError if the trajectory's range leaves the joint limits."""
    if not hasattr(traj, "bounds"):
        return
    lo, hi = traj.bounds()
    for i, name in enumerate(joint_names):
        if lo[i] < lower[i] or hi[i] > upper[i]:
            raise ConfigError(f"trajectory on joint {name}", [float(lo[i]), float(hi[i])],
                              f"must stay inside the joint limits [{lower[i]:.4g}, {upper[i]:.4g}]")
