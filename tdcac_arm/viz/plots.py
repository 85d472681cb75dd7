"""Matplotlib figures of results, ready for a paper: per-joint tracking error, command and
torque, friction (over time and against velocity); and the one saver, :func:`save_figure` (PNG, SVG, PDF).

Units follow each joint's kind (:func:`joint_units`): errors in mrad (revolute) or mm
(prismatic), efforts in N·m or N, the command in the actuator's unit (V for a DC motor).
Every time-series plot takes one :class:`~tdcac_arm.result.Result` or a ``{name: Result}``
mapping and overlays the controllers, each in its own colour AND line style (Okabe-Ito
colours, colour-blind safe, with dash patterns that survive grey-scale print). Joints are
laid out in a grid of at most three columns; unused cells are hidden.

Every plot function draws into the axes it is given (``ax=`` / ``axes=``) or, without
them, into a new :class:`matplotlib.figure.Figure`, and returns the figure. Such a figure
is not registered with pyplot: it needs no GUI backend and the session's backend is never
switched (no ``matplotlib.use``), so these functions are safe in a notebook. Nothing here
writes a file except :func:`save_figure`.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write
from ..result import Result

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_tracking_error", "plot_command_torque", "plot_friction", "plot_friction_velocity",
           "plot_result", "save_figure", "joint_units",
           "JointUnits", "line_style", "new_figure", "figure_of", "REVERSAL_LABEL"]

# Okabe & Ito (2008), yellow last (weak on white); each colour has its own dash pattern.
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)),
          (0, (3, 1, 1, 1, 1, 1, 1, 1)), (0, (2, 2)))
MARKERS = ("o", "x", "+", "^", "s", "v", "D", "*")
HATCHES = ("", "///", "...", "xxx", "\\\\\\", "ooo", "---", "+++")
REVERSAL_LABEL = "reference velocity reversal"
_REVERSAL: dict[str, Any] = {"color": "0.6", "ls": "-", "lw": 0.6, "zorder": 0}
_WIDTH = {1: 6.0, 2: 7.5, 3: 9.0}  # figure width (in) per number of grid columns
_META = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}  # reproducible files
MAX_PANELS = 24  # joint panels per new figure: beyond, the worst joints by max |e|
_HUGE = 1e300  # |values| above this (or non-finite) are not drawn: axis ranges stay finite


def _clean(a: Any) -> np.ndarray:
    """``a`` as floats with non-finite values and |values| > 1e300 masked (NaN, not drawn),
    so autoscaled axis ranges and their ticks stay computable whatever the data."""
    a = np.asarray(a, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(a) & (np.abs(a) <= _HUGE), a, np.nan)


def _pick(runs: Mapping[str, Result], n: int, axes: Any, limit: int = MAX_PANELS
          ) -> tuple[list[int], str]:
    """The joints to draw and a title note: all of them into given ``axes`` or when there
    are at most ``limit``; else the ``limit`` joints with the largest max |e| over every
    run (in joint order), the note saying so."""
    if axes is not None or n <= limit:
        return list(range(n)), ""
    worst = np.full(n, -np.inf)
    for r in runs.values():
        if len(r.t):
            e = np.abs(_clean(r.error))
            worst = np.fmax(worst, np.where(np.isnan(e), -np.inf, e).max(axis=0))
    if not runs:
        return list(range(limit)), f" (first {limit} of {n} joints)"
    idx = sorted(int(i) for i in np.argsort(-worst, kind="stable")[:limit])
    return idx, f" (worst {limit} of {n} joints by max $|e|$)"


def line_style(k: int) -> dict[str, Any]:
    """Colour and dash pattern of the ``k``-th overlaid line (all distinct for k < 8)."""
    return {"color": COLORS[k % len(COLORS)], "ls": DASHES[k % len(DASHES)]}


@dataclass(frozen=True)
class JointUnits:
    """Display units of one joint. ``scale`` turns an SI error (rad or m) into ``error``
    units (mrad or mm); velocities and efforts are shown in SI."""

    position: str
    error: str
    scale: float
    velocity: str
    effort: str


_ANGULAR = JointUnits("rad", "mrad", 1e3, "rad/s", "N·m")
_LINEAR = JointUnits("m", "mm", 1e3, "m/s", "N")


def joint_units(source: Any) -> list[JointUnits]:
    """Per-joint units of a Robot (``joint_kinds``), a Result (``metadata["robot"]
    ["joint_types"]``) or a sequence of kinds: "prismatic" is linear (m, mm, N), any other
    kind (revolute, continuous, ...) and a Result without that record are angular."""
    if isinstance(source, Result):
        kinds = source.metadata.get("robot", {}).get("joint_types") or []
        n = source.q.shape[1]
        kinds = list(kinds)[:n] + ["revolute"] * (n - len(kinds))
    else:
        kinds = getattr(source, "joint_kinds", source)
    return [_LINEAR if k == "prismatic" else _ANGULAR for k in kinds]


def _command_units(r: Result) -> list[str]:
    """A torque drive's command is the joint effort (N·m or N per joint); any other drive
    uses the actuator's unit (V for a DC motor)."""
    units = joint_units(r)
    kind = r.metadata.get("robot", {}).get("actuator", {}).get("kind", "torque")
    if kind == "torque":
        return [u.effort for u in units]
    return [str(r.metadata.get("command_unit", "")).replace("*", "·")] * len(units)


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A figure of ``figsize`` (inches) outside pyplot, with constrained layout (titles and
    outside legends get their room): no GUI backend, no backend switch."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def figure_of(ax: Axes) -> Figure:
    """The top-level figure ``ax`` is drawn in (through a SubFigure, if any)."""
    from matplotlib.figure import Figure

    fig = ax.figure
    return fig if isinstance(fig, Figure) else fig.figure


