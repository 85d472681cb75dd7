"""The display magnifications of a view and the colours of its tracking error.

Owns the colours and opacities of the reference and error ghosts, the magnification of
prismatic joints and of the tracking error, the error ghost's configurations, and the
colour scale and unit of the error tool path. :mod:`.scene` draws the copies with them.

Display magnifications (both are of the *displayed* configuration only):

* ``prismatic_scale`` ``s``: prismatic joints are often moved by a few millimetres,
  invisible next to a 0.4 m rail; every prismatic joint's displacement about its home is
  shown ``s`` times, ``q_shown = home + s (q - home)`` (revolute joints are never scaled);
  every copy of the robot (robot, reference, error ghost) is shown so.
* ``error_magnification`` ``k``: tracking errors of a few mrad or a fraction of a mm are
  invisible at true scale. The error ghost is the robot at ``q_ref + k (q - q_ref)``
  (:func:`magnified_error_configurations`): its distance from the reference ghost is ``k``
  times the true error. One ``k`` serves every run, so that runs compare at one scale:
  :func:`auto_error_magnification` maps the largest error of the runs that did not
  diverge to about 0.2 rad (revolute) or 2 cm as shown (prismatic), rounded down to 1, 2
  or 5 times a power of ten. The error tool path is coloured by the frame's largest joint
  error ``max_i |q_i - q_ref,i|`` (:func:`error_colors`, yellow = 0 to dark red = the same
  largest error), in mrad (revolute joints) or mm (prismatic joints).
"""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

__all__ = ["auto_prismatic_scale", "display_configurations", "magnified_error_configurations",
           "auto_error_magnification", "error_magnitude", "error_unit", "error_colors",
           "GHOST_RGB", "GHOST_OPACITY", "ERROR_RGB", "ERROR_OPACITY", "ERROR_COLORMAP",
           "REVOLUTE_ERROR_TARGET", "PRISMATIC_ERROR_TARGET", "MAX_ERROR_MAGNIFICATION"]

GHOST_RGB = (0.25, 0.55, 1.0)   # the reference ghost
GHOST_OPACITY = 0.35
ERROR_RGB = (0.85, 0.15, 0.8)   # the magnified error ghost
ERROR_OPACITY = 0.45
# the error tool path, from |error| = 0 to the largest error (ColorBrewer YlOrRd)
ERROR_COLORMAP = ((1.0, 1.0, 0.698), (0.996, 0.8, 0.361), (0.992, 0.553, 0.235),
                  (0.941, 0.231, 0.125), (0.741, 0.0, 0.149))
REVOLUTE_ERROR_TARGET = 0.2     # rad: the largest error, magnified, of a revolute joint
PRISMATIC_ERROR_TARGET = 0.02   # m as shown: the same for a prismatic joint
MAX_ERROR_MAGNIFICATION = 1e4   # beyond, the ghost would show encoder steps and noise


# --------------------------------------------------------------------------- configurations
def _prismatic(robot: Any) -> np.ndarray:
    return np.array([kind == "prismatic" for kind in robot.joint_kinds], bool)


def _nice(x: float) -> float:
    """Largest 1, 2 or 5 times a power of ten that is <= x (x > 0)."""
    k = math.floor(math.log10(x))
    return max(m * 10.0**k for m in (1.0, 2.0, 5.0) if m * 10.0**k <= x * (1 + 1e-12))


def auto_prismatic_scale(robot: Any, *trajectories: np.ndarray) -> float:
    """Display magnification of the prismatic joints (1 if none, or already visible).

    Args:
        robot: the :class:`~tdcac_arm.Robot` (its home pose and limits, m for prismatic).
        trajectories: joint positions, rad or m, each of shape (N, n) (or anything that
            reshapes to it).

    Returns:
        the dimensionless factor: the largest excursion ``|q - home|`` over
        ``trajectories`` is scaled to about half the distance from home to the nearer
        joint limit (0.1 m when the limits are infinite), rounded down to 1, 2 or 5 times
        a power of ten, never below 1.
    """
    mask = _prismatic(robot)
    if not mask.any():
        return 1.0
    home = np.asarray(robot.home, float)
    exc = 0.0
    for q in trajectories:
        q = np.asarray(q, float).reshape(-1, robot.n)
        d = np.abs(q[:, mask] - home[mask])
        d = d[np.isfinite(d)]
        if d.size:
            exc = max(exc, float(d.max()))
    if exc <= 0.0:
        return 1.0
    lo, hi = robot.lower[mask], robot.upper[mask]
    room = np.minimum(hi - home[mask], home[mask] - lo)
    room = np.where(np.isfinite(room) & (room > 0) & (room < 1e3), room, 0.1)  # unlimited
    raw = 0.5 * float(room.min()) / exc
    return 1.0 if raw <= 1.0 else _nice(raw)


