"""The controllers-compared figure, :func:`plot_comparison`: per-joint max |e| of several
controllers as grouped log-scale bars, above each one's worst-joint |e| over time.

It builds on :mod:`.plots` (units, styles, joint selection, figure helpers); :mod:`.plots`
does not import this module.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..result import Result
from .plots import (COLORS, HATCHES, _clean, _pick, _runs, figure_of, joint_units, line_style,
                    new_figure)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_comparison"]


def plot_comparison(results: Mapping[str, Result], settle: float = 0.0,
                    axes: Sequence[Axes] | None = None, robot: Any = None) -> Figure:
    """Per-joint max |e| (mrad or mm, after ``settle`` s) of several controllers as
    grouped log-scale bars (colour and hatch per controller), and each one's worst-joint
    |e| over t (s). ``axes``: the two axes to draw into (bars, traces), or None. For an
    end-effector reference (and ``axes`` None) a third row shows the desired and actual tool
    paths and the tool position error (:func:`.tool_path.plot_tool_path`; ``robot`` default:
    the one the results record)."""
    from .tool_path import plot_tool_path, tool_frame

    runs = _runs(results)
    first = next(iter(runs.values()))
    units, joints = joint_units(first), first.joint_names
    idx, note = _pick(runs, len(joints), None)  # bars of at most MAX_PANELS joints
    n, nc = len(idx), len(runs)
    if axes is None and tool_frame(runs) is not None:  # an end-effector reference: tool path too
        fig = new_figure((7.5, 9.0))
        grid = fig.subplot_mosaic([["bars", "bars"], ["traces", "traces"], ["path", "tool"]])
        ax, ax2 = grid["bars"], grid["traces"]
        fig.suptitle("controllers compared" + note)
        plot_tool_path(runs, robot, axes=(grid["path"], grid["tool"]))
    elif axes is None:
        fig = new_figure((7.5, 6.0))
        ax, ax2 = fig.subplots(2, 1)
        fig.suptitle("controllers compared" + note)
    else:
        ax, ax2 = axes
        fig = figure_of(ax)
        if note:
            ax.set_title(note.strip(" ()"), fontsize=8)
    width = 0.8 / nc
    scale = np.array([u.scale for u in units])
    entries, lows = [], []
    for k, (name, r) in enumerate(runs.items()):
        m = r.metrics(settle=settle)
        mx = _clean([np.nan if v is None else v for v in m.max_abs_error])
        bars = ax.bar(np.arange(n) + (k - (nc - 1) / 2) * width, _clean(mx[idx] * scale[idx]),
                      width, color=COLORS[k % 8], hatch=HATCHES[k % 8], edgecolor="0.15", lw=0.4)
        with np.errstate(invalid="ignore", over="ignore"):
            e = np.abs(_clean(r.error) * scale)
            worst = np.where(np.isnan(e), -np.inf, e).max(axis=1, initial=-np.inf)
        worst = _clean(worst)
        (line,) = ax2.plot(_clean(r.t), worst, lw=0.8, **line_style(k))
        with np.errstate(invalid="ignore"):
            lows.append(worst[(r.t >= settle) & (worst > 0)].min(initial=np.inf))
        entries.append(((bars[0], line), name))
    same = len({u.error for u in units}) == 1
    names = [joints[i] for i in idx]
    ax.set_xticks(np.arange(n))
    ax.set_xticklabels(names if same else [f"{joints[i]} ({units[i].error})" for i in idx],
                       rotation=20 if n > 3 else 0, fontsize=8)
    unit = units[0].error if same else "mrad or mm"
    ax.set_yscale("log")
    ax.set_ylabel(f"max $|e|$ after {settle:g} s ({unit})")
    ax2.set_yscale("log")
    for a in (ax, ax2):  # nothing positive to draw (e = 0, or all masked): a linear axis
        lim = a.dataLim
        if not (np.isfinite(lim.y1) and lim.y1 > 0):
            a.set_yscale("linear")
    # not decades of start-up transient from e(0) = 0
    if np.isfinite(min(lows)) and ax2.get_yscale() == "log":
        ax2.set_ylim(bottom=min(lows) / 3)
    ax2.set_xlabel("$t$ (s)")
    ax2.set_ylabel(f"$\\max_i |e_i|$ ({unit})")
    from matplotlib.legend_handler import HandlerTuple

    handles, labels = zip(*entries)
    kw = {"handler_map": {tuple: HandlerTuple(ndivide=None)}, "handlelength": 4}
    if axes is None:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(nc, 4), fontsize=8,
                   frameon=False, **kw)
    else:
        ax.legend(handles, labels, loc="best", framealpha=0.85, fontsize=7, **kw)
    return fig

