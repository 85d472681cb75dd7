"""Reference trajectories q_d(t), qdot_d(t), qddot_d(t), vectorised over joints: the contract
(:class:`Trajectory`), eq. 28 and the quintic move here, the other kinds in
tdcac_arm.references (sine, chirp, waypoints, samples from a file) and tdcac_arm.task_space
(end-effector paths by inverse kinematics), every one in the registry :data:`KINDS`.

Bundled definitions live in trajectories/*.toml and are found by name; the keys of a
trajectory file (or a scenario's inline ``[trajectory]`` table) are :data:`TRAJECTORY_SCHEMA`
(docs/trajectories.md shows each kind).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from ._data import bundled_names, data_dir
from ._params import call_with_keywords, per_joint, positive_float
from .errors import ConfigError, UnknownNameError
from .io import load_toml
from .references.base import Trajectory, smoothstep
from .references.checks import check_below_nyquist, check_time_range, check_within_limits
from .references.paths import ORIENTATIONS, Circle, Line, PoseWaypoints
from .references.periodic import CHIRP_METHODS, Chirp, Sine
from .references.samples import Samples
from .references.waypoints import INTERPOLATIONS, Waypoints
from .schema import (JOINTS, MAX_JOINTS, NUMBER, NUMBERS, STRING, Field, Schema,
                     check_field, file_integers, validate)

__all__ = ["Trajectory", "DecayingSine", "Quintic", "Sine", "Chirp", "Waypoints", "Samples",
           "load_trajectory", "trajectory_from_dict", "check_within_limits", "check_below_nyquist",
           "check_time_range", "TRAJECTORY_SCHEMA", "KINDS", "TOOL_PATH_KINDS"]

_MAX_POSITION = 1e6  # rad or m: far beyond any joint range, still far from float overflow
_MAX_FREQUENCY = 1e6  # Hz
_MAX_DURATION = 1e7  # s (~116 days)


@dataclass(frozen=True)
class DecayingSine(Trajectory):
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
class Quintic(Trajectory):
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
        p, dp, ddp = smoothstep(t, self.duration)
        d = self.goal - self.start
        return self.start + d * p, d * dp, d * ddp

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Range reached over all time, rad or m."""
        return np.minimum(self.start, self.goal), np.maximum(self.start, self.goal)

    def to_dict(self) -> dict:
        """Plain data, as in a trajectory file."""
        return {"type": "quintic", "start": self.start.tolist(), "goal": self.goal.tolist(),
                "duration": self.duration}


def _position(name: str, doc: str, **kw: Any) -> Field:
    return Field(name, JOINTS, doc, "rad or m", lo=-_MAX_POSITION, hi=_MAX_POSITION, **kw)


def _frequency(name: str, doc: str) -> Field:
    return Field(name, JOINTS, doc + "; below the Nyquist frequency 1/(2 period)", "Hz",
                 required=True, lo=0.0, lo_open=True, hi=_MAX_FREQUENCY)


def _point3(name: str, doc: str, **kw: Any) -> Field:
    return Field(name, NUMBERS, doc, "m", size=3, lo=-_MAX_POSITION, hi=_MAX_POSITION, **kw)


_RAMP = Field("ramp", NUMBER, "start-up ramp: the reference is blended in from rest over this "
              "time (0: off; else longer than one period: it counts as 1 / (2 ramp) Hz in the "
              "Nyquist check); default: half a period of the starting frequency (a chirp's: "
              "at most sweep_time, at least half a period of its highest frequency)", "s",
              lo=0.0, hi=_MAX_DURATION)
_PATH_RAMP = Field("ramp", NUMBER, "time over which the speed rises at the start and falls at "
                   "the end (<= duration / 2; counts as 1 / (2 ramp) Hz in the Nyquist check); "
                   "default: half a turn, at most duration / 2 (circle), duration / 2 (line)",
                   "s", lo=0.0, lo_open=True, hi=_MAX_DURATION)
