"""End-effector references and errors at the tool.

:class:`ToolPathTrajectory` is the joint reference of a tool path
(tdcac_arm.references.paths): the path is solved by tdcac_arm.ik on a grid before the run,
and between the nodes a quintic Hermite interpolant (scipy ``BPoly.from_derivatives``)
matches q, q' and q'' of every node, so the reference is C2 and exact at the nodes. The grid
step is halved (from ``step``, default 10 ms) until forward kinematics of the interpolant at
every interval's midpoint is within :data:`INTERPOLATION_TOLERANCE` of the path: the
reference then reproduces the path to well below 1e-6 m at any time, the controller's
included. After the path's end it holds its last configuration at rest.

:func:`tool_poses` and :func:`task_space_metrics` give a result's tool positions and its
errors at the tool (from the true joint positions by forward kinematics, against forward
kinematics of the reference).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import ConfigError
from .ik import PathSolution, frame_id, solve_path
from .references.base import Trajectory
from .references.paths import ToolPath

__all__ = ["ToolPathTrajectory", "tool_poses", "task_space_metrics", "INTERPOLATION_TOLERANCE",
           "DEFAULT_STEP"]

DEFAULT_STEP = 0.01  # s, the first IK grid step tried
INTERPOLATION_TOLERANCE = 1e-8  # m (and rad): FK of the interpolant vs the path at midpoints
MIN_STEP = 1e-4  # s: a path needing a finer grid is refused
MAX_NODES = 10**6  # IK grid nodes: ~10 min of Newton solves and ~0.3 GB; more is refused


@dataclass(frozen=True)
class ToolPathTrajectory(Trajectory):
    """The joint reference of ``path`` for ``robot`` (see the module docstring).

    Attributes:
        path: the tool path (its ``frame`` names the frame of the robot).
        solution: the IK on the grid; interpolation_error: FK error at the midpoints, m.
    """

    path: ToolPath
    solution: PathSolution
    interpolation_error: float
    _poly: Any = field(repr=False, compare=False)
    home_position: tuple[float, ...] | None = None  # m: the frame at the robot's home

    @classmethod
    def solve(cls, robot: Any, path: ToolPath, step: float | None = None) -> "ToolPathTrajectory":
        """Solve ``path`` on ``robot`` (IK seeded from its home) before any run."""
        from scipy.interpolate import BPoly

        h = DEFAULT_STEP if step is None else float(step)
        if not (np.isfinite(h) and h > 0):
            raise ConfigError("trajectory.ik_step", step, "a grid step > 0, s")
        h = min(h, path.duration / 2)
        fid = frame_id(robot, path.frame)
        while True:
            nodes = np.ceil(path.duration / h) + 1
            if nodes > MAX_NODES:  # before allocating: duration = 1e7 s would want 1e9 nodes
                raise ConfigError("trajectory.duration", path.duration, f"a path the inverse "
                                  f"kinematics can solve on a grid of {h:.3g} s in at most "
                                  f"{MAX_NODES:.0e} nodes (this needs {nodes:.3g}; each costs "
                                  "~0.5 ms): shorten the path or give a larger ik_step")
            sol = solve_path(robot, path, h)
            poly = BPoly.from_derivatives(sol.times, np.stack([sol.q, sol.qd, sol.qdd], axis=1))
            mid = 0.5 * (sol.times[1:] + sol.times[:-1])
            err = _path_error(robot, fid, path, mid, poly(mid))
            if err <= INTERPOLATION_TOLERANCE:
                home = tool_poses(robot, path.frame, np.asarray(robot.home, float))[0][0]
                return cls(path, sol, err, poly, tuple(float(x) for x in home))
            if h / 2 < MIN_STEP:  # the path, not the grid step, is the problem: say what is fast
                kind = path.to_dict().get("type", "path")
                raise ConfigError(f"trajectory ({kind}, frame {path.frame})", _timing(path),
                                  f"a path slow enough for the inverse kinematics: even on a grid "
                                  f"of {h:.3g} s the joint reference between the nodes is "
                                  f"{err:.3g} m / rad off the path (tolerance "
                                  f"{INTERPOLATION_TOLERANCE:g}); its highest frequency is "
                                  f"{path.max_frequency_hz:.4g} Hz: lengthen duration or ramp, "
                                  "or ask for fewer turns")
            h /= 2

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.solution.q.shape[1])

    @property
    def frame(self) -> str:
        """The path's frame."""
        return self.path.frame

    @property
    def task_space(self) -> ToolPath:
        """The tool path (the runner reports task-space metrics for it)."""
        return self.path

    @property
    def max_frequency_hz(self) -> float:
        """The path's highest frequency, Hz."""
        return self.path.max_frequency_hz

    @property
    def frequency_key(self) -> str:
        """The path's key that sets :attr:`max_frequency_hz` (duration, ramp, turns, times)."""
        return str(getattr(self.path, "frequency_key", "max_frequency_hz"))

    @property
    def ik_residual(self) -> dict:
        """Largest IK residual over the grid nodes (m, rad) and FK error of the interpolant at
        the midpoints (m), with the grid."""
        s = self.solution
        return {"solver": "damped least squares (tdcac_arm.ik)",
                "grid_step": float(s.times[1] - s.times[0]), "nodes": int(len(s.times)),
                "max_position_residual_m": s.max_position_residual,
                "max_orientation_residual_rad": s.max_orientation_residual,
                "max_interpolation_error_m": self.interpolation_error,
                "min_jacobian_conditioning": s.min_conditioning}

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s); after the path's end its last configuration at rest."""
        t = np.asarray(t, float)
        end = self.solution.times[-1]
        tc = np.clip(t, 0.0, end)
        flat = tc.reshape(-1)
        shape = tc.shape[:-1] + (self.n,) if tc.ndim else (self.n,)
        q, qd, qdd = (self._poly(flat, nu).reshape(shape) for nu in (0, 1, 2))
        moving = t < end
        return q, np.where(moving, qd, 0.0), np.where(moving, qdd, 0.0)

    def to_dict(self) -> dict:
        """The path as in a trajectory file, a default ``center`` (circle) or ``start`` (line)
        resolved to the frame's home position (so the record does not depend on the robot's
        home), plus ``ik`` (:attr:`ik_residual`)."""
        d = self.path.to_dict()
        key = {"circle": "center", "line": "start"}.get(d.get("type", ""))
        if key and key not in d and self.home_position is not None:
            d[key] = list(self.home_position)
        return {**d, "ik": self.ik_residual}


