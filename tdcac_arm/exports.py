"""Figures and the animation of runs and sweeps, written to a folder (the file side of
:mod:`tdcac_arm.runner` and of `tdcac-arm view`).

Every figure compares all the runs given (overlaid, see :mod:`tdcac_arm.viz.plots`) and is
written in each of the requested formats (PNG by default; SVG and PDF on request).
Matplotlib and meshcat are imported only when a figure or an animation is made.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .errors import ConfigError
from .io import atomic_write_text, strict_json
from .result import Result

__all__ = ["check_formats", "export_plots", "export_animation", "export_sweep", "load_results",
           "result_robot",
           "FIGURE_FORMATS", "PLOT_STEMS"]

FIGURE_FORMATS = ("png", "svg", "pdf")  # --formats: any of these (default png)
# figure file stems of a run (viz.plots.plot_result's keys, and the comparison)
PLOT_STEMS = ("tracking_error", "command_torque", "friction", "friction_velocity",
              "controllers_compared", "tool_path")


def check_formats(formats: Iterable[str] | None) -> tuple[str, ...]:
    """Figure formats checked before any run: a non-empty subset of FIGURE_FORMATS, each
    once (case and a leading dot ignored); ``None`` is PNG only."""
    if formats is None:
        return ("png",)
    given = [str(f).strip().lower().lstrip(".") for f in formats]
    bad = [f for f in given if f not in FIGURE_FORMATS]
    if not given or bad:
        raise ConfigError("--formats", ",".join(map(str, formats)),
                          f"comma-separated figure formats from {', '.join(FIGURE_FORMATS)}")
    return tuple(dict.fromkeys(given))


def _save(fig: Any, path: Path, formats: Sequence[str]) -> list[Path]:
    """``fig`` saved as ``path`` with each suffix of ``formats``; the paths written."""
    from .viz.plots import save_figure

    save_figure(fig, path, formats=list(formats))
    return [path.with_name(f"{path.name}.{f}") for f in formats]


def export_plots(results: dict[str, Result], out: str | Path, settle: float = 0.0,
                 formats: Iterable[str] | None = None) -> list[Path]:
    """Write the figures of :func:`tdcac_arm.viz.plots.plot_result` with every result
    overlaid (tracking_error, command_torque, friction, friction_velocity) and, for
    several results, controllers_compared (max |e| after ``settle`` s), and for a tool-path
    reference tool_path (desired and actual path of the tool) to ``out``, each in every one
    of ``formats`` (default PNG); returns the paths written.

    A figure that cannot be drawn or saved (whatever the data) does not stop the others:
    it is skipped with one warning line (:class:`UserWarning`) naming it and the reason."""
    from .viz import comparison, plots, tool_path

    formats = check_formats(formats)
    makers: dict[str, Callable[[], Any]] = {
        "tracking_error": lambda: plots.plot_tracking_error(results),
        "command_torque": lambda: plots.plot_command_torque(results),
        "friction": lambda: plots.plot_friction(results),
        "friction_velocity": lambda: plots.plot_friction_velocity(results)}
    if len(results) > 1:
        makers["controllers_compared"] = lambda: comparison.plot_comparison(results, settle)
    if tool_path.tool_frame(results) is not None:
        makers["tool_path"] = lambda: tool_path.plot_tool_path(results)
    paths: list[Path] = []
    for stem, make in makers.items():
        def save(make: Any = make, stem: str = stem) -> list[Path]:
            return _save(make(), Path(out) / stem, formats)

        paths += _guarded(stem, save)
    return paths


def _guarded(figure: str, write: Callable[[], list[Path]]) -> list[Path]:
    """``write()``, or [] and one warning line naming ``figure`` if it fails (a
    KeyboardInterrupt or MemoryError still propagates)."""
    try:
        return write()
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - one figure must not lose the other outputs
        reason = " ".join(str(exc).split()) or type(exc).__name__
        warnings.warn(f"figure {figure} not written: {type(exc).__name__}: {reason[:300]}",
                      UserWarning, stacklevel=3)
        return []


def export_animation(robot: Any, results: dict[str, Result], path: Path) -> Path:
    """Write the offline meshcat animation of ``results`` ({controller: Result}, each
    watchable in the page) on ``robot`` to ``path`` (HTML)."""
    from .viz.animation import export_animation_html

    return export_animation_html(robot, results, path)


def export_sweep(data: dict, out: str | Path, formats: Iterable[str] | None = None) -> list[Path]:
    """Write a sweep's ``sweep.json`` (strict) and its plot ``sweep.<format>`` (max |e| of
    the worst joint against the first swept value, :func:`tdcac_arm.viz.sweeps.plot_sweep`)
    to ``out``; returns the paths written."""
    from .viz.sweeps import plot_sweep

    formats = check_formats(formats)
    paths = [atomic_write_text(Path(out) / "sweep.json", strict_json(data, indent=2))]
    return paths + _guarded("sweep", lambda: _save(plot_sweep(data), Path(out) / "sweep",
                                                   formats))


def load_results(paths: Sequence[str | Path]) -> tuple[dict[str, Result], list[str]]:
    """The results of `tdcac-arm view`: each path a result .npz or a run folder (its
    result_<name>.npz files, in metrics.json's order). Keyed by controller key (the file
    name where it has none; the folder name added when two share a key). Returns
    ({name: Result} of the runs with samples, the names skipped as having none)."""
    import json

    files: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            files.append(p)
            continue
        found = {f.name[len("result_"):-len(".npz")]: f for f in sorted(p.glob("result_*.npz"))}
        if not found:
            raise ConfigError("result", str(p), "a run folder holding result_<name>.npz "
                              "files (tdcac-arm run --out), or a result .npz")
        try:
            order = list(json.loads((p / "metrics.json").read_text())["controllers"])
        except (OSError, ValueError, KeyError, TypeError):
            order = []
        files += [found[k] for k in order if k in found]
        files += [f for k, f in found.items() if k not in order]
    results: dict[str, Result] = {}
    skipped: list[str] = []
    for f in files:
        r = Result.load(f)
        key = r.metadata.get("controller_key")
        name = key if isinstance(key, str) and key else f.stem.removeprefix("result_")
        if name in results or name in skipped:
            name = f"{name} ({f.resolve().parent.name})"
        if name in results or name in skipped:
            raise ConfigError("result", str(f), "given twice")
        if len(r.t) == 0:  # diverged at t = 0
            skipped.append(name)
            continue
        first = next(iter(results.values()), None)
        if first is not None and r.joint_names != first.joint_names:
            raise ConfigError("result", str(f), f"joints {r.joint_names} differ from those of "
                              f"the first result ({first.joint_names}); view one robot at a time")
        results[name] = r
    if not results:
        raise ConfigError("result", ", ".join(map(str, paths)), "holds no sample (the run "
                          "diverged at t = 0), so there is nothing to plot")
    return results, skipped


def result_robot(result: Result) -> Any:
    """The Robot a saved result was simulated on, loaded from the source its metadata
    records (robot file, URDF, example-robot-data name or name); None if none is recorded."""
    from .robot import Robot

    meta = result.metadata.get("robot")
    meta = meta if isinstance(meta, dict) else {}
    src: dict = meta["source"] if isinstance(meta.get("source"), dict) else {}
    name = src.get("robot_file") or src.get("urdf") or src.get("example_robot_data") or \
        meta.get("name")
    return Robot.load(str(name)) if name else None