_DURATION = Field("duration", NUMBER, "time of the move; longer than 2 periods", "s",
                  required=True, lo=0.0, lo_open=True, hi=_MAX_DURATION)
_FRAME = Field("frame", STRING, "the robot frame that follows the path (e.g. tool0)",
               required=True)
_IK_STEP = Field("ik_step", NUMBER, "first grid step of the inverse kinematics (halved until "
                 "the interpolant is within 1e-8 m of the path)", "s", default=0.01, lo=1e-4,
                 hi=10.0)
_PHASE = Field("phase", JOINTS, "phase at t = 0", "rad", default=0.0, lo=-1e6, hi=1e6)
_TIMES = Field("times", NUMBERS, "waypoint times, increasing (the first is 0 for pose "
               "waypoints)", "s", required=True, lo=0.0, hi=_MAX_DURATION)

TRAJECTORY_SCHEMA = Schema("trajectory", (
    Field("type", STRING, "kind of reference (docs/trajectories.md)", required=True,
          choices=("decaying_sine", "quintic", "sine", "chirp", "waypoints", "samples", "line",
                   "circle", "pose_waypoints")),
    Field("description", STRING, "free text, not used", allow_empty=True),
), tag="type", tag_what="trajectory type", variants={
    "decaying_sine": (
        _position("amplitude", "A of eq. 28: q_d = offset + A (1 - exp(-w t)) sin(w t)",
                  required=True),
        _frequency("frequency_hz", "f (w = 2 pi f)"),
        _position("offset", "centre, where the reference starts at rest", default=0.0),
    ),
    "quintic": (
        _position("start", "position at t = 0 (at rest)", required=True),
        _position("goal", "position from t = duration on (at rest)", required=True),
        _DURATION,
    ),
    "sine": (
        _position("amplitude", "A: q_d = offset + A sin(2 pi f t + phase)", required=True),
        _frequency("frequency_hz", "f"), _PHASE,
        _position("offset", "centre of the sine", default=0.0), _RAMP,
    ),
    "chirp": (
        _position("amplitude", "A: q_d = offset + A sin(phi(t) + phase), phi' = 2 pi f(t)",
                  required=True),
        _frequency("frequency_start_hz", "f(0)"),
        _frequency("frequency_end_hz", "f(sweep_time), kept after it"),
        Field("sweep_time", NUMBER, "time T of the sweep from f(0) to f(T)", "s", required=True,
              lo=0.0, lo_open=True, hi=_MAX_DURATION),
        Field("method", STRING, "linear: f = f0 + (f1 - f0) t / T; logarithmic: f = f0 (f1 / "
              "f0)^(t / T)", default="linear", choices=CHIRP_METHODS),
        _PHASE, _position("offset", "centre of the chirp", default=0.0), _RAMP,
    ),
    "waypoints": (
        _TIMES,
        Field("positions", NUMBERS, "joint positions, one row of n values per waypoint after "
              "another (write one waypoint per line)", "rad or m", required=True,
              lo=-_MAX_POSITION, hi=_MAX_POSITION),
        Field("interpolation", STRING, "quintic_spline: one C4 spline, at rest at the ends; "
              "cubic_spline: C2, velocity zero at the ends; stops: rest-to-rest quintic per "
              "segment", default="quintic_spline", choices=INTERPOLATIONS),
    ),
    "samples": (
        Field("file", STRING, "CSV (header row; .csv.gz: gzip-compressed) or NPZ: time, "
              "<joint>, optional <joint>_vel, <joint>_acc, each column once; relative to the "
              "TOML file naming it", required=True),
    ),
    "line": (
        _FRAME, _point3("end", "end position in the world frame", required=True),
        _point3("start", "start position; default: the frame's position at the robot's home"),
        _DURATION, _PATH_RAMP,
        Field("orientation", STRING, "hold: the home orientation; free: position only",
              default="hold", choices=("hold", "free")), _IK_STEP,
    ),
    "circle": (
        _FRAME,
        Field("radius", NUMBER, "circle radius", "m", required=True, lo=0.0, lo_open=True,
              hi=1e3),
        Field("normal", NUMBERS, "plane normal (world frame; the circle turns positively about "
              "it)", size=3, required=True, lo=-1e6, hi=1e6),
        _point3("center", "centre; default: the frame's position at the robot's home"),
        Field("turns", NUMBER, "number of turns", required=True, lo=0.0, lo_open=True, hi=1e6),
        _DURATION, _PATH_RAMP,
        Field("orientation", STRING, "hold: the home orientation; free: position only",
              default="hold", choices=("hold", "free")), _IK_STEP,
    ),
    "pose_waypoints": (
        _FRAME,
        _TIMES,
        Field("positions", NUMBERS, "frame positions (world), x, y, z per waypoint after "
              "another", "m", required=True, lo=-_MAX_POSITION, hi=_MAX_POSITION),
        Field("rpy", NUMBERS, "orientations: roll, pitch, yaw (about fixed x, y, z) per "
              "waypoint after another; default: none (orientation held or free)", "rad",
              lo=-1e3, hi=1e3),
        Field("orientation", STRING, "slerp (with rpy), hold (home orientation) or free; "
              "default: slerp with rpy, else hold", choices=ORIENTATIONS), _IK_STEP,
    ),
})
TOOL_PATH_KINDS = ("line", "circle", "pose_waypoints")
_IK_CACHE: dict[str, Trajectory] = {}  # solved tool paths (immutable), per process


