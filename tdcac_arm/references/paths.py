"""End-effector paths of a named frame: :class:`Line`, :class:`Circle`, :class:`PoseWaypoints`.

A path gives the desired pose of the frame and its derivatives, in the world frame:
position p (m), velocity p', acceleration p'', rotation R, angular velocity w and its rate
w' (rad/s, rad/s^2, world axes). Each moves from rest to rest over its ``duration`` and holds
its last pose afterwards. Line and circle follow the timing of :func:`rest_to_rest`: the
speed rises over ``ramp`` s (a smooth step), stays constant, and falls over the last
``ramp`` s. tdcac_arm.task_space turns a path into a joint reference by inverse kinematics.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._params import positive_float
from ..errors import ConfigError
from .base import ramp_length, smoothstep, smoothstep_integral, with_ramp_frequency

__all__ = ["ToolPath", "Line", "Circle", "PoseWaypoints", "PoseSamples", "rest_to_rest",
           "rotation_exp", "ORIENTATIONS"]

ORIENTATIONS = ("hold", "free", "slerp")  # slerp: pose waypoints with rpy only


@dataclass(frozen=True)
class PoseSamples:
    """Desired poses at N times: p, dp, ddp (N, 3) m, m/s, m/s^2; R (N, 3, 3); w, dw (N, 3)
    rad/s, rad/s^2 (world axes)."""

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    R: np.ndarray
    w: np.ndarray
    dw: np.ndarray


def rest_to_rest(t: np.ndarray, T: float, ramp: float) -> tuple[np.ndarray, ...]:
    """(s, s', s'') of a normalised move 0 -> 1 over T s: speed rising over ``ramp`` s by the
    quintic smooth step, constant, falling over the last ``ramp`` s (ramp <= T / 2; at T / 2
    there is no constant part). C2; s' = s'' = 0 at 0 and T; s = 1 after T."""
    t = np.clip(np.asarray(t, float), 0.0, T)
    late = t - (T - ramp)
    on = late > 0
    lc = np.where(on, late, 0.0)
    S = smoothstep_integral(t, ramp) - np.where(on, smoothstep_integral(lc, ramp), 0.0)
    g0, g1 = smoothstep(t, ramp), smoothstep(lc, ramp)
    span = T - ramp
    return (S / span, (g0[0] - np.where(on, g1[0], 0.0)) / span,
            (g0[1] - np.where(on, g1[1], 0.0)) / span)


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula for rotation vectors w (..., 3) rad -> rotation matrices (..., 3, 3)."""
    w = np.asarray(w, float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    small = th < 1e-8
    a = np.where(small, 1.0 - th**2 / 6, np.sin(th) / np.where(small, 1.0, th))
    b = np.where(small, 0.5 - th**2 / 24, (1 - np.cos(th)) / np.where(small, 1.0, th**2))
    return np.eye(3) + a * K + b * (K @ K)


def _vector3(field: str, value: Any, *, unit: bool = False) -> np.ndarray:
    v = np.asarray(value, float) if isinstance(value, (list, tuple, np.ndarray)) else None
    if v is None or v.shape != (3,) or not np.isfinite(v).all():
        raise ConfigError(field, value, "3 finite numbers (x, y, z in the world frame)")
    if unit:
        norm = np.linalg.norm(v)
        if norm < 1e-12:
            raise ConfigError(field, value, "a non-zero direction")
        v = v / norm
    return v


class ToolPath(abc.ABC):
    """A path of the frame ``frame``: :meth:`pose` at times t given the frame's home pose
    (``home_p`` m, ``home_R``), used where the path leaves a value to the home pose."""

    frame: str
    orientation: str
    duration: float

    @abc.abstractmethod
    def pose(self, t: np.ndarray, home_p: np.ndarray, home_R: np.ndarray) -> PoseSamples:
        """Desired poses at times t (N,) s."""

    @property
    @abc.abstractmethod
    def max_frequency_hz(self) -> float:
        """Highest frequency of the motion, Hz."""

    @abc.abstractmethod
    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file."""

    def _held(self, N: int, home_R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros((N, 3))
        return np.broadcast_to(home_R, (N, 3, 3)).copy(), z, z.copy()


def _orientation(value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ConfigError("trajectory.orientation", value, "one of: " + ", ".join(allowed))
    return value


@dataclass(frozen=True)
class Line(ToolPath):
    """From ``start`` (default: the frame's home position) to ``end`` (m, world) in
    ``duration`` s, orientation held at home's (or free)."""

    frame: str
    end: np.ndarray
    duration: float
    start: np.ndarray | None = None
    ramp: float = 0.0
    orientation: str = "hold"

    @classmethod
    def create(cls, frame: str, end: Any, duration: Any, start: Any = None, ramp: Any = None,
               orientation: str = "hold") -> "Line":
        """Validated line; ``ramp`` None: duration / 2 (a smooth step without constant speed)."""
        T = positive_float("trajectory.duration", duration)
        r = T / 2 if ramp is None else ramp_length("trajectory.ramp", ramp, 1.0)
        if not 0 < r <= T / 2:
            raise ConfigError("trajectory.ramp", ramp, f"> 0 and <= duration / 2 = {T / 2:g} s "
                              "(a line starts and ends at rest)")
        return cls(frame, _vector3("trajectory.end", end), T,
                   None if start is None else _vector3("trajectory.start", start), r,
                   _orientation(orientation, ("hold", "free")))

    @property
    def max_frequency_hz(self) -> float:
        """1 / duration, Hz (as a quintic move), or the ramp's 1 / (2 ramp) when higher."""
        return with_ramp_frequency(1.0 / self.duration, self.ramp, "duration")[0]

    @property
    def frequency_key(self) -> str:
        """The key that sets :attr:`max_frequency_hz`."""
        return with_ramp_frequency(1.0 / self.duration, self.ramp, "duration")[1]

    def pose(self, t: np.ndarray, home_p: np.ndarray, home_R: np.ndarray) -> PoseSamples:
        a = home_p if self.start is None else self.start
        s, ds, dds = (x[:, None] for x in rest_to_rest(t, self.duration, self.ramp))
        d = self.end - a
        return PoseSamples(a + s * d, ds * d, dds * d, *self._held(len(t), home_R))

    def to_dict(self) -> dict:
        return {"type": "line", "frame": self.frame, "end": self.end.tolist(),
                "duration": self.duration, "ramp": self.ramp, "orientation": self.orientation,
                **({} if self.start is None else {"start": self.start.tolist()})}


@dataclass(frozen=True)
class Circle(ToolPath):
    """``turns`` turns of radius ``radius`` (m) about ``center`` (default: the frame's home
    position) in the plane normal to ``normal``, in ``duration`` s, rest to rest, starting at
    center + radius u, u the unit component of world x normal to ``normal`` (world y if
    ``normal`` is along x); turning positively about ``normal``."""

    frame: str
    radius: float
    normal: np.ndarray
    turns: float
    duration: float
    center: np.ndarray | None = None
    ramp: float = 0.0
    orientation: str = "hold"

    @classmethod
    def create(cls, frame: str, radius: Any, normal: Any, turns: Any, duration: Any,
               center: Any = None, ramp: Any = None, orientation: str = "hold") -> "Circle":
        """Validated circle; ``ramp`` None: half a turn's time at the mean speed, at most
        duration / 2 (less than a turn)."""
        T = positive_float("trajectory.duration", duration)
        n_turns = positive_float("trajectory.turns", turns)
        r = (min(ramp_length("trajectory.ramp", None, n_turns / T), T / 2) if ramp is None
             else ramp_length("trajectory.ramp", ramp, n_turns / T))
        if not 0 < r <= T / 2:
            raise ConfigError("trajectory.ramp", ramp, f"> 0 and <= duration / 2 = {T / 2:g} s "
                              "(the circle starts and ends at rest)")
        return cls(frame, positive_float("trajectory.radius", radius),
                   _vector3("trajectory.normal", normal, unit=True), n_turns, T,
                   None if center is None else _vector3("trajectory.center", center), r,
                   _orientation(orientation, ("hold", "free")))

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, v): orthonormal in-plane axes, u x v = normal."""
        nrm = self.normal
        x = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = x - nrm * (x @ nrm)
        u /= np.linalg.norm(u)
        return u, np.cross(nrm, u)

    @property
    def max_frequency_hz(self) -> float:
        """Turns per second at the constant speed, Hz, or the ramp's 1 / (2 ramp) when higher."""
        return with_ramp_frequency(self.turns / (self.duration - self.ramp), self.ramp, "turns")[0]

    @property
    def frequency_key(self) -> str:
        """The key that sets :attr:`max_frequency_hz`."""
        return with_ramp_frequency(self.turns / (self.duration - self.ramp), self.ramp, "turns")[1]

    def pose(self, t: np.ndarray, home_p: np.ndarray, home_R: np.ndarray) -> PoseSamples:
        c = home_p if self.center is None else self.center
        s, ds, dds = rest_to_rest(t, self.duration, self.ramp)
        k = 2 * np.pi * self.turns
        th, dth, ddth = (k * x[:, None] for x in (s, ds, dds))
        u, v = self.axes()
        radial = np.cos(th) * u + np.sin(th) * v
        tangent = -np.sin(th) * u + np.cos(th) * v
        r = self.radius
        return PoseSamples(c + r * radial, r * dth * tangent,
                           r * ddth * tangent - r * dth**2 * radial, *self._held(len(t), home_R))

    def to_dict(self) -> dict:
        return {"type": "circle", "frame": self.frame, "radius": self.radius,
                "normal": self.normal.tolist(), "turns": self.turns, "duration": self.duration,
                "ramp": self.ramp, "orientation": self.orientation,
                **({} if self.center is None else {"center": self.center.tolist()})}


@dataclass(frozen=True)
class PoseWaypoints(ToolPath):
    """Poses at times (s, increasing, the first 0), joined rest to rest: per segment the
    position moves on a straight line and the orientation by SLERP (the rotation about the
    fixed axis of R_a^T R_b), both timed by the quintic smooth step. ``rotations`` None:
    orientation held at home's ("hold") or left free ("free")."""

    frame: str
    times: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray | None = None
    orientation: str = "hold"

    @classmethod
    def create(cls, frame: str, times: Any, positions: Any, rpy: Any = None,
               orientation: str | None = None) -> "PoseWaypoints":
        """Validated pose waypoints: ``times`` (k,) s increasing from 0; ``positions`` (k, 3) m
        (world); ``rpy`` (k, 3) roll, pitch, yaw about fixed x, y, z (rad) or None;
        ``orientation`` default: "slerp" with rpy, else "hold"."""
        t = np.asarray(times, float)
        if t.ndim != 1 or len(t) < 2 or t[0] != 0 or not np.isfinite(t).all() or (
                np.diff(t) <= 0).any():
            raise ConfigError("trajectory.times", np.asarray(times).tolist(), "at least two "
                              "waypoint times, increasing from 0 s")
        pos = np.array([_vector3(f"trajectory.positions[{k}]", p)
                        for k, p in enumerate(np.asarray(positions, float))])
        if pos.shape != (len(t), 3):
            raise ConfigError("trajectory.positions", list(pos.shape), f"x, y, z at each of the "
                              f"{len(t)} waypoints")
        rot = None
        if rpy is not None:
            import pinocchio as pin

            angles = np.asarray(rpy, float)
            if angles.shape != (len(t), 3):
                raise ConfigError("trajectory.rpy", list(angles.shape), f"roll, pitch, yaw at "
                                  f"each of the {len(t)} waypoints")
            rot = np.array([pin.rpy.rpyToMatrix(*_vector3(f"trajectory.rpy[{k}]", a))
                            for k, a in enumerate(angles)])
        mode = orientation or ("slerp" if rot is not None else "hold")
        allowed = ("slerp", "free") if rot is not None else ("hold", "free")
        return cls(frame, t, pos, rot, _orientation(mode, allowed))

    @property
    def duration(self) -> float:  # type: ignore[override]
        return float(self.times[-1])

    @property
    def max_frequency_hz(self) -> float:
        """1 / (shortest segment), Hz."""
        return float(1.0 / np.diff(self.times).min())

    frequency_key = "times"  # the key that sets max_frequency_hz

    def pose(self, t: np.ndarray, home_p: np.ndarray, home_R: np.ndarray) -> PoseSamples:
        tc = np.clip(np.asarray(t, float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.times, tc, side="right") - 1, 0, len(self.times) - 2)
        T = self.times[i + 1] - self.times[i]
        w, dw, ddw = (x[:, None] for x in smoothstep(tc - self.times[i], T))
        d = self.positions[i + 1] - self.positions[i]
        p, dp, ddp = self.positions[i] + w * d, dw * d, ddw * d
        if self.rotations is None:
            return PoseSamples(p, dp, ddp, *self._held(len(t), home_R))
        import pinocchio as pin

        Ra = self.rotations[i]
        axis = np.array([pin.log3(self.rotations[j].T @ self.rotations[j + 1])
                         for j in range(len(self.times) - 1)])[i]  # body axis per segment
        R = Ra @ rotation_exp(w * axis)
        world = np.einsum("nij,nj->ni", Ra, axis)  # the axis is fixed: same in body and world
        return PoseSamples(p, dp, ddp, R, dw * world, ddw * world)

    def to_dict(self) -> dict:
        d: dict = {"type": "pose_waypoints", "frame": self.frame, "times": self.times.tolist(),
                   "positions": self.positions.tolist(), "orientation": self.orientation}
        if self.rotations is not None:
            import pinocchio as pin

            d["rpy"] = [pin.rpy.matrixToRpy(R).tolist() for R in self.rotations]
        return d