def _timing(path: ToolPath) -> dict:
    """The keys of ``path`` that set its speed (for messages)."""
    d = path.to_dict()
    return {k: d[k] for k in ("duration", "ramp", "turns", "radius", "times") if k in d}


def _path_error(robot: Any, fid: int, path: ToolPath, t: np.ndarray, q: np.ndarray) -> float:
    """Largest FK position (m) and, unless free, orientation (rad) error of q (N, n) vs path."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.configuration(robot.home))
    M0 = data.oMf[fid]
    x = path.pose(t, np.array(M0.translation), np.array(M0.rotation))
    P, R = tool_poses(robot, path.frame, q)
    err = np.linalg.norm(P - x.p, axis=1).max(initial=0.0)
    if path.orientation != "free":
        rot = max((float(np.linalg.norm(pin.log3(x.R[k] @ R[k].T))) for k in range(len(t))),
                  default=0.0)
        err = max(err, rot)
    return float(err)


def tool_poses(robot: Any, frame: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) m and rotations (N, 3, 3) of ``frame`` at joint positions q (N, n)."""
    model = robot.model
    data = model.createData()
    fid = frame_id(robot, frame)
    q = np.atleast_2d(np.asarray(q, float))
    P, R = np.empty((len(q), 3)), np.empty((len(q), 3, 3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, robot.configuration(qk))
        P[k], R[k] = data.oMf[fid].translation, data.oMf[fid].rotation
    return P, R


def task_space_metrics(result: Any, robot: Any, frame: str | None = None,
                       settle: float = 0.0) -> dict | None:
    """Errors at the tool of a run after ``settle`` s: ``{frame, max_position_error_mm,
    rms_position_error_mm, max_orientation_error_mrad, samples, settle}``, from forward
    kinematics of the true positions ``result.q`` against that of ``result.q_ref``; plus
    ``ik`` (the reference's IK residuals) when the result's trajectory records them.
    ``frame`` default: the result's trajectory's ``frame``; None when it has none (a joint
    reference). Values are None, with ``null_reason``, when no sample is after ``settle``."""
    meta = result.metadata.get("trajectory") if isinstance(result.metadata, dict) else None
    meta = meta if isinstance(meta, dict) else {}
    frame = frame or meta.get("frame")
    if not frame:
        return None
    if isinstance(settle, (bool, np.bool_)) or not isinstance(settle, (int, float, np.integer,
                                                                      np.floating)) or not (
            np.isfinite(settle) and settle >= 0):
        raise ConfigError("settle", settle, "a finite number of seconds >= 0")
    frame_id(robot, frame)  # UnknownNameError listing the robot's frames
    for what in ("q", "q_ref"):
        if np.shape(getattr(result, what)) != (len(result.t), robot.n):
            raise ConfigError(f"result.{what} shape", list(np.shape(getattr(result, what))),
                              f"({len(result.t)}, {robot.n}): a result of robot {robot.name}")
    keep = np.asarray(result.t) >= settle
    out: dict[str, Any] = {"frame": frame, "settle": float(settle), "samples": int(keep.sum())}
    ik = {"ik": meta["ik"]} if isinstance(meta.get("ik"), dict) else {}  # whatever the run did
    if not keep.any():
        return {**out, "max_position_error_mm": None, "rms_position_error_mm": None,
                "max_orientation_error_mrad": None, "null_reason": f"no sample after {settle:g} s"
                + (" (the run diverged before)" if getattr(result, "diverged", None) else ""),
                **ik}
    P, R = tool_poses(robot, frame, np.asarray(result.q)[keep])
    Pd, Rd = tool_poses(robot, frame, np.asarray(result.q_ref)[keep])
    d = np.linalg.norm(P - Pd, axis=1)
    rot = np.array([np.linalg.norm(pin.log3(Rd[k] @ R[k].T)) for k in range(len(R))])
    out.update(max_position_error_mm=float(d.max() * 1e3),
               rms_position_error_mm=float(np.sqrt(np.mean(d * d)) * 1e3),
               max_orientation_error_mrad=float(rot.max() * 1e3), **ik)
    return out
