"""The subcommand handlers of the `tdcac-arm` command line (tdcac_arm.cli parses the
arguments and turns errors into exit statuses): `list`, `paper`, `run`, `compare`, `sweep`,
`tune`, `view` and `identify`, each ``cmd_<name>(args) -> exit status``, with their private helpers
(strict JSON, option checks, the output transaction, the live viewer) and the limits that
`tune` refuses beyond.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import threading
from pathlib import Path
from typing import Any, NoReturn, Sequence

from .console import (Progress, after_settle, files_text, inertia_units, metrics_tables,
                      owned_files, stderr_is_terminal, sweep_tables)
from .errors import ConfigError

__all__ = ["MAX_GAMMA", "MAX_SAMPLES", "PERIOD_RANGE", "Terminated", "cmd_compare", "cmd_list",
           "cmd_paper", "cmd_run", "cmd_sweep", "cmd_tune", "cmd_view", "cmd_identify",
           "IDENTIFY_OUTPUTS"]

# absurd values that would take hours or allocate absurdly are refused (tune)
MAX_SAMPLES = 10_000
PERIOD_RANGE = (1e-6, 1.0)  # L, s
MAX_GAMMA = 1e9  # rad/s


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so the same clean-up runs (exit status 143)."""


def _dumps(data: Any) -> str:
    from .io import strict_json

    return strict_json(data)


def _check(field: str, value: Any, lo: float, hi: float, what: str) -> None:
    """``lo <= value <= hi`` and finite, else a ConfigError naming the option."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(field, value, f"{what} from {lo:g} to {hi:g}")


def _out_transaction(out: str | None, owned: Sequence[str]) -> Any:
    """The staging folder of ``out``'s transaction (replaced as a whole, like `run`'s;
    the user's files are kept), or no folder."""
    import contextlib

    from .outdir import output_transaction

    return output_transaction(out, owned) if out else contextlib.nullcontext()


def _serve_live(robot: Any, results: Any) -> None:
    """The live viewer until a browser is done; Ctrl-C or SIGTERM (which the viewer takes
    as its end) then still exits 130 or 143 with one line."""
    from .viz.live import serve_live

    got: list[int] = []
    handled = threading.current_thread() is threading.main_thread()

    def on_signal(signum: int, frame: Any) -> NoReturn:
        got.append(signum)
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)} \
        if handled else {}
    try:
        serve_live(robot, results)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    if got:
        raise Terminated if got[-1] == signal.SIGTERM else KeyboardInterrupt


def _formats(text: str | None) -> tuple[str, ...]:
    """--formats png,svg,pdf, checked before any run."""
    from .exports import check_formats

    return check_formats(None if text is None else text.split(","))


