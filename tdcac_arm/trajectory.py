"""Reference trajectories q_d(t), qdot_d(t), qddot_d(t), vectorised over joints.

Bundled definitions live in trajectories/*.toml and are found by name; the keys of a
trajectory file (or a scenario's inline ``[trajectory]`` table) are :data:`TRAJECTORY_SCHEMA`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from ._data import bundled_names, data_dir
from ._params import call_with_keywords, per_joint, positive_float
from .errors import ConfigError, UnknownNameError
from .io import load_toml
from .schema import (JOINTS, MAX_JOINTS, NUMBER, STRING, Field, Schema, check_field,
                     file_integers, validate)

__all__ = ["Trajectory", "DecayingSine", "Quintic", "load_trajectory", "trajectory_from_dict",
           "check_within_limits", "check_below_nyquist", "TRAJECTORY_SCHEMA"]

_MAX_POSITION = 1e6  # rad or m: far beyond any joint range, still far from float overflow
_MAX_FREQUENCY = 1e6  # Hz
_MAX_DURATION = 1e7  # s (~116 days)


class Trajectory(Protocol):
    """Anything with ``n``, ``sample(t) -> (q_d, qdot_d, qddot_d)`` (rad or m, per s, per s^2)
    and ``to_dict()`` (its plain-data description, stored in result metadata)."""

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def max_frequency_hz(self) -> float:
        """Highest frequency of the reference, Hz (compared with the Nyquist frequency
        1/(2 L) of the controller period L)."""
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
    frequency_key: ClassVar[str] = "frequency_hz"  # the key that sets max_frequency_hz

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

    @property
    def max_frequency_hz(self) -> float:
        """The largest f over the joints, Hz (the envelope decays at the same rate w)."""
        return float(self.frequency_hz.max())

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
    frequency_key: ClassVar[str] = "duration"

    @classmethod
    def create(cls, n: int, start: Any, goal: Any, duration: Any) -> "Quintic":
        """Validated quintic for ``n`` joints: start and goal in rad or m, duration > 0 in s."""
        return cls(per_joint("trajectory.start", start, n), per_joint("trajectory.goal", goal, n),
                   positive_float("trajectory.duration", duration))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.start.shape[0])

    @property
    def max_frequency_hz(self) -> float:
        """1 / duration, Hz. The move is one smooth velocity bump of width T, i.e. half a
        period of a 1/(2T) Hz sine; its spectrum falls off fast above 1/T, a fair bound
        (so a move shorter than two controller periods is refused)."""
        return 1.0 / self.duration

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


def _position(name: str, doc: str, **kw: Any) -> Field:
    return Field(name, JOINTS, doc, "rad or m", lo=-_MAX_POSITION, hi=_MAX_POSITION, **kw)


TRAJECTORY_SCHEMA = Schema("trajectory", (
    Field("type", STRING, "kind of reference", required=True, choices=tuple(_TYPES)),
    Field("description", STRING, "free text, not used", allow_empty=True),
), tag="type", tag_what="trajectory type", variants={
    "decaying_sine": (
        _position("amplitude", "A of eq. 28: q_d = offset + A (1 - exp(-w t)) sin(w t)",
                  required=True),
        Field("frequency_hz", JOINTS, "f (w = 2 pi f); below the Nyquist frequency 1/(2 period)",
              "Hz", required=True, lo=0.0, lo_open=True, hi=_MAX_FREQUENCY),
        _position("offset", "centre, where the reference starts at rest", default=0.0),
    ),
    "quintic": (
        _position("start", "position at t = 0 (at rest)", required=True),
        _position("goal", "position from t = duration on (at rest)", required=True),
        Field("duration", NUMBER, "time of the move; longer than 2 periods", "s", required=True,
              lo=0.0, lo_open=True, hi=_MAX_DURATION),
    ),
})


def trajectory_from_dict(spec: dict, n: int) -> Trajectory:
    """Build a trajectory for ``n`` joints from a dict with a ``type`` key, checked against
    :data:`TRAJECTORY_SCHEMA` first (ConfigError / UnknownNameError naming ``trajectory.<key>``)."""
    n = _check_n(n)
    spec = validate(TRAJECTORY_SCHEMA, spec, "trajectory.")
    kind = spec.pop("type")
    spec.pop("description", None)
    return call_with_keywords(f"trajectory ({kind})", _TYPES[kind].create, n, spec)


def _check_n(n: Any) -> int:
    """The number of joints ``n``: an integer from 1 to MAX_JOINTS (ConfigError otherwise)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not (
            1 <= n <= MAX_JOINTS):
        raise ConfigError("n", n, f"the number of joints: an integer >= 1 and <= {MAX_JOINTS}")
    return int(n)


def load_trajectory(name: str | Path, n: int) -> Trajectory:
    """A bundled trajectory by name (trajectories/<name>.toml) or a TOML path."""
    n = _check_n(n)
    s = check_field(Field("trajectory", STRING, "name or path"), str(name) if isinstance(
        name, Path) else name, "trajectory")
    if s in bundled_names("trajectories"):
        path = data_dir("trajectories") / f"{s}.toml"
    elif s.endswith(".toml"):
        path = Path(s)
    else:
        raise UnknownNameError("trajectory", s, bundled_names("trajectories"))
    spec = load_toml(path, "trajectory file")
    with file_integers():
        validate(TRAJECTORY_SCHEMA, spec, "trajectory.")
    return trajectory_from_dict(spec, n)


def check_below_nyquist(traj: Any, period: float) -> None:
    """ConfigError unless the reference's ``max_frequency_hz`` is below the Nyquist frequency
    1/(2 L) of the controller period ``period`` (L, s): above it the sampled reference aliases
    (at f = 1/L every sample of a sine is the same while its velocity is not zero)."""
    f = getattr(traj, "max_frequency_hz", None)
    if f is None:
        return
    nyquist = 0.5 / period
    if not f < nyquist:
        key = getattr(traj, "frequency_key", "max_frequency_hz")
        value = getattr(traj, key, f)
        raise ConfigError(f"trajectory.{key}", value.tolist() if isinstance(value, np.ndarray)
                          else value, f"the reference's highest frequency {f:g} Hz must be below "
                          f"the Nyquist frequency 1/(2 L) = {nyquist:g} Hz of the controller "
                          f"period L = {period:g} s")


def check_within_limits(traj: Any, lower: np.ndarray, upper: np.ndarray, joint_names: list[str]) -> None:
    """Raise ConfigError if the trajectory's range leaves the joint limits."""
    if not hasattr(traj, "bounds"):
        return
    lo, hi = traj.bounds()
    for i, name in enumerate(joint_names):
        if lo[i] < lower[i] or hi[i] > upper[i]:
            raise ConfigError(f"trajectory on joint {name}", [float(lo[i]), float(hi[i])],
                              f"must stay inside the joint limits [{lower[i]:.4g}, {upper[i]:.4g}]")