def _tool_path(path_of: Callable[[dict], Any]) -> Callable[..., Trajectory]:
    def build(n: int, spec: dict, robot: Any, base_dir: Path | None,
              period: float | None = None) -> Trajectory:
        if robot is None:
            raise ConfigError("trajectory.type", spec.get("frame"), "an end-effector path needs "
                              "the robot (trajectory_from_dict(..., robot=robot))")
        import json

        from .task_space import ToolPathTrajectory

        step = spec.pop("ik_step", None)
        # sweeps re-load the scenario for every run: solve each path on each robot once
        key = json.dumps([robot.describe(), robot.home.tolist(), spec, step], sort_keys=True,
                         default=str)
        traj = _IK_CACHE.get(key)
        if traj is None:
            path = path_of(spec)
            if period is not None:  # a path too fast for the controller: refused before the IK
                check_below_nyquist(path, period)
            traj = ToolPathTrajectory.solve(robot, path, step)
            if len(_IK_CACHE) >= 16:
                _IK_CACHE.pop(next(iter(_IK_CACHE)))
            _IK_CACHE[key] = traj
        if traj.n != n:
            raise ConfigError("trajectory joints", traj.n, f"{n} (the robot's joints)")
        return traj
    return build


def _rows(field: str, values: list, k: int, width: int) -> np.ndarray:
    """A flat list of k rows of ``width`` values as a (k, width) array."""
    if len(values) != k * width:
        raise ConfigError(field, f"{len(values)} values", f"{width} per waypoint: {k} x {width} "
                          f"= {k * width} values for the {k} times")
    return np.asarray(values, float).reshape(k, width)


def _samples(n: int, spec: dict, robot: Any, base_dir: Path | None,
             period: float | None = None) -> Trajectory:
    path = Path(spec["file"])
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    names = robot.joint_names if robot is not None else [f"q{i}" for i in range(n)]
    return Samples.load(path, names)


def _keywords(cls: Any) -> Callable[..., Trajectory]:
    def build(n: int, spec: dict, robot: Any, base_dir: Path | None,
              period: float | None = None) -> Trajectory:
        return call_with_keywords(f"trajectory ({spec.get('type')})", cls.create, n,
                                  {k: v for k, v in spec.items() if k != "type"})
    return build