def cmd_list(args: argparse.Namespace) -> int:
    """`list robots|scenarios|controllers|trajectories`: names, as text or JSON."""
    from ._data import bundled_names
    from .controllers import CONTROLLERS
    from .robot_loading import listed_robot_names

    # robots: the bundled ones, then the example-robot-data arms that load (docs/robots.md)
    data = (listed_robot_names()
            if args.what == "robots" else {"controllers": sorted(CONTROLLERS)}
            if args.what == "controllers" else {args.what: bundled_names(args.what)})
    if args.json:
        print(_dumps(data))
    else:
        for key, names in data.items():
            print(f"{key}: {len(names)}")
            for n in names or ["(none)"]:
                print(f"  {n}")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """`tdcac-arm paper`: run and write the reproduction; print its headline numbers
    (max |error| in mm, F_c in N, gamma in rad/s)."""
    from .paper import run_paper

    quiet = args.quiet or not stderr_is_terminal()
    r = (run_paper(args.out, quiet=quiet, write_robot_toml=args.write_robot, sensitivity=True)
         if getattr(args, "sensitivity", False) else
         run_paper(args.out, quiet=quiet, write_robot_toml=args.write_robot))
    if args.json:
        print(_dumps({"tdc_max_error_mm": r.tdc_max_error_mm,
                      "tdcac_max_error_mm": r.tdcac_max_error_mm,
                      "coulomb_friction_N": r.coulomb_friction_N, "gamma_rad_s": r.gamma_rad_s,
                      "out": str(args.out), "report": str(Path(args.out) / "report.md"),
                      "files": ["report.md", "paper.json", *r.figures]}))
    else:
        s = r.setup
        ac = ("unstable" if r.tdcac_max_error_mm is None else f"{r.tdcac_max_error_mm:.4f} mm")
        print(f"F_c = {r.coulomb_friction_N:.4f} N; TDC {r.tdc_max_error_mm:.3f} mm "
              f"(paper {s.table2_tdc_mm:#.2g}); TDCAC {ac} at gamma = "
              f"{r.gamma_rad_s:g} rad/s (paper {s.table2_tdcac_mm:#.2g}). "
              f"Report: {Path(args.out) / 'report.md'}")
        findings = getattr(r, "sensitivity_findings", ())
        if findings:  # --sensitivity: which effects reach Table 2's TDCAC value
            hit = [f"{f['effect']} (at {f['reaches_target_at']:.3g} {f['unit']})"
                   for f in findings if f["reaches_target_at"] is not None]
            miss = [f["effect"] for f in findings if f["reaches_target_at"] is None]
            print(f"Sensitivity: TDCAC reaches {s.table2_tdcac_mm:#.2g} mm with "
                  f"{', '.join(hit) or 'no effect'}; not with {', '.join(miss) or '-'}.")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """`run SCENARIO`: simulate its controllers and write result_<name>.npz for each,
    metrics, plots comparing them and the animation; print max and RMS |e| per joint."""
    from .runner import RUN_OUTPUTS, check_controllers, run_outputs
    from .scenario import load_scenario

    if args.live and args.json:
        raise ConfigError("--live", True, "cannot be combined with --json (the live viewer "
                          "waits for a browser and prints its URL; --json prints only JSON)")
    from .outdir import check_out

    formats = _formats(args.formats)
    check_out(args.out)
    sc = load_scenario(args.scenario)
    names = check_controllers(sc, args.controllers.split(",") if args.controllers is not None
                              else None)
    with Progress(args.quiet, sc.name) as bar:
        def prog(name: str, f: float) -> None:
            bar.set(names.index(name) + round(f, 3), len(names), postfix=name)

        metrics = run_outputs(sc, args.out, names, animation=not args.no_animation,
                              progress=prog, formats=formats)
    files = owned_files(Path(args.out), RUN_OUTPUTS)
    if args.json:
        print(_dumps({"scenario": sc.name, "out": str(args.out), "joints": sc.robot.joint_names,
                      "joint_types": list(sc.robot.joint_kinds), "controllers": metrics,
                      "files": files}))
    else:
        print(metrics_tables(f"{sc.name}: tracking error e = q_d - q{after_settle(sc.settle)}",
                             sc.robot.joint_names, sc.robot.joint_kinds, metrics))
        print(files_text(Path(args.out), files))
    if args.live:
        from .result import Result

        _serve_live(sc.robot, {n: Result.load(Path(args.out) / f"result_{n}.npz") for n in names
                               if metrics[n]["max_abs_error"][0] is not None})  # shows the first
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """`compare SCENARIO`: max and RMS |e| per joint per controller (tables in mrad or mm;
    JSON in rad or m); with ``--out DIR`` also DIR/compare.json."""
    from .outdir import check_out
    from .runner import COMPARE_OUTPUTS, check_controllers, compare, write_json
    from .scenario import load_scenario

    out = None if args.out is None else check_out(args.out)
    sc = load_scenario(args.scenario)
    names = check_controllers(sc, args.controllers.split(",") if args.controllers is not None
                              else None)
    with _out_transaction(args.out, COMPARE_OUTPUTS) as stage:
        data = compare(sc, names)
        if stage is not None:
            write_json(stage / "compare.json", data)
    if args.json:
        print(_dumps(data))
    else:
        print(metrics_tables(f"{data['scenario']}: tracking error e = q_d - q"
                             f"{after_settle(data['settle'])}", data["joints"], data["joint_types"],
                             data["controllers"]))
        if out is not None:
            print(f"outputs in {out}: compare.json")
    return 0


def _params(texts: Sequence[str]) -> dict[str, list[Any]]:
    """The --param options as {key: values}; a key given twice is an error."""
    from .runner import parse_param

    params: dict[str, list[Any]] = {}
    for text in texts:
        key, values = parse_param(text)
        if key in params:
            raise ConfigError("--param", key, "given twice; list all its values in one "
                              "--param KEY=V1,V2,...")
        params[key] = values
    if not params:
        raise ConfigError("--param", None, "sweep needs at least one --param KEY=V1,V2,...")
    return params