def display_configurations(robot: Any, q: np.ndarray, prismatic_scale: float) -> np.ndarray:
    """Joint positions as displayed, rad or m: a copy of ``q`` (shape (..., n)) with every
    prismatic joint's displacement from home multiplied by the dimensionless
    ``prismatic_scale``."""
    q = np.array(q, float, copy=True)
    if prismatic_scale != 1.0:
        mask = _prismatic(robot)
        home = np.asarray(robot.home, float)
        q[..., mask] = home[mask] + prismatic_scale * (q[..., mask] - home[mask])
    return q


def magnified_error_configurations(q: np.ndarray, q_ref: np.ndarray,
                                   magnification: float) -> np.ndarray:
    """The error ghost's joint positions, rad or m: ``q_ref + k (q - q_ref)``.

    Args:
        q, q_ref: simulated and reference joint positions, rad or m, same shape (..., n).
        magnification: ``k``, dimensionless (1 = the simulated q itself).

    The result is then displayed like every copy, through :func:`display_configurations`.
    """
    q = np.asarray(q, float)
    q_ref = np.asarray(q_ref, float)
    return q_ref + float(magnification) * (q - q_ref)


def error_magnitude(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Largest joint error of each sample, ``max_i |q_i - q_ref,i|`` (rad or m), shape
    (...,) of q, q_ref (..., n)."""
    return np.abs(np.asarray(q, float) - np.asarray(q_ref, float)).max(axis=-1)


def auto_error_magnification(robot: Any, errors: Iterable[np.ndarray],
                             prismatic_scale: float = 1.0) -> float:
    """The error ghost's magnification ``k`` (see the module docstring).

    Args:
        robot: the :class:`~tdcac_arm.Robot` (which joints are prismatic).
        errors: tracking errors ``q - q_ref`` (rad or m), each of shape (..., n): one
            array per run (non-finite values are ignored).
        prismatic_scale: the display magnification of prismatic joints, dimensionless.

    Returns:
        the dimensionless ``k``: the largest ``|error|`` of each joint is shown as at most
        ``REVOLUTE_ERROR_TARGET`` rad (revolute) or ``PRISMATIC_ERROR_TARGET`` m after the
        prismatic display scale (prismatic), ``k`` rounded down to 1, 2 or 5 times a power
        of ten, between 1 (true scale: no error, or errors already visible) and
        ``MAX_ERROR_MAGNIFICATION``.
    """
    mask = _prismatic(robot)
    target = np.where(mask, PRISMATIC_ERROR_TARGET / float(prismatic_scale),
                      REVOLUTE_ERROR_TARGET)
    largest = np.zeros(robot.n)
    for e in errors:
        a = np.abs(np.asarray(e, float).reshape(-1, robot.n))
        a = np.where(np.isfinite(a), a, 0.0)
        if a.size:
            largest = np.maximum(largest, a.max(axis=0))
    moved = largest > 0
    if not moved.any():
        return 1.0
    raw = float(np.min(target[moved] / largest[moved]))
    return 1.0 if raw <= 1.0 else min(_nice(raw), MAX_ERROR_MAGNIFICATION)


def error_unit(robot: Any) -> tuple[str, float]:
    """Unit of the displayed error and the factor from SI to it: ``("mrad", 1e3)`` for a
    robot with revolute joints only, ``("mm", 1e3)`` with prismatic joints only,
    ``("mrad or mm", 1e3)`` for both kinds (each joint's error in its own unit)."""
    mask = _prismatic(robot)
    if mask.all():
        return "mm", 1e3
    return ("mrad or mm" if mask.any() else "mrad"), 1e3


def error_colors(values: np.ndarray, top: float) -> np.ndarray:
    """RGB in [0, 1] (float32, shape (..., 3)) of ``values`` (>= 0) on ``ERROR_COLORMAP``
    from 0 to ``top`` (same unit; above ``top``: the last colour; ``top`` <= 0: the first)."""
    v = np.asarray(values, float)
    x = np.clip(v / top, 0.0, 1.0) if top > 0 else np.zeros_like(v)
    x = np.where(np.isfinite(x), x, 1.0)
    stops = np.asarray(ERROR_COLORMAP, float)
    pos = np.linspace(0.0, 1.0, len(stops))
    rgb = np.stack([np.interp(x, pos, stops[:, c]) for c in range(3)], axis=-1)
    return rgb.astype(np.float32)
