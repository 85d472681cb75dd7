"""Desired and actual tool paths of runs with an end-effector reference: :func:`plot_tool_path`
(the path in its plane with the error magnified, and the tool position error over time).

The desired path is forward kinematics of ``q_ref``, the actual one of the true ``q``, for the
frame the reference names (``metadata["trajectory"]["frame"]``). Errors of a fraction of a
millimetre vanish on a 10 cm path, so the actual path is drawn as p_d + k (p - p_d) with the
magnification k stated in the legend (k = 1 when the error is already visible).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..result import Result
from .plots import _clean, _runs, figure_of, line_style, new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["tool_frame", "tool_paths", "plot_tool_path"]


def tool_frame(results: Result | Mapping[str, Result]) -> str | None:
    """The frame of the first run's end-effector reference, or None (a joint reference)."""
    first = next(iter(_runs(results).values()))
    traj = first.metadata.get("trajectory") if isinstance(first.metadata, dict) else None
    frame = traj.get("frame") if isinstance(traj, dict) else None
    return frame if isinstance(frame, str) and frame else None


def tool_paths(results: Result | Mapping[str, Result], robot: Any = None
               ) -> tuple[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """(frame, {name: (t s, desired positions (N, 3) m, actual positions (N, 3) m)}); the
    robot default: the one the first result records (tdcac_arm.exports.result_robot)."""
    from ..task_space import tool_poses

    runs = _runs(results)
    frame = tool_frame(runs)
    if frame is None:
        raise ValueError("the results have no end-effector reference (no trajectory frame)")
    if robot is None:
        from ..exports import result_robot

        robot = result_robot(next(iter(runs.values())))
    out = {}
    for name, r in runs.items():
        ok = np.isfinite(r.q).all(axis=1) & np.isfinite(r.q_ref).all(axis=1)
        out[name] = (r.t[ok], tool_poses(robot, frame, r.q_ref[ok])[0],
                     tool_poses(robot, frame, r.q[ok])[0])
    return frame, out


def _plane(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (of the bounding box in the plane) and the two principal in-plane directions
    (2, 3) of points P (N, 3)."""
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - c, full_matrices=False)
    uv = (P - c) @ vt[:2].T
    return c + 0.5 * (uv.min(axis=0) + uv.max(axis=0)) @ vt[:2], vt[:2]


def plot_tool_path(results: Result | Mapping[str, Result], robot: Any = None,
                   axes: Sequence[Axes] | None = None, magnification: float | None = None
                   ) -> Figure:
    """Left: the desired tool path (black, dashed) and each run's actual path (magnified
    error, see the module docstring) projected on the desired path's principal plane, mm.
    Right: |p - p_d| (mm) over t (s) per run. ``axes``: two axes to draw into, or None."""
    frame, paths = tool_paths(results, robot)
    if axes is None:
        fig = new_figure((9.0, 4.0))
        ax, ax2 = fig.subplots(1, 2)
        fig.suptitle(f"tool path of frame {frame}: desired and actual")
    else:
        ax, ax2 = axes
        fig = figure_of(ax)
    first = next(iter(paths.values()))
    c, basis = _plane(first[1])
    extent = float(np.ptp(first[1] @ basis.T, axis=0).max(initial=0.0)) or 1.0
    worst = max((float(np.linalg.norm(a - d, axis=1).max(initial=0.0))
                 for _, d, a in paths.values()), default=0.0)
    k = magnification or (1.0 if worst == 0 or worst > 0.02 * extent
                          else float(10 ** np.floor(np.log10(0.1 * extent / worst))))
    d2 = (first[1] - c) @ basis.T * 1e3
    ax.plot(d2[:, 0], d2[:, 1], "k--", lw=1.0, label="desired")
    for i, (name, (t, d, a)) in enumerate(paths.items()):
        shown = ((d + k * (a - d)) - c) @ basis.T * 1e3
        ax.plot(_clean(shown[:, 0]), _clean(shown[:, 1]), lw=0.8, **line_style(i),
                label=f"{name} (error x{k:g})" if k != 1 else name)
        ax2.plot(_clean(t), _clean(np.linalg.norm(a - d, axis=1) * 1e3), lw=0.8, **line_style(i),
                 label=name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("in-plane $u$ (mm)")
    ax.set_ylabel("in-plane $v$ (mm)")
    ax.legend(fontsize=7, loc="best", framealpha=0.85)
    ax2.set_xlabel("$t$ (s)")
    ax2.set_ylabel(f"$|p - p_d|$ at {frame} (mm)")
    ax2.legend(fontsize=7, loc="best", framealpha=0.85)
    return fig
