"""Inverse kinematics of a frame: damped least squares on Pinocchio, and a whole path solved
before a run.

:func:`solve_pose` is Newton's method on the pose error e = (p_d - p, log3(R_d R^T)) (world
axes), dq = J^T (J J^T + lambda^2 I)^-1 e with J the frame Jacobian in LOCAL_WORLD_ALIGNED and
lambda^2 = |e|^2 / 2 + 1e-12 (the damping fades as the error vanishes, so the last steps are
Gauss-Newton: quadratic convergence; far from the target it keeps steps short). With
``orientation = "free"`` only the 3 position rows are used.

:func:`solve_path` samples a :class:`tdcac_arm.references.paths.ToolPath` on a grid of step
h, seeded from the robot's home and continued along the path (each solve starts from the
previous solution advanced by q' h + q'' h^2 / 2). At every node the joint velocity is
q' = J^+ x' and the acceleration q'' = J^+ (x'' - J' q') (J' q' from Pinocchio's classical
frame acceleration at zero joint acceleration): the exact derivatives of the IK solution for a
non-redundant arm (minimum-norm ones otherwise). A path is refused, naming the sample and its
time, where Newton does not reach the residual tolerance (out of the workspace) or where J's
conditioning sigma_min / sigma_max falls below ``min_conditioning`` (a singularity).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import ConfigError, UnknownNameError

__all__ = ["solve_pose", "solve_path", "PathSolution", "frame_id", "check_frame_can_follow",
           "RESIDUAL_TOLERANCE", "MIN_CONDITIONING"]

RESIDUAL_TOLERANCE = 1e-10  # m and rad: the Newton iteration stops below it
ACCEPT_RESIDUAL = 1e-7      # m and rad: a sample whose residual stays above it is refused
MIN_CONDITIONING = 1e-3     # sigma_min / sigma_max of J (m and rad rows) below it: singular
MAX_ITERATIONS = 200
SINGULAR_NEARBY = 2e-2      # conditioning where a failed solve is blamed on a singularity


def frame_id(robot: Any, frame: str) -> int:
    """The Pinocchio frame index of ``frame`` (UnknownNameError listing the frames)."""
    model = robot.model
    if not isinstance(frame, str) or not model.existFrame(frame):
        raise UnknownNameError(f"frame of robot {robot.name} (trajectory.frame)", str(frame),
                               [f.name for f in model.frames])
    return int(model.getFrameId(frame))


def _jacobian(robot: Any, data: Any, q: np.ndarray, fid: int, rows: slice) -> np.ndarray:
    """The frame Jacobian (LOCAL_WORLD_ALIGNED) rows ``rows`` as a 2-D array (6 x nv: Pinocchio
    hands a one-column matrix back as a vector)."""
    J = pin.computeFrameJacobian(robot.model, data, robot.configuration(q), fid,
                                 pin.LOCAL_WORLD_ALIGNED)
    return np.asarray(J, float).reshape(6, -1)[rows]


def check_frame_can_follow(robot: Any, fid: int, frame: str, free: bool) -> None:
    """ConfigError unless enough joints move ``frame`` for a path of it: 6 (position and
    orientation) or, with ``free``, 3 (position only); a fixed frame (the base) has none."""
    data = robot.model.createData()
    J = _jacobian(robot, data, np.asarray(robot.home, float), fid, slice(0, 6))
    moving = int((np.abs(J) > 1e-12).any(axis=0).sum())
    need = 3 if free else 6
    if moving < need:
        what = ("no joint moves it" if moving == 0 else "only 1 joint moves it" if moving == 1
                else f"only {moving} joints move it")
        raise ConfigError("trajectory.frame", frame, f"a frame the robot can steer along a path: "
                          f"{what}, and a path needs {need} (orientation "
                          f"{'free: position' if free else 'held: position and orientation'})"
                          + ("" if free else "; orientation = \"free\" needs 3"))


def _error(data: Any, fid: int, p: np.ndarray, R: np.ndarray, rows: slice) -> np.ndarray:
    M = data.oMf[fid]
    e = np.concatenate([p - M.translation, pin.log3(R @ M.rotation.T)])
    return e[rows]


def solve_pose(robot: Any, fid: int, p: np.ndarray, R: np.ndarray, q_seed: np.ndarray, *,
               data: Any = None, position_only: bool = False,
               tolerance: float = RESIDUAL_TOLERANCE) -> tuple[np.ndarray, float, int]:
    """Joint coordinates (rad or m) placing frame ``fid`` at position ``p`` (m, world) with
    rotation ``R`` from ``q_seed``: (q, residual |e| in m and rad, iterations)."""
    model = robot.model
    data = data or model.createData()
    rows = slice(0, 3) if position_only else slice(0, 6)
    q = np.array(q_seed, float)
    res, it = np.inf, 0
    for it in range(1, MAX_ITERATIONS + 1):
        pin.framesForwardKinematics(model, data, robot.configuration(q))
        e = _error(data, fid, p, R, rows)
        res = float(np.linalg.norm(e))
        if res < tolerance:
            break
        J = _jacobian(robot, data, q, fid, rows)
        lam2 = 0.5 * res * res + 1e-12
        q = q + J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), e)
    return q, res, it


@dataclass(frozen=True)
class PathSolution:
    """A path solved on a grid: times (N,) s; q, qd, qdd (N, n); the largest Newton residual
    (m, rad), the smallest Jacobian conditioning met, and Newton iterations in total."""

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    max_position_residual: float
    max_orientation_residual: float
    min_conditioning: float
    iterations: int


def _where(t: float, k: int) -> str:
    return f"at path sample {k} (t = {t:.6g} s)"


def solve_path(robot: Any, path: Any, step: float, *, q_home: np.ndarray | None = None,
               min_conditioning: float = MIN_CONDITIONING) -> PathSolution:
    """Solve ``path`` at t = 0, h, 2h, ... up to its duration (h = ``step`` s, the last node at
    the duration exactly); see the module docstring. ConfigError where the path leaves the
    workspace or comes near a singularity."""
    model = robot.model
    data = model.createData()
    fid = frame_id(robot, path.frame)
    check_frame_can_follow(robot, fid, path.frame, path.orientation == "free")
    home = np.array(robot.home if q_home is None else q_home, float)
    pin.framesForwardKinematics(model, data, robot.configuration(home))
    M0 = data.oMf[fid]
    count = max(2, int(np.ceil(path.duration / step - 1e-9)) + 1)
    t = np.linspace(0.0, path.duration, count)
    x = path.pose(t, np.array(M0.translation), np.array(M0.rotation))
    free = path.orientation == "free"
    rows = slice(0, 3) if free else slice(0, 6)
    n = robot.n
    Q, QD, QDD = np.empty((count, n)), np.empty((count, n)), np.empty((count, n))
    guess, worst_p, worst_r, worst_c, iters = home, 0.0, 0.0, np.inf, 0
    for k in range(count):
        q, res, it = solve_pose(robot, fid, x.p[k], x.R[k], guess, data=data, position_only=free)
        iters += it
        pin.framesForwardKinematics(model, data, robot.configuration(q))
        e = _error(data, fid, x.p[k], x.R[k], slice(0, 6))
        ep, er = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        J = _jacobian(robot, data, q, fid, rows)
        sv = np.linalg.svd(J, compute_uv=False)
        cond = float(sv[-1] / sv[0]) if len(sv) >= J.shape[0] and sv[0] > 0 else 0.0
        if ep > ACCEPT_RESIDUAL or (not free and er > ACCEPT_RESIDUAL):
            # near a singularity Newton stalls too: say which, by the conditioning reached
            why = (f"the closest configuration found is singular (sigma_min / sigma_max = "
                   f"{cond:.2g} < {SINGULAR_NEARBY:g}): the path leaves the workspace (the arm "
                   "is singular at its boundary) or crosses a singularity"
                   if cond < SINGULAR_NEARBY else "the path leaves the workspace")
            raise ConfigError(f"trajectory (frame {path.frame})", x.p[k].round(6).tolist(),
                              f"a pose the robot can reach: {_where(t[k], k)} inverse kinematics "
                              f"stops {ep * 1e3:.3g} mm / {er * 1e3:.3g} mrad away: {why}")
        if cond < min_conditioning:
            raise ConfigError(f"trajectory (frame {path.frame})", x.p[k].round(6).tolist(),
                              f"a path away from singularities: {_where(t[k], k)} the Jacobian's "
                              f"sigma_min / sigma_max is {cond:.2g} < {min_conditioning:g} (a "
                              "singular configuration)")
        xd = np.concatenate([x.dp[k], x.w[k]])[rows]
        qd = np.linalg.lstsq(J, xd, rcond=None)[0]
        pin.forwardKinematics(model, data, robot.configuration(q), qd, np.zeros(n))
        bias = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        xdd = np.concatenate([x.ddp[k], x.dw[k]])[rows] - bias.vector[rows]
        qdd = np.linalg.lstsq(J, xdd, rcond=None)[0]
        Q[k], QD[k], QDD[k] = q, qd, qdd
        worst_p, worst_r, worst_c = max(worst_p, ep), max(worst_r, er), min(worst_c, cond)
        if k + 1 < count:
            h = t[k + 1] - t[k]
            guess = q + qd * h + 0.5 * qdd * h * h
    return PathSolution(t, Q, QD, QDD, worst_p, 0.0 if free else worst_r, worst_c, iters)
