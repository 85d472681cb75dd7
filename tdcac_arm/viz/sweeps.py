"""The sweep plot: a metric of the runs of :func:`tdcac_arm.runner.sweep` against the swept
value. Like :mod:`.plots` (which re-exports it): draws into ``ax`` or a new pyplot-free
figure, returns the figure, writes nothing."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from .plots import MARKERS, figure_of, joint_units, line_style, new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_sweep", "param_label"]

_METRICS = {"max_abs_error": "max $|e|$", "rms_error": "RMS $e$",
            "reversal_max_error": "max $|e|$ near reversals"}
# symbol (and unit, where it does not depend on the robot) of a swept key's last part
_SYMBOLS = {"gamma": "$\\gamma$ (rad/s)", "Gamma": "$\\Gamma$ (rad/s)", "mbar": "$\\bar M$",
            "mbar_scale": "$\\bar M$ scale", "kp": "$K_P$", "kd": "$K_D$", "ki": "$K_I$",
            "K": "$K$", "phi": "$\\phi$", "payload": "payload (kg)", "period": "$L$ (s)",
            "duration": "duration (s)"}
_BAD = {"diverged": ("X", "diverged run"), "error": ("P", "failed run (error)")}


def param_label(key: str) -> str:
    """Axis label of a swept dotted key: its symbol and unit, and the key itself."""
    sym = _SYMBOLS.get(key.rsplit(".", 1)[-1])
    return f"{sym}  [{key}]" if sym else key


def _number(v: Any) -> bool:
    return isinstance(v, (int, float, np.number)) and not isinstance(v, bool)


def _status(row: dict, metric: str) -> str:
    if row.get("error") or not isinstance(row.get(metric), list):
        return "error"
    return "diverged" if row.get("diverged") else "ok"


def plot_sweep(sweep: dict, metric: str = "max_abs_error", *, joint: int | str = "worst",
               param: str | None = None, kinds: Any = None, ax: Axes | None = None) -> Figure:
    """``metric`` of each run (mrad or mm) against the swept value of ``param`` (default
    the first swept key), from the dict :func:`tdcac_arm.runner.sweep` returns.

    ``metric``: a per-joint list of each row ("max_abs_error", "rms_error", ...).
    ``joint``: "worst" (max over joints), "all" (one line per joint), or a joint's index
    or name. Runs that differ in another swept key are separate lines. Diverged and
    failed runs have no comparable metric: they are marked at the top of the axes at
    their swept value. The x axis is logarithmic when the values are positive and span
    a decade or more (max >= 10 min), categorical when they are not numbers; y is
    logarithmic when the plotted values span a decade. ``kinds``: a Robot or the joint
    kinds, for the unit (else ``sweep["joint_types"]`` if present; else "mrad or mm")."""
    keys, rows = list(sweep.get("params") or []), list(sweep.get("runs") or [])
    if not keys or not rows:
        raise ConfigError("sweep", sorted(sweep), "needs swept 'params' and 'runs'")
    param = param or keys[0]
    if param not in keys:
        raise ConfigError("param", param, f"not swept; swept: {', '.join(keys)}")
    if not any(isinstance(r.get(metric), list) for r in rows) and not all(r.get("error") for r in rows):
        raise ConfigError("metric", metric, f"no run has it; e.g. {', '.join(_METRICS)}")
    ok = [r for r in rows if _status(r, metric) != "error"]
    names = list(sweep.get("joints") or [])
    n = len(ok[0][metric]) if ok else len(names)
    names = names[:n] + [f"joint {i}" for i in range(len(names), n)]
    if joint == "worst":
        picks: list[tuple[str, int | None]] = [("worst joint", None)]
    elif joint == "all":
        picks = list(zip(names, range(n)))
    elif isinstance(joint, str) and joint in names:
        picks = [(joint, names.index(joint))]
    elif isinstance(joint, int) and not isinstance(joint, bool) and 0 <= joint < n:
        picks = [(names[joint], joint)]
    else:
        raise ConfigError("joint", joint, f"'worst', 'all', 0..{n - 1} or one of {names}")
    kinds = kinds if kinds is not None else sweep.get("joint_types")
    units = {u.error for u in joint_units(kinds)} if kinds is not None else set()
    unit = units.pop() if len(units) == 1 else "mrad or mm"

    values = [r["params"].get(param) for r in rows]
    numeric = all(_number(v) for v in values)
    cats = list(dict.fromkeys(map(str, values)))
    x_of = (lambda v: float(v)) if numeric else (lambda v: float(cats.index(str(v))))
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple((k, r["params"].get(k)) for k in keys if k != param), []).append(r)

    if ax is None:
        fig = new_figure((6.0, 4.0))
        a = fig.subplots()
    else:
        fig, a = figure_of(ax), ax
    ys_all: list[float] = []
    bad: dict[str, list[float]] = {s: [] for s in _BAD}
    k = 0
    for group, members in groups.items():
        members = sorted(members, key=lambda r: x_of(r["params"].get(param)))
        tag = ", ".join(f"{g.rsplit('.', 1)[-1]} = {v}" for g, v in group)
        for name, i in picks:
            pts = [(x_of(r["params"].get(param)),
                    1e3 * (max(r[metric]) if i is None else r[metric][i]))
                   for r in members if _status(r, metric) == "ok"]
            if not pts:  # every run of this group diverged or failed: markers only
                continue
            xs, ys = zip(*pts)
            label = ", ".join(s for s in (tag, name if len(picks) > 1 or not tag else "") if s)
            a.plot(xs, ys, marker=MARKERS[k % len(MARKERS)], ms=4, lw=1.0, label=label,
                   **line_style(k))
            ys_all += ys
            k += 1
        for r in members:
            s = _status(r, metric)
            if s != "ok":
                bad[s].append(x_of(r["params"].get(param)))
    for s, where in bad.items():
        if where:  # y in axes coordinates: at the top, whatever the metric's scale
            a.plot(where, [0.96] * len(where), ls="none", marker=_BAD[s][0], ms=7, color="k",
                   transform=a.get_xaxis_transform(), label=_BAD[s][1])
    xv = [float(v) for v in values] if numeric else []
    if numeric and min(xv) > 0 and max(xv) >= 10 * min(xv):
        a.set_xscale("log")
    if not numeric:
        a.set_xticks(range(len(cats)), cats)
    if ys_all and min(ys_all) > 0 and max(ys_all) >= 10 * min(ys_all):
        a.set_yscale("log")
    a.set_xlabel(param_label(param))
    which = "worst joint" if joint == "worst" else "per joint" if joint == "all" else picks[0][0]
    a.set_ylabel(f"{_METRICS.get(metric, metric)}, {which} ({unit})")
    a.set_title(f"sweep: {sweep.get('controller', '')} on {sweep.get('scenario', '')}", fontsize=10)
    a.grid(True, which="major", alpha=0.3)
    if ax is None and len(a.get_legend_handles_labels()[1]) > 6:  # many lines: beside the data
        fig.legend(loc="outside right upper", fontsize=7, frameon=False,
                   ncols=-(-len(a.get_legend_handles_labels()[1]) // 14))
    else:
        a.legend(loc="best", framealpha=0.85, fontsize=8)
    return fig