def cmd_sweep(args: argparse.Namespace) -> int:
    """`sweep SCENARIO --param KEY=V1,V2`: the cartesian product of parameter values on the
    controller the parameters name; with ``--out DIR`` also DIR/sweep.json and the plot."""
    from .exports import export_sweep
    from .outdir import check_out
    from .runner import DASK_TIMEOUT, SWEEP_OUTPUTS, sweep

    params = _params(args.param)
    formats = _formats(args.formats)
    if args.executor != "dask":
        for opt, value in (("--scheduler", args.scheduler),
                           ("--scheduler-timeout", args.scheduler_timeout)):
            if value is not None:
                raise ConfigError(opt, value, f"is for --executor dask only (this sweep runs "
                                  f"with --executor {args.executor})")
    timeout = DASK_TIMEOUT if args.scheduler_timeout is None else args.scheduler_timeout
    _check("--scheduler-timeout", timeout, 0.1, 3600, "seconds")
    out = None if args.out is None else check_out(args.out)
    with _out_transaction(args.out, SWEEP_OUTPUTS) as stage:
        with Progress(args.quiet, "sweep") as bar:
            data = sweep(args.scenario, params, args.controller, executor=args.executor,
                         workers=args.workers, scheduler=args.scheduler,
                         progress=lambda i, n: bar.set(i, n), scheduler_timeout=timeout)
        files = [p.name for p in export_sweep(data, stage, formats)] if stage is not None else []
    if args.json:
        print(_dumps(data))
    else:
        print(sweep_tables(data))
        if out is not None:
            print(f"outputs in {out}: {', '.join(files)}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """`tune ROBOT`: suggested M_bar, the Hsia margin and the eq. 20 bound per joint, with
    units (M_bar in command units per acceleration, gamma in rad/s, L in s)."""
    from .console import tune_text
    from .robot import Robot
    from .tuning import eq20_bound, suggest_mbar

    for field, lo, hi, what in (("samples", 1, MAX_SAMPLES, "an integer"),
                                ("period", *PERIOD_RANGE, "seconds"),
                                ("gamma", 0.0, MAX_GAMMA, "rad/s"), ("seed", 0, 2**63 - 1, "an integer")):
        _check(f"--{field}", getattr(args, field), lo, hi, what)
    robot = Robot.load(args.robot)
    try:
        mbar, margin = suggest_mbar(robot, target=args.target, samples=args.samples,
                                    seed=args.seed)
    except ConfigError as exc:
        if exc.field != "target":
            raise
        raise ConfigError("--target", exc.value, exc.allowed) from None
    bound = eq20_bound(robot, args.period, args.gamma, samples=args.samples, seed=args.seed)
    units = inertia_units(robot)
    data = {"robot": robot.name, "joints": robot.joint_names,
            "joint_types": list(robot.joint_kinds), "target": args.target, "mbar": mbar.tolist(),
            "mbar_units": units, "hsia": margin.to_dict(), "eq20_bound": bound.tolist(),
            "gamma": args.gamma, "gamma_unit": "rad/s", "period": args.period,
            "period_unit": "s", "command_unit": robot.actuator.unit}
    if args.json:
        print(_dumps(data))
    else:
        print(tune_text(data))
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """`view RESULT.npz|RUN_DIR ...`: re-export the plots (every result overlaid) and the
    animation of saved results."""
    from .exports import export_animation, export_plots, load_results, result_robot
    from .outdir import check_out, output_folder, output_transaction, replaces_cwd
    from .runner import VIEW_OUTPUTS

    formats = _formats(args.formats)
    if args.out is not None:
        check_out(args.out, whole=False)
    results, skipped = load_results(args.results)
    robot = None if args.no_animation else result_robot(next(iter(results.values())))
    first = Path(args.results[0])
    target = args.out or (first if first.is_dir() else first.resolve().parent)
    # replaced as a whole (the results and the user's files in it are kept), except the
    # current folder, which cannot be: there each file is replaced on its own
    folder = output_folder(target) if replaces_cwd(target) else \
        output_transaction(target, VIEW_OUTPUTS)
    with folder as stage:
        files = [p.name for p in export_plots(results, stage, formats=formats)]
        if robot is not None:
            files.append(export_animation(robot, results, stage / "animation.html").name)
    out = Path(os.path.abspath(target))
    if args.json:
        print(_dumps({"out": str(out), "controllers": list(results), "skipped": skipped,
                      "files": files, "animation": robot is not None}))
    else:
        why = ("" if robot is not None else " (--no-animation)" if args.no_animation
               else " (the result records no robot)")
        print(f"{', '.join(results)}: {len(files) - (robot is not None)} figure files "
              f"({', '.join(formats)}) {'and animation.html' if robot else 'and no animation'}"
              f"{why} written to {out}")
        if skipped:
            print(f"skipped (no sample: diverged at t = 0): {', '.join(skipped)}")
    return 0


IDENTIFY_STEMS = ("friction_velocity", "friction_time")
IDENTIFY_OUTPUTS = ("identify.json", "friction.toml",
                    *(f"{stem}.{fmt}" for stem in IDENTIFY_STEMS for fmt in ("png", "svg", "pdf")))


def _identify_text(ident: Any, toml: str) -> str:
    """Parameters with standard errors and units, the RMS per file, the TOML block."""
    from .friction_models import PARAM_UNITS

    lines = [f"model {ident.model}" + (f", joint {ident.joint}" if ident.joint else "")]
    width = max(map(len, ident.params))
    for k, v in ident.params.items():
        unit = PARAM_UNITS.get(k, "N*m")
        if ident.model == "coulomb_viscous" and k == "offset":  # no coordinate of its own
            lines.append(f"  {k:<{width}} = {v:12.6g} {unit} (not fitted: the least offset "
                         f"keeping both Coulomb levels >= 0)")
            continue
        lines.append(f"  {k:<{width}} = {v:12.6g} +- {ident.stderr[k]:.3g} {unit}")
    for title, rows in (("fit", ident.fit), ("validation", ident.validation)):
        for f in rows:
            lines.append(f"{title}: {f.file}: {f.samples} rows, RMS {f.rms_Nm:.4g} N*m "
                         f"(sliding rows: {f.samples - f.stick_samples}, RMS "
                         f"{f.rms_sliding_Nm:.4g}; stick |v| < {f.v_stick:.3g}: "
                         f"{f.stick_samples})")
    lines += [f"not chosen: {n}" for n in ident.notes]
    lines.append(f"stick samples left out of the fit: {ident.excluded_stick}"
                 + (" (lugre fits every sample)" if ident.model == "lugre" else ""))
    return "\n".join(lines) + "\n\n" + toml


def cmd_identify(args: argparse.Namespace) -> int:
    """`identify FILE... --model MODEL`: fit a friction model to logged friction; print
    the parameters with standard errors, the RMS per file and the [friction] TOML block;
    with ``--out DIR`` also identify.json, friction.toml and the two figures."""
    from .errors import UnknownNameError
    from .friction_models import MODELS
    from .identify import identify
    from .identify_data import arm_friction, parse_columns, read_arm_log, read_friction_log
    from .identify_toml import friction_toml
    from .outdir import check_out

    if args.model not in MODELS and args.model != "auto":
        raise UnknownNameError("friction model", args.model, [*MODELS, "auto"])
    formats = _formats(args.formats)
    columns = parse_columns(args.columns)
    out = None if args.out is None else check_out(args.out)
    robot = None
    if args.robot is not None:
        from .robot import Robot

        robot = Robot.load(args.robot)
        if args.joint is None:
            if robot.n > 1:
                raise ConfigError("--joint", None, f"name the joint to identify: one of "
                                  f"{robot.joint_names}")
            args.joint = robot.joint_names[0]
        robot.joint_index(args.joint)

    def load(path: str) -> Any:
        if robot is None:
            return read_friction_log(path, columns)
        return arm_friction(read_arm_log(path, robot, columns), robot, args.joint)

    seen: dict[Path, str] = {}
    for f in [*args.files, *(args.validate or [])]:
        # a file fitted twice halves its standard errors; fitted and validated, its
        # "validation" RMS is in-sample
        key = Path(f).resolve()
        if key in seen:
            raise ConfigError("FILE", f, f"each log once (it is the same file as "
                              f"{seen[key]!r}; a --validate file must not be fitted)")
        seen[key] = f
    fit_data = [load(f) for f in args.files]
    val_data = [load(f) for f in args.validate or []]
    ident = identify(fit_data, args.model, fourier=args.fourier, validate=val_data,
                     stick_velocity=args.stick_velocity, joint=args.joint)
    toml = friction_toml(ident, robot)
    data = dict(ident.to_json(), toml=toml)
    files: list[str] = []
    with _out_transaction(args.out, IDENTIFY_OUTPUTS) as stage:
        if stage is not None:
            from .io import atomic_write_text, strict_json
            from .viz.identify_plots import plot_identified_time, plot_identified_velocity
            from .viz.plots import save_figure

            detail = dict(data, joint=args.joint, excluded_stick_samples=ident.excluded_stick,
                          fourier_q0=ident.bias.q0, fourier_period=ident.bias.period,
                          files=[dict(f.__dict__, role=role) for role, rows in
                                 (("fit", ident.fit), ("validation", ident.validation))
                                 for f in rows],
                          units={"torque": "N*m or N", "velocity": "rad/s or m/s",
                                 "time": "s"})
            atomic_write_text(stage / "identify.json", strict_json(detail, indent=1) + "\n")
            atomic_write_text(stage / "friction.toml", toml)
            files += ["identify.json", "friction.toml"]
            everything = fit_data + val_data
            for stem, plot in zip(IDENTIFY_STEMS, (plot_identified_velocity,
                                                   plot_identified_time)):
                save_figure(plot(ident, everything), stage / stem, formats=list(formats))
                files += [f"{stem}.{f}" for f in formats]
    if args.json:
        print(_dumps(data))
    else:
        print(_identify_text(ident, toml), end="")
        if out is not None:
            print(f"outputs in {out}: {', '.join(files)}")
    return 0
