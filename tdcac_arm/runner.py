"""Running scenarios: one run with all its outputs, controller comparisons and parameter sweeps.

Everything is checked before the long work: the controllers of a run, and every
combination of a sweep's values (one rule for every executor: a bad value is a
ConfigError before any run, never an error row). A run's output folder is replaced as a
whole (tdcac_arm.outdir.output_transaction); JSON is written strictly (no NaN or Infinity).

Sweeps (their grid check and executors) live in tdcac_arm.sweeps; ``sweep``,
``parse_param`` and ``swept_controller`` are re-exported here.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any, Callable, Iterable

from .errors import ConfigError
from .exports import (FIGURE_FORMATS, PLOT_STEMS, check_formats, export_animation, export_plots,
                      export_sweep)
from .io import atomic_write_text, strict_json
from .outdir import check_out, output_transaction
from .result import Result, divergence_info
from .scenario import Scenario
# the sweep lives in tdcac_arm.sweeps; re-exported so `from tdcac_arm.runner import sweep` works
from .sweeps import DASK_TIMEOUT, MAX_RUNS, MAX_WORKERS, parse_param, sweep, swept_controller
from .sweeps import check_workers as check_workers

__all__ = ["run_outputs", "compare", "sweep", "parse_param", "metrics_csv", "check_controllers",
           "check_formats", "swept_controller", "export_plots", "export_sweep", "write_json",
           "run_extras", "reference_info", "RUN_OUTPUTS", "SWEEP_OUTPUTS", "COMPARE_OUTPUTS", "VIEW_OUTPUTS", "PLOT_STEMS",
           "FIGURE_FORMATS", "MAX_WORKERS", "MAX_RUNS", "DASK_TIMEOUT"]

# the files `run` writes (glob patterns): a rerun replaces exactly these; a bare result.npz
# (the first controller's file before every controller had result_<name>.npz) is dropped
RUN_OUTPUTS = ("result_*.npz", "result.npz", "metrics.json", "metrics.csv", "animation.html",
               *(f"{stem}.{fmt}" for stem in PLOT_STEMS for fmt in FIGURE_FORMATS))
SWEEP_OUTPUTS = ("sweep.json", *(f"sweep.{fmt}" for fmt in FIGURE_FORMATS))
COMPARE_OUTPUTS = ("compare.json",)
VIEW_OUTPUTS = ("animation.html", *(f"{stem}.{fmt}" for stem in PLOT_STEMS
                                    for fmt in FIGURE_FORMATS))
_FILE_SAFE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")


def write_json(path: str | Path, data: Any, indent: int | None = 2) -> Path:
    """Write ``data`` as strict JSON (no NaN or Infinity: null plus ``null_reasons``), atomically."""
    return atomic_write_text(path, strict_json(data, indent=indent))


def metrics_csv(metrics: dict[str, dict]) -> str:
    """One row per controller and joint (an empty cell where a metric has no value)."""
    buf = io.StringIO()
    cols = ["max_abs_error", "rms_error", "reversal_max_error", "effort_rms",
            "command_total_variation"]
    w = csv.writer(buf)
    w.writerow(["controller", "joint", *cols, "diverged"])
    for name, m in metrics.items():
        for i, joint in enumerate(m["joints"]):
            w.writerow([name, joint, *["" if m[c][i] is None else repr(float(m[c][i]))
                                       for c in cols], m["diverged"]])
    return buf.getvalue()


def check_controllers(sc: Scenario, controllers: Iterable[str] | str | None) -> list[str]:
    """The controller keys to run (default: all of the scenario's; a str is one key),
    checked before any simulation: known to the scenario, each once, usable in a file name."""
    if isinstance(controllers, str):
        controllers = [controllers]
    try:
        names = list(sc.controller_names if controllers is None else controllers)
    except TypeError:
        raise ConfigError("controllers", repr(controllers), "a controller key or a list of "
                          "controller keys") from None
    if not names:
        raise ConfigError("--controllers", "", "at least one controller key of the scenario")
    for name in names:
        if not isinstance(name, str) or not name.strip():
            raise ConfigError("--controllers", ",".join(map(str, names)),
                              "comma-separated controller keys, none empty")
        sc.controller(name)  # UnknownNameError listing the scenario's keys
        if not _FILE_SAFE.fullmatch(name):
            raise ConfigError("controller key", name, "letters, digits, _ . - (at most 100), "
                              "not starting with . or - (it becomes a file name)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError("--controllers", ",".join(names), f"{dup[0]!r} is given twice")
    return names


def run_outputs(sc: Scenario, out: str | Path, controllers: Iterable[str] | str | None = None, *,
                plots: bool = True, animation: bool = True,
                progress: Callable[[str, float], None] | None = None,
                formats: Iterable[str] | None = None) -> dict[str, dict]:
    """Run controllers of a scenario and write result_<name>.npz for each, metrics.json,
    metrics.csv, the plots comparing every controller (:func:`export_plots`, in each of
    ``formats``, default PNG) and animation.html (every controller, see
    :func:`export_animation`). Returns metrics.json's ``controllers`` (SI units).

    The folder ``out`` is replaced as a whole (:func:`tdcac_arm.outdir.output_transaction`):
    until the last step it holds the complete old set, then the complete new set, whatever
    interrupts the run; a second command writing into it meanwhile is refused."""
    names = check_controllers(sc, controllers)
    formats = check_formats(formats)
    check_out(out)  # a path no folder can have is refused before any run
    results: dict[str, Result] = {}
    metrics: dict[str, dict] = {}
    with output_transaction(out, RUN_OUTPUTS) as stage:
        for name in names:
            cb = (lambda f, name=name: progress(name, f)) if progress else None
            r = sc.run(name, progress=cb)
            results[name] = r
            metrics[name] = {**r.metrics(settle=sc.settle, window=sc.window).to_dict(),
                             **divergence_info(r.diverged), **run_extras(sc, r)}
            r.save(stage / f"result_{name}.npz")
        write_json(stage / "metrics.json", {"scenario": sc.name, "controllers": metrics,
                                            "reference": reference_info(sc)})
        if sc.outputs.get("csv", True):
            atomic_write_text(stage / "metrics.csv", metrics_csv(metrics))
        drawable = {k: r for k, r in results.items() if len(r.t)}  # a run diverged at t = 0
        if plots and sc.outputs.get("plots", True) and drawable:  # has nothing to draw
            export_plots(drawable, stage, sc.settle, formats)
        if animation and sc.outputs.get("animation", True) and drawable:
            export_animation(sc.robot, drawable, stage / "animation.html")
    return metrics


def compare(sc: Scenario, controllers: Iterable[str] | str | None = None) -> dict:
    """The `compare` JSON: per controller, per joint max/RMS error (rad or m, after
    ``settle`` s) and divergence (every controller key is checked before the first run)."""
    names = check_controllers(sc, controllers)
    out: dict[str, Any] = {"scenario": sc.name, "joints": sc.robot.joint_names,
                           "joint_types": list(sc.robot.joint_kinds), "settle": sc.settle,
                           "controllers": {}}
    for name in names:
        r = sc.run(name)
        out["controllers"][name] = {**r.summary(sc.settle, sc.window, extra=("reversal_max_error",)),
                                    **run_extras(sc, r)}
    out["reference"] = reference_info(sc)
    return out


def run_extras(sc: Scenario, r: Result) -> dict[str, Any]:
    """What a run's metrics add for its reference: ``task_space`` (errors at the tool, see
    :func:`tdcac_arm.task_space.task_space_metrics`) for an end-effector path, and
    ``settle_source`` when ``settle`` is the scenario's default (how it was derived)."""
    extra: dict[str, Any] = {}
    if getattr(sc.trajectory, "task_space", None) is not None and len(r.t):
        from .task_space import task_space_metrics

        extra["task_space"] = task_space_metrics(r, sc.robot, settle=sc.settle)
    if sc.settle_note:
        extra["settle_source"] = sc.settle_note
    return extra


def reference_info(sc: Scenario) -> dict[str, Any]:
    """The scenario's reference as recorded in results (``type``, its settings, ``ramp`` s
    where it has one, ``ik`` residuals of an end-effector path)."""
    return sc.trajectory.to_dict()