def save_figure(fig: Figure, path: str | Path, formats: Sequence[str] | None = None, *,
                dpi: float = 150) -> Path:
    """Write ``fig`` in each of ``formats`` ("png", "svg", "pdf", ...) beside ``path``
    (its image suffix, if any, replaced: ``a.png`` with ``("png", "svg")`` gives a.png
    and a.svg); ``None`` means the suffix of ``path``, or PNG. Raster at ``dpi``.

    Every format is rendered into memory before any file is written, and each file is
    replaced atomically, so a failure (an unknown format, a label that does not render)
    leaves no file behind. Returns the path of the first format."""
    import matplotlib

    p = Path(path)
    supported = fig.canvas.get_supported_filetypes()
    suffix = p.suffix.lstrip(".").lower()
    stem = p.with_suffix("") if suffix in supported else p
    fmts = list(dict.fromkeys(f.lower().lstrip(".") for f in (formats or [suffix or "png"])))
    for f in fmts:
        if f not in supported:
            raise ConfigError("figure format", f, f"allowed: {', '.join(sorted(supported))}")
    data: dict[str, bytes] = {}
    with matplotlib.rc_context({"svg.hashsalt": "tdcac_arm"}):  # stable SVG ids
        for f in fmts:
            buf = io.BytesIO()
            fig.savefig(buf, format=f, dpi=dpi, metadata=_META.get(f))
            data[f] = buf.getvalue()
    paths = [atomic_write(stem.with_name(f"{stem.name}.{f}"), _bytes_writer(data[f])) for f in fmts]
    return paths[0]


def _bytes_writer(data: bytes) -> Callable[[Path], None]:
    def write(tmp: Path) -> None:
        tmp.write_bytes(data)

    return write


def _runs(results: Result | Mapping[str, Result]) -> dict[str, Result]:
    """``{legend label: result}``; a diverged run's label says so (its lines end early)."""
    if isinstance(results, Result):
        results = {results.metadata.get("controller", {}).get("name", "controller"): results}
    if not results:
        raise ConfigError("results", {}, "need at least one result to plot")
    return {name + (" (diverged)" if r.diverged else ""): r for name, r in results.items()}


