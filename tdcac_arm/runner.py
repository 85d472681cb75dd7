"""Running scenarios: one run with all its outputs, controller comparisons and parameter sweeps.

Sweeps run one process per job by default (``concurrent.futures``), on a
dask.distributed cluster, or batched (``batch``: runs that differ only in the swept
controller's gains are stepped together in this process, the ABA of the whole batch on
``workers`` threads; see tdcac_arm.batch). Every job is a pure function of (scenario,
overrides, controller), with the scenario's seed, so results are bit-identical with
serial, process and dask; the batch executor gives the same max errors bit for bit and
RMS errors to 1e-12.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable, Iterable

from .errors import ConfigError, TdcacError
from .io import atomic_write_text, ensure_dir
from .result import Result
from .scenario import Scenario, load_scenario

__all__ = ["run_outputs", "compare", "sweep", "parse_param", "metrics_csv"]


def metrics_csv(metrics: dict[str, dict]) -> str:
    """One row per controller and joint."""
    buf = io.StringIO()
    cols = ["max_abs_error", "rms_error", "reversal_max_error", "effort_rms",
            "command_total_variation"]
    w = csv.writer(buf)
    w.writerow(["controller", "joint", *cols, "diverged"])
    for name, m in metrics.items():
        for i, joint in enumerate(m["joints"]):
            w.writerow([name, joint, *[repr(float(m[c][i])) for c in cols], m["diverged"]])
    return buf.getvalue()


def run_outputs(sc: Scenario, out: str | Path, controllers: Iterable[str] | None = None, *,
                plots: bool = True, animation: bool = True,
                progress: Callable[[str, float], None] | None = None) -> dict[str, dict]:
    """Run controllers of a scenario and write result.npz (first controller),
    result_<name>.npz (others), metrics.json, metrics.csv, PNG plots and animation.html."""
    out = ensure_dir(out)
    names = list(controllers or sc.controller_names)
    results: dict[str, Result] = {}
    metrics: dict[str, dict] = {}
    for k, name in enumerate(names):
        cb = (lambda f, name=name: progress(name, f)) if progress else None
        r = sc.run(name, progress=cb)
        results[name] = r
        metrics[name] = r.metrics(settle=sc.settle, window=sc.window).to_dict()
        r.save(out / ("result.npz" if k == 0 else f"result_{name}.npz"))
    atomic_write_text(out / "metrics.json", json.dumps(
        {"scenario": sc.name, "controllers": metrics}, indent=2))
    atomic_write_text(out / "metrics.csv", metrics_csv(metrics))
    if plots and sc.outputs.get("plots", True):
        export_plots(results, out, sc.settle)
    if animation and sc.outputs.get("animation", True):
        export_animation(sc.robot, results[names[0]], out / "animation.html")
    return metrics


def export_plots(results: dict[str, Result], out: Path, settle: float = 0.0) -> list[Path]:
    """Write the first result's tracking_error.png, command_torque.png and friction.png to
    ``out``, and controllers_compared.png (max |error| after ``settle`` s) when there are
    several results; returns the paths."""
    from .viz.plots import plot_comparison, plot_result, save_figure

    first = next(iter(results))
    paths = [save_figure(fig, Path(out) / f"{stem}.png")
             for stem, fig in plot_result(results[first]).items()]
    if len(results) > 1:
        paths.append(save_figure(plot_comparison(results, settle), Path(out) / "controllers_compared.png"))
    return paths


def export_animation(robot: Any, result: Result, path: Path) -> Path:
    """Write the offline meshcat animation of ``result`` on ``robot`` to ``path`` (HTML)."""
    from .viz.animation import export_animation_html

    return export_animation_html(robot, result, path)


def compare(sc: Scenario, controllers: Iterable[str]) -> dict:
    """The `compare` JSON: per controller, per joint max/RMS error (SI) and divergence."""
    out: dict[str, Any] = {"scenario": sc.name, "joints": sc.robot.joint_names, "controllers": {}}
    for name in controllers:
        out["controllers"][name] = sc.run(name).summary(sc.settle, sc.window,
                                                        extra=("reversal_max_error",))
    return out


def parse_param(text: str) -> tuple[str, list[Any]]:
    """``key=v1,v2,...`` -> (key, [values]); values parsed as numbers where possible."""
    if "=" not in text:
        raise ConfigError("--param", text, "expected KEY=V1,V2,... e.g. controllers.tdcac.gamma=10,100")
    key, _, vals = text.partition("=")
    values: list[Any] = []
    for v in vals.split(","):
        v = v.strip()
        if not v:
            raise ConfigError(f"--param {key}", vals, "empty value in the list")
        try:
            values.append(int(v) if v.lstrip("+-").isdigit() else float(v))
        except ValueError:
            values.append(v)
    return key.strip(), values


def _job(args: tuple[str, dict, str]) -> dict:
    scenario, overrides, controller = args
    try:
        sc = load_scenario(scenario, overrides)
        return {"params": overrides, **sc.run(controller).summary(sc.settle, sc.window)}
    except TdcacError as exc:
        return {"params": overrides, "error": str(exc), "diverged": None}


def _batch_job(args: tuple[str, list[dict], str, int]) -> list[dict]:
    """One batch of runs that differ only in the gains of ``controller``."""
    from .batch import simulate_batch

    scenario, overrides, controller, threads = args
    sc = load_scenario(scenario)
    prefix = f"controllers.{controller}."
    ctls = [sc.controller(controller, {k[len(prefix):]: v for k, v in ov.items()})
            for ov in overrides]
    rows = simulate_batch(sc.robot, ctls, sc.trajectory, sc.duration, options=sc.options,
                          settle=sc.settle, threads=threads)
    return [{"params": ov, **row} for ov, row in zip(overrides, rows)]


def sweep(scenario: str, params: dict[str, list[Any]], controller: str | None = None, *,
          executor: str = "process", workers: int = 2, scheduler: str | None = None,
          progress: Callable[[int, int], None] | None = None) -> dict:
    """Run the cartesian product of ``params`` (dotted keys) on one controller."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", workers, "an integer >= 1")
    sc = load_scenario(scenario)
    controller = controller or sc.controller_names[0]
    sc.controller(controller)  # fail early on an unknown controller
    keys = list(params)
    for k in keys:
        load_scenario(scenario, {k: params[k][0]})  # fail early on a bad key or value
    jobs = [(scenario, dict(zip(keys, combo)), controller)
            for combo in itertools.product(*(params[k] for k in keys))]
    if executor == "batch":
        prefix = f"controllers.{controller}."
        bad = [k for k in keys if not k.startswith(prefix)]
        if bad:
            raise ConfigError("--param", bad[0], f"the batch executor sweeps gains of the swept "
                              f"controller only (keys {prefix}*); use --executor process")
        # one process: the whole batch's ABA runs on `workers` threads (measured faster
        # than a batch per process, whose Python parts then compete for the same cores)
        rows = _batch_job((scenario, [j[1] for j in jobs], controller, workers))
        if progress:
            progress(len(jobs), len(jobs))
    elif executor == "serial":
        rows = []
        for i, j in enumerate(jobs):
            rows.append(_job(j))
            if progress:
                progress(i + 1, len(jobs))
    elif executor == "process":
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = []
            for i, row in enumerate(pool.map(_job, jobs)):
                rows.append(row)
                if progress:
                    progress(i + 1, len(jobs))
    elif executor == "dask":
        try:
            from dask.distributed import Client
        except ImportError:
            raise ConfigError("--executor", "dask", "needs dask[distributed]: "
                              "pip install 'tdcac_arm[dask]'") from None
        if not scheduler:
            raise ConfigError("--scheduler", scheduler, "the dask executor needs a scheduler address")
        with Client(scheduler) as client:
            rows = client.gather(client.map(_job, jobs, pure=False))
    else:
        raise ConfigError("--executor", executor, "allowed: process, serial, dask, batch")
    return {"scenario": sc.name, "controller": controller, "joints": sc.robot.joint_names,
            "params": keys, "runs": rows}