# type -> builder(n, checked spec without "description", robot or None, folder of the file,
# period=controller period or None: what can be checked before the work, e.g. the IK)
KINDS: dict[str, Callable[..., Trajectory]] = {
    "decaying_sine": _keywords(DecayingSine), "quintic": _keywords(Quintic),
    "sine": _keywords(Sine), "chirp": _keywords(Chirp),
    "waypoints": lambda n, s, r, b, period=None: Waypoints.create(
        n, s["times"], _rows("trajectory.positions", s["positions"], len(s["times"]), n),
        s.get("interpolation", "quintic_spline")),
    "samples": _samples,
    "line": _tool_path(lambda s: Line.create(**{k: v for k, v in s.items() if k != "type"})),
    "circle": _tool_path(lambda s: Circle.create(**{k: v for k, v in s.items() if k != "type"})),
    "pose_waypoints": _tool_path(lambda s: PoseWaypoints.create(
        s["frame"], s["times"], _rows("trajectory.positions", s["positions"], len(s["times"]), 3),
        None if "rpy" not in s else _rows("trajectory.rpy", s["rpy"], len(s["times"]), 3),
        s.get("orientation"))),
}


def trajectory_from_dict(spec: dict, n: int, *, robot: Any = None,
                         base_dir: str | Path | None = None,
                         period: float | None = None) -> Trajectory:
    """Build a trajectory for ``n`` joints from a dict with a ``type`` key, checked against
    :data:`TRAJECTORY_SCHEMA` first (ConfigError / UnknownNameError naming ``trajectory.<key>``).

    ``robot`` is needed by end-effector paths (inverse kinematics) and names the columns of a
    samples file (without it: q0, q1, ...); ``base_dir`` is where a relative ``file`` is found
    (the folder of the TOML naming it; default: the current folder). With ``period`` (the
    controller period, s) an end-effector path is checked against the Nyquist frequency
    before its inverse kinematics is solved (otherwise :func:`check_below_nyquist` later)."""
    n = _check_n(n)
    spec = validate(TRAJECTORY_SCHEMA, spec, "trajectory.")
    spec.pop("description", None)
    return KINDS[spec["type"]](n, spec, robot, None if base_dir is None else Path(base_dir),
                               period=period)


def _check_n(n: Any) -> int:
    """The number of joints ``n``: an integer from 1 to MAX_JOINTS (ConfigError otherwise)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not (
            1 <= n <= MAX_JOINTS):
        raise ConfigError("n", n, f"the number of joints: an integer >= 1 and <= {MAX_JOINTS}")
    return int(n)


def load_trajectory(name: str | Path, n: int, *, robot: Any = None,
                    base_dir: str | Path | None = None, period: float | None = None) -> Trajectory:
    """A bundled trajectory by name (trajectories/<name>.toml) or a TOML path (a samples
    ``file`` in it is relative to its folder). A relative path is looked up in ``base_dir``
    first (a scenario's folder: a scenario names it relative to itself), then in the current
    folder; ``robot``, ``period``: see :func:`trajectory_from_dict`."""
    n = _check_n(n)
    s = check_field(Field("trajectory", STRING, "name or path"), str(name) if isinstance(
        name, Path) else name, "trajectory")
    if s in bundled_names("trajectories"):
        path = data_dir("trajectories") / f"{s}.toml"
    elif s.endswith(".toml"):
        path = Path(s)
        if not path.is_absolute() and base_dir is not None and (Path(base_dir) / path).is_file():
            path = Path(base_dir) / path
    else:
        raise UnknownNameError("trajectory", s, bundled_names("trajectories"))
    spec = load_toml(path, "trajectory file")
    with file_integers():
        validate(TRAJECTORY_SCHEMA, spec, "trajectory.")
    return trajectory_from_dict(spec, n, robot=robot, base_dir=path.parent, period=period)