def _grid(n: int, title: str, axes: Sequence[Axes] | None, *, cols: int | None = None,
          sharex: bool = True, xlabel: str = "$t$ (s)") -> tuple[Figure, list[Axes], bool]:
    """``n`` panels: the given axes (the caller's layout kept) or a new grid of at most
    three columns, unused cells hidden, ``xlabel`` under the lowest panel of each column.
    Returns (figure, the n axes, whether the figure was created here)."""
    if axes is not None:
        axs = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(axs) < n:
            raise ConfigError("axes", len(axs), f"need one per panel ({n})")
        axs[n - 1].set_xlabel(xlabel)
        return figure_of(axs[0]), axs[:n], False
    cols = cols or (1 if n == 1 else 2 if n <= 4 else 3)
    rows = math.ceil(n / cols)
    fig = new_figure((_WIDTH[cols], 1.9 * rows + 1.1))  # + suptitle and legend
    axs = list(fig.subplots(rows, cols, sharex=sharex, squeeze=False).ravel())
    for ax in axs[n:]:
        ax.set_visible(False)
    for k in range(max(0, n - cols), n):  # lowest visible panel of each column
        axs[k].tick_params(labelbottom=True)
        axs[k].set_xlabel(xlabel)
    fig.suptitle(title)
    return fig, axs[:n], True


def _legend(fig: Figure, axs: Sequence[Axes], created: bool) -> None:
    """One legend for all panels (entries deduplicated by label): below the panels of a
    figure made here (on top it would collide with the suptitle), else in the first given
    axes where it covers least."""
    entries: dict[str, Any] = {}
    for ax in axs:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(lab, h)
    if not entries:
        return
    if created:
        fig.legend(list(entries.values()), list(entries), loc="outside lower center",
                   ncols=min(len(entries), 4), fontsize=8, frameon=False)
    else:
        axs[0].legend(list(entries.values()), list(entries), loc="best", framealpha=0.85,
                      fontsize=7)


def _reversals(axs: Sequence[Axes], r: Result, idx: Sequence[int]) -> None:
    times_of = r.reversal_times()
    for ax, i in zip(axs, idx):
        for tr in times_of[i][np.isfinite(times_of[i])]:
            ax.axvline(tr, label=REVERSAL_LABEL, **_REVERSAL)


def _joint_panels(results: Result | Mapping[str, Result], axes: Sequence[Axes] | None
                  ) -> tuple[dict[str, Result], Result, list[JointUnits], list[int], str]:
    """The runs, the first run, its joint units, and the joints to draw with the title note
    (:func:`_pick`): the preamble of the one-panel-per-joint time plots."""
    runs = _runs(results)
    first = next(iter(runs.values()))
    units, n = joint_units(first), first.q.shape[1]
    idx, note = _pick(runs, n, axes)
    return runs, first, units, idx, note


def plot_tracking_error(results: Result | Mapping[str, Result], axes: Sequence[Axes] | None = None,
                        *, reversals: bool = True) -> Figure:
    """Tracking error e = q_d - q per joint (mrad or mm) over t (s), one line per
    controller; with ``reversals``, the (first) reference's velocity reversals as thin grey
    lines with their legend entry. One axes per joint (``axes``, or a new figure)."""
    runs, first, units, idx, note = _joint_panels(results, axes)
    fig, axs, created = _grid(len(idx), "tracking error $e = q_d - q$" + note, axes)
    for k, (name, r) in enumerate(runs.items()):
        t = _clean(r.t)
        for i, ax in zip(idx, axs):
            ax.plot(t, _clean(r.error[:, i] * units[i].scale), lw=0.9, label=name,
                    **line_style(k))
    if reversals:
        _reversals(axs, first, idx)
    for i, ax in zip(idx, axs):
        ax.set_title(first.joint_names[i], fontsize=9)
        ax.set_ylabel(f"$e$ ({units[i].error})")
    _legend(fig, axs, created)
    return fig


