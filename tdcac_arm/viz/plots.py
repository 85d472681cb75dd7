"""Matplotlib figures of results: per-joint tracking error, command and torque, friction
torque, and controllers compared; and the one PNG saver.

Every plot function draws into the axes it is given (``ax=`` / ``axes=``) or, without
them, into a new :class:`matplotlib.figure.Figure`, and returns the figure. Such a figure
is not registered with pyplot: it needs no GUI backend and the session's backend is never
switched (no ``matplotlib.use``), so these functions are safe in a notebook. Nothing here
writes a file except :func:`save_figure`, which the callers that write outputs
(tdcac_arm.runner, tdcac_arm.paper) call.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write
from ..result import Result

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_tracking_error", "plot_command_torque", "plot_friction", "plot_result",
           "plot_comparison", "new_figure", "figure_of", "save_figure"]


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A figure of ``figsize`` (inches) outside pyplot: no GUI backend, no backend switch."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def figure_of(ax: Axes) -> Figure:
    """The top-level figure ``ax`` is drawn in (through a SubFigure, if any)."""
    from matplotlib.figure import Figure

    fig = ax.figure
    return fig if isinstance(fig, Figure) else fig.figure


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` as a 100 dpi PNG, atomically; returns the path."""
    return atomic_write(path, lambda p: fig.savefig(p, dpi=100, format="png"))


def _joint_axes(n: int, title: str, axes: Sequence[Axes] | None) -> tuple[Figure, list[Axes]]:
    """One axes per joint: the given ones (title on the first, the caller's layout kept) or
    a new grid of one or two columns (title as the figure's, tight layout later)."""
    if axes is not None:
        axs = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(axs) < n:
            raise ConfigError("axes", len(axs), f"need one per joint ({n})")
        axs[0].set_title(title)
        return figure_of(axs[0]), axs
    cols = 1 if n == 1 else 2
    rows = (n + cols - 1) // cols
    fig = new_figure((5.5 * cols, 2.2 * rows + 0.6))
    grid = fig.subplots(rows, cols, sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, list(grid.ravel())


def _finish(fig: Figure, created: bool) -> Figure:
    if created:  # never re-lay out a figure the caller owns
        fig.tight_layout()
    return fig


def _unit(result: Result, i: int) -> tuple[float, str]:
    """Display scale of joint i: mm for prismatic joints (metres in the data), else mrad."""
    types = result.metadata.get("robot", {}).get("joint_types", [])
    return (1e3, "mm") if i < len(types) and types[i] == "prismatic" else (1e3, "mrad")


def _controller(result: Result) -> str:
    return result.metadata.get("controller", {}).get("name", "controller")


def plot_tracking_error(result: Result, axes: Sequence[Axes] | None = None) -> Figure:
    """Tracking error q_d - q per joint (mm or mrad) over t (s), reference velocity
    reversals dotted; one axes per joint (``axes``, or a new figure)."""
    n = result.q.shape[1]
    fig, axs = _joint_axes(n, f"tracking error ({_controller(result)})", axes)
    rev = result.reversal_times()
    for i in range(n):
        s, u = _unit(result, i)
        axs[i].plot(result.t, result.error[:, i] * s, lw=0.7)
        for tr in rev[i]:
            axs[i].axvline(tr, color="r", ls=":", lw=0.6)
        axs[i].set_ylabel(f"{result.joint_names[i]}\n{u}", fontsize=8)
    axs[-1].set_xlabel("t, s")
    return _finish(fig, axes is None)


def plot_command_torque(result: Result, axes: Sequence[Axes] | None = None) -> Figure:
    """Applied command (the actuator's unit, e.g. V) and joint torque (N*m or N) per joint
    over t (s); one axes per joint (``axes``, or a new figure)."""
    n = result.q.shape[1]
    fig, axs = _joint_axes(n, f"command and applied joint torque ({_controller(result)})", axes)
    unit = result.metadata.get("command_unit", "")
    for i in range(n):
        axs[i].plot(result.t, result.applied_command[:, i], lw=0.7, label=f"applied command, {unit}")
        axs[i].plot(result.t, result.applied_torque[:, i], lw=0.7, label="joint torque, N*m or N")
        axs[i].set_ylabel(result.joint_names[i], fontsize=8)
    axs[0].legend(fontsize=7)
    axs[-1].set_xlabel("t, s")
    return _finish(fig, axes is None)


def plot_friction(result: Result, axes: Sequence[Axes] | None = None) -> Figure:
    """Friction torque (N*m or N) per joint over t (s); one axes per joint (``axes``, or a
    new figure)."""
    n = result.q.shape[1]
    fig, axs = _joint_axes(n, f"friction torque ({_controller(result)})", axes)
    for i in range(n):
        axs[i].plot(result.t, result.friction_torque[:, i], lw=0.7)
        axs[i].set_ylabel(result.joint_names[i], fontsize=8)
    axs[-1].set_xlabel("t, s")
    return _finish(fig, axes is None)


def plot_result(result: Result) -> dict[str, Figure]:
    """The three figures of one run, keyed by the file stem the runner saves them under:
    ``tracking_error``, ``command_torque``, ``friction``."""
    return {"tracking_error": plot_tracking_error(result),
            "command_torque": plot_command_torque(result),
            "friction": plot_friction(result)}


def plot_comparison(results: dict[str, Result], settle: float = 0.0,
                    axes: Sequence[Axes] | None = None) -> Figure:
    """Per-joint max |error| (mrad or mm, after ``settle`` s) of several controllers as a
    log-scale bar chart, and each one's worst-joint |error| over t (s). ``axes``: the two
    axes to draw into (bars, traces), or None for a new figure."""
    names = list(results)
    joints: Sequence[str] = results[names[0]].joint_names
    n = len(joints)
    if axes is None:
        fig = new_figure((max(7, 1.3 * n * len(names) / 2), 7))
        ax, ax2 = fig.subplots(2, 1)
        fig.suptitle("controllers compared")
    else:
        ax, ax2 = axes
        fig = figure_of(ax)
        ax.set_title("controllers compared")
    width = 0.8 / len(names)
    for k, name in enumerate(names):
        r = results[name]
        m = r.metrics(settle=settle)
        vals = np.array(m.max_abs_error) * 1e3
        ax.bar(np.arange(n) + k * width, vals, width, label=name + (" (diverged)" if m.diverged else ""))
        ax2.plot(r.t, np.abs(r.error).max(axis=1) * 1e3, lw=0.7, label=name)
    ax.set_xticks(np.arange(n) + 0.4 - width / 2)
    ax.set_xticklabels(joints, rotation=20, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("max |error| (mrad or mm)")
    ax.legend(fontsize=8)
    ax2.set_yscale("log")
    ax2.set_xlabel("t, s")
    ax2.set_ylabel("max over joints |e|")
    return _finish(fig, axes is None)