def plot_command_torque(results: Result | Mapping[str, Result],
                        axes: Sequence[Axes] | None = None) -> Figure:
    """Applied command u and joint torque (or force) tau per joint over t (s), one line per
    controller. For a torque drive u = tau (N·m or N): one panel per joint; for another
    drive two panels per joint, u in its unit (e.g. V) and tau (N·m or N), side by side
    (``axes``: n or 2 n axes in that order, or None for a new figure)."""
    runs = _runs(results)
    first = next(iter(runs.values()))
    units, cmd, n = joint_units(first), _command_units(first), first.q.shape[1]
    same = all(c == u.effort for c, u in zip(cmd, units))
    per = 1 if same else 2
    idx, note = _pick(runs, n, axes, MAX_PANELS // per)
    fig, axs_all, created = _grid(per * len(idx), "applied command $u$ and joint torque "
                                  "$\\tau$" + note, axes, cols=None if same else 2)
    axs: list[Any] = [None] * (per * n) if axes is None else list(axs_all)
    if axes is None:  # panel of joint i at per * i, whichever joints are drawn
        for slot, i in enumerate(idx):
            axs[per * i:per * i + per] = axs_all[per * slot:per * slot + per]
    for k, (name, r) in enumerate(runs.items()):
        t = _clean(r.t)
        for i in idx:
            axs[per * i].plot(t, _clean(r.applied_command[:, i]), lw=0.8, label=name,
                              **line_style(k))
            if not same:
                axs[2 * i + 1].plot(t, _clean(r.applied_torque[:, i]), lw=0.8, label=name,
                                    **line_style(k))
    for i in idx:
        effort = "force" if units[i].effort == "N" else "torque"
        name = first.joint_names[i]
        if same:
            axs[i].set_title(f"{name}: joint {effort}", fontsize=9)
            axs[i].set_ylabel(f"$u = \\tau$ ({cmd[i]})")
        else:
            axs[2 * i].set_title(f"{name}: command", fontsize=9)
            axs[2 * i].set_ylabel(f"$u$ ({cmd[i]})")
            axs[2 * i + 1].set_title(f"{name}: joint {effort}", fontsize=9)
            axs[2 * i + 1].set_ylabel(f"$\\tau$ ({units[i].effort})")
    _legend(fig, axs_all, created)
    return fig


def plot_friction(results: Result | Mapping[str, Result], axes: Sequence[Axes] | None = None) -> Figure:
    """Friction torque (N·m) or force (N) per joint over t (s), one line per controller;
    one axes per joint (``axes``, or a new figure)."""
    runs, first, units, idx, note = _joint_panels(results, axes)
    fig, axs, created = _grid(len(idx), "friction $\\tau_f$" + note, axes)
    for k, (name, r) in enumerate(runs.items()):
        t = _clean(r.t)
        for i, ax in zip(idx, axs):
            ax.plot(t, _clean(r.friction_torque[:, i]), lw=0.8, label=name, **line_style(k))
    for i, ax in zip(idx, axs):
        ax.set_title(first.joint_names[i], fontsize=9)
        ax.set_ylabel(f"$\\tau_f$ ({units[i].effort})")
    _legend(fig, axs, created)
    return fig


def _friction_law(model: Any, runs: dict[str, Result], robot: Any) -> Any:
    """The Friction to draw: ``model`` itself or a robot's, or with "auto" the source
    robot's or the law recorded in the (first) result's metadata; None for no curve."""
    from ..friction import Friction

    if isinstance(model, str) and model == "auto":
        if robot is not None:
            return robot.friction
        rec = next(iter(runs.values())).metadata.get("robot", {}).get("friction", {})
        keys = ("coulomb", "coulomb_negative", "static", "stribeck_velocity",
                "stribeck_exponent", "viscous")
        if not all(k in rec for k in keys):
            return None
        return Friction(**{k: np.asarray(rec[k], float) for k in keys})  # was valid when run
    law = getattr(model, "friction", model)
    return law if hasattr(law, "kinetic") else None


def plot_friction_velocity(source: Any, model: Any = "auto", axes: Sequence[Axes] | None = None, *,
                           v_max: Any = None) -> Figure:
    """Friction torque (N·m or N) against joint velocity (rad/s or m/s), per joint: the
    logged samples of a Result or of each ``{name: Result}`` (markers per controller), and
    the model's curve: sliding friction sign(v) mu(v) + b v with the vertical stick range
    [-F_s, F_s] at v = 0 (see :meth:`tdcac_arm.friction.Friction.kinetic`).

    ``source``: results, or a Robot (curve only). ``model``: "auto" (the Robot's friction,
    or the law recorded in the result), a Robot or Friction, or None for no curve.
    ``v_max``: curve range +- v_max (scalar or per joint); default the largest logged
    |velocity|, or 10 Stribeck velocities (1 without Stribeck) for a Robot."""
    robot = None if isinstance(source, (Result, Mapping)) else source
    runs = {} if robot is not None else _runs(source)
    names = robot.joint_names if robot is not None else next(iter(runs.values())).joint_names
    units = joint_units(robot if robot is not None else next(iter(runs.values())))
    n = len(names)
    idx, note = _pick(runs, n, axes)
    fig, axs, created = _grid(len(idx), "friction versus velocity" + note, axes, sharex=False,
                              xlabel="$\\dot q$ (rad/s or m/s)")
    for k, (name, r) in enumerate(runs.items()):
        for i, ax in zip(idx, axs):
            ax.plot(_clean(r.qdot[:, i]), _clean(r.friction_torque[:, i]), ls="none", marker=MARKERS[k % 8],
                    ms=2.5, mew=0.6, mfc="none", alpha=0.6, color=COLORS[k % 8], label=name,
                    rasterized=True)  # thousands of points: keep SVG/PDF small
    law = _friction_law(model, runs, robot)
    if law is not None:
        if v_max is not None:
            vm = np.broadcast_to(np.asarray(v_max, float), (n,))
        elif runs:
            vm = np.max([np.where(np.isnan(a), 0.0, a).max(axis=0, initial=0.0) for a in
                         (np.abs(_clean(r.qdot)) for r in runs.values())], axis=0) * 1.1
        else:
            vm = np.where(law.stribeck_velocity > 0, 10 * law.stribeck_velocity, 1.0)
        vm = _clean(vm)
        vm = np.where(vm > 0, vm, 1.0)
        s = np.linspace(0.0, 1.0, 400)[1:]
        v = np.concatenate([-s[::-1], [0.0, 0.0], s])[:, None] * vm  # (m, n)
        f = law.kinetic(v)
        # LuGre has no set-valued stick: its steady curve is drawn with the breakaway range
        lo, hi = law.bounds(np.zeros(n)) if hasattr(law, "bounds") else (-law.static, law.static)
        f[s.size], f[s.size + 1] = lo, hi  # the stick range, drawn as a vertical segment
        v, f = _clean(v), _clean(f)
        for i, ax in zip(idx, axs):
            ax.plot(v[:, i], f[:, i], color="k", lw=1.1, zorder=3,
                    label="friction model (vertical: stick range at $\\dot q = 0$)")
    for i, ax in zip(idx, axs):
        ax.set_title(names[i], fontsize=9)
        ax.set_xlabel(f"$\\dot q$ ({units[i].velocity})")
        ax.set_ylabel(f"$\\tau_f$ ({units[i].effort})")
    _legend(fig, axs, created)
    return fig


def plot_result(results: Result | Mapping[str, Result]) -> dict[str, Figure]:
    """The figures of one run or of several controllers' runs overlaid, keyed by the file
    stem the runner saves them under: ``tracking_error``, ``command_torque``,
    ``friction``, ``friction_velocity``."""
    return {"tracking_error": plot_tracking_error(results),
            "command_torque": plot_command_torque(results),
            "friction": plot_friction(results),
            "friction_velocity": plot_friction_velocity(results)}
