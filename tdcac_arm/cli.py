"""The `tdcac-arm` command line (also `python -m tdcac_arm`).

User errors (bad names, values, options, files) print one line on stderr and exit with
status 2; Ctrl-C exits 130 and SIGTERM 143, each with one line, after the output folder
was left as it was (see tdcac_arm.io.output_transaction). Every value is checked before
the long work starts. JSON output is strict: never NaN or Infinity (null plus a reason).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path
from typing import Any, NoReturn, Sequence

from . import __version__
from .errors import ConfigError, TdcacError

__all__ = ["main"]

# absurd values that would take hours or allocate absurdly are refused (tune)
MAX_SAMPLES = 10_000
PERIOD_RANGE = (1e-6, 1.0)  # L, s
MAX_GAMMA = 1e9  # rad/s


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so the same clean-up runs (exit status 143)."""


def _on_sigterm(signum: int, frame: Any) -> NoReturn:
    raise Terminated


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line errors (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        where = self.prog.removeprefix("tdcac-arm").strip()
        print(f"tdcac-arm: error: {where + ': ' if where else ''}{message} (see {self.prog} "
              "--help)", file=sys.stderr)
        sys.exit(2)


def _dumps(data: Any) -> str:
    from .io import strict_json

    return strict_json(data)


def _check(field: str, value: Any, lo: float, hi: float, what: str) -> None:
    """``lo <= value <= hi`` and finite, else a ConfigError naming the option."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(field, value, f"{what} from {lo:g} to {hi:g}")


def _divergence_text(m: dict) -> str:
    return f"DIVERGED: {m.get('divergence', '')}".rstrip(": ") if m.get("diverged") else ""


def _out_folder(out: str | None) -> Any:
    """The locked output folder of a command writing single files there, or no folder."""
    import contextlib

    from .io import output_folder

    return output_folder(out) if out else contextlib.nullcontext()


def _fmt(x: Any, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


class _Bar:
    """A tqdm bar on stderr created at the first update, so an error found before the
    first run is the only line on stderr."""

    def __init__(self, quiet: bool, desc: str) -> None:
        self.quiet, self.desc = quiet, desc
        self.bar: Any = None

    def set(self, n: float, total: float = 1.0, postfix: str | None = None) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.desc, disable=self.quiet, leave=False,
                            file=sys.stderr)
        self.bar.total, self.bar.n = total, n
        if postfix is not None:
            self.bar.set_postfix_str(postfix)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_list(args: argparse.Namespace) -> int:
    """`list robots|scenarios|controllers|trajectories`: names, as text or JSON."""
    from ._data import bundled_names
    from .controllers import CONTROLLERS
    from .robot_loading import bundled_robot_names, example_robot_data_names

    data = ({"bundled": bundled_robot_names(), "example_robot_data": example_robot_data_names()}
            if args.what == "robots" else {"controllers": sorted(CONTROLLERS)}
            if args.what == "controllers" else {args.what: bundled_names(args.what)})
    if args.json:
        print(_dumps(data))
    else:
        for key, names in data.items():
            print(f"{key}:")
            for n in names:
                print(f"  {n}")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    """`tdcac-arm paper`: run and write the reproduction; print its headline numbers
    (max |error| in mm, F_c in N, gamma in rad/s)."""
    from .paper import run_paper

    r = run_paper(args.out, quiet=args.quiet, write_robot_toml=args.write_robot)
    if args.json:
        print(_dumps({"tdc_max_error_mm": r.tdc_max_error_mm,
                      "tdcac_max_error_mm": r.tdcac_max_error_mm,
                      "coulomb_friction_N": r.coulomb_friction_N, "gamma_rad_s": r.gamma_rad_s}))
    elif not args.quiet:
        s = r.setup
        print(f"F_c = {r.coulomb_friction_N:.4f} N; TDC {r.tdc_max_error_mm:.3f} mm "
              f"(paper {s.table2_tdc_mm:#.2g}); TDCAC {r.tdcac_max_error_mm:.4f} mm at gamma = "
              f"{r.gamma_rad_s:g} rad/s (paper {s.table2_tdcac_mm:#.2g}). "
              f"Report: {Path(args.out) / 'report.md'}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """`run SCENARIO`: simulate its controllers and write results, metrics, plots, animation."""
    from .runner import check_controllers, run_outputs
    from .scenario import load_scenario

    if args.live and args.json:
        raise ConfigError("--live", True, "cannot be combined with --json (the live viewer "
                          "waits for a browser and prints its URL; --json prints only JSON)")
    sc = load_scenario(args.scenario)
    names = check_controllers(sc, args.controllers.split(",") if args.controllers is not None
                              else None)
    bar = _Bar(args.quiet, sc.name)

    def prog(name: str, f: float) -> None:
        bar.set(round(f, 3), postfix=name)

    try:
        metrics = run_outputs(sc, args.out, names, animation=not args.no_animation,
                              progress=prog)
    finally:
        bar.close()
    if args.json:
        print(_dumps({"scenario": sc.name, "out": str(args.out), "controllers": metrics}))
    elif not args.quiet:
        for name, m in metrics.items():
            worst = max((x for x in m["max_abs_error"] if x is not None), default=None)
            print(f"{name:16s} max |e| {_fmt(worst, '.3e')} (worst joint)  "
                  f"{_divergence_text(m)}".rstrip())
        print(f"outputs in {args.out}")
    if args.live:
        from .result import Result
        from .viz.live import serve_live

        serve_live(sc.robot, Result.load(Path(args.out) / "result.npz"))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """`compare SCENARIO`: max |e| per joint (rad or m) per controller; with ``--out DIR``
    also DIR/compare.json."""
    from .runner import check_controllers, compare, write_json
    from .scenario import load_scenario

    sc = load_scenario(args.scenario)
    names = check_controllers(sc, args.controllers.split(",") if args.controllers is not None
                              else None)
    with _out_folder(args.out) as out:
        data = compare(sc, names)
        if out is not None:
            write_json(out / "compare.json", data)
    if args.json:
        print(_dumps(data))
    else:
        print(f"scenario {data['scenario']}: max |e| per joint ({', '.join(data['joints'])})")
        for name, c in data["controllers"].items():
            vals = " ".join(_fmt(x, ".2e") for x in c["max_abs_error"])
            print(f"  {name:16s} {vals} {_divergence_text(c)}".rstrip())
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
    """`sweep SCENARIO --param KEY=V1,V2`: the cartesian product of parameter values."""
    from .runner import sweep, write_json

    params = _params(args.param)
    _check("--scheduler-timeout", args.scheduler_timeout, 0.1, 3600, "seconds")
    with _out_folder(args.out) as out:
        bar = _Bar(args.quiet, "sweep")

        def prog(i: int, n: int) -> None:
            bar.set(i, n)

        try:
            data = sweep(args.scenario, params, args.controller, executor=args.executor,
                         workers=args.workers, scheduler=args.scheduler, progress=prog,
                         scheduler_timeout=args.scheduler_timeout)
        finally:
            bar.close()
        if out is not None:
            write_json(out / "sweep.json", data)
    if args.json:
        print(_dumps(data))
    elif not args.quiet:
        for row in data["runs"]:
            worst = max((x for x in row.get("max_abs_error") or [] if x is not None),
                        default=None)
            res = (_divergence_text(row) or row.get("error") or f"max |e| {_fmt(worst, '.3e')}")
            print(f"  {row['params']}  {res}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """`tune ROBOT`: suggested M_bar, the Hsia margin and the eq. 20 bound per joint."""
    from .robot import Robot
    from .tuning import eq20_bound, suggest_mbar

    for field, lo, hi, what in (("samples", 1, MAX_SAMPLES, "an integer"),
                                ("period", *PERIOD_RANGE, "seconds"),
                                ("gamma", 0.0, MAX_GAMMA, "rad/s"), ("seed", 0, 2**63 - 1, "an integer")):
        _check(f"--{field}", getattr(args, field), lo, hi, what)
    robot = Robot.load(args.robot)
    mbar, margin = suggest_mbar(robot, target=args.target, samples=args.samples, seed=args.seed)
    bound = eq20_bound(robot, args.period, args.gamma, samples=args.samples, seed=args.seed)
    data = {"robot": robot.name, "joints": robot.joint_names, "mbar": mbar.tolist(),
            "hsia": margin.to_dict(), "eq20_bound": bound.tolist(), "gamma": args.gamma,
            "period": args.period, "command_unit": robot.actuator.unit}
    if args.json:
        print(_dumps(data))
    else:
        print(f"{robot.name}: suggested M_bar (command units per acceleration), Hsia margin "
              f"{margin.norm:.3f} (spectral radius {margin.spectral_radius:.3f}) "
              f"over {margin.samples} configurations")
        for j, m, b in zip(robot.joint_names, mbar, bound):
            print(f"  {j:24s} M_bar {m:10.4g}   eq. 20 bound {b:10.4g}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """`view RESULT.npz`: re-export plots and the animation of a saved result."""
    from .io import ensure_dir, folder_lock
    from .result import Result
    from .robot import Robot
    from .runner import export_animation, export_plots

    r = Result.load(args.result)
    if len(r.t) == 0:
        raise ConfigError("result", str(args.result), "holds no sample (the run diverged at "
                          "t = 0), so there is nothing to plot")
    meta = r.metadata.get("robot")
    meta = meta if isinstance(meta, dict) else {}
    src: dict = meta["source"] if isinstance(meta.get("source"), dict) else {}
    name = src.get("robot_file") or src.get("urdf") or src.get("example_robot_data") or \
        meta.get("name")
    robot = Robot.load(str(name)) if not args.no_animation and name else None
    with folder_lock(args.out or Path(args.result).resolve().parent) as out:
        ensure_dir(out)
        export_plots({str(r.metadata.get("controller_key", "run")): r}, out)
        if robot is not None:
            export_animation(robot, r, out / "animation.html")
    if not args.quiet:
        print(f"plots{' and animation' if robot is not None else ''} written to {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = _Parser(prog="tdcac-arm", description="TDC / TDCAC for robot arms with "
                                "exact dry friction, on Pinocchio.")
    p.add_argument("--version", action="version", version=f"tdcac-arm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sp: argparse.ArgumentParser, out: str | None = None, out_help: str = "") -> None:
        sp.add_argument("--quiet", action="store_true", help="no progress bars or summaries")
        sp.add_argument("--json", action="store_true", help="machine-readable output on stdout")
        if out is not None or out_help:
            sp.add_argument("--out", default=out, help=out_help or f"output directory, replaced "
                            f"as a whole when the run completes (default {out})")

    sp = sub.add_parser("list", help="list robots, scenarios, controllers or trajectories")
    sp.add_argument("what", choices=["robots", "scenarios", "controllers", "trajectories"])
    common(sp)
    sp.set_defaults(func=cmd_list)

    sp = sub.add_parser("paper", help="reproduce the paper's linear-motor experiment")
    common(sp, "paper_out")
    sp.add_argument("--write-robot", action="store_true",
                    help="write the calibrated F_c into robots/linear_motor.toml (maintainers)")
    sp.set_defaults(func=cmd_paper)

    sp = sub.add_parser("run", help="run a scenario and write results, plots and animation")
    sp.add_argument("scenario", help="bundled scenario name or TOML path")
    sp.add_argument("--controllers", help="comma-separated subset of the scenario's controllers")
    sp.add_argument("--no-animation", action="store_true", help="skip animation.html")
    sp.add_argument("--live", action="store_true", help="serve the live meshcat viewer afterwards "
                    "(not with --json)")
    common(sp, "run_out")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("compare", help="compare controllers on a scenario")
    sp.add_argument("scenario")
    sp.add_argument("--controllers", help="comma-separated, e.g. tdc,tdcac (default: all)")
    common(sp, out_help="also write DIR/compare.json")
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("sweep", help="sweep scenario parameters (dotted keys)")
    sp.add_argument("scenario")
    sp.add_argument("--param", action="append", default=[],
                    help="KEY=V1,V2,... e.g. controllers.tdcac.gamma=1,10,100 (repeatable)")
    sp.add_argument("--controller", help="scenario controller to sweep (default: the first)")
    sp.add_argument("--executor", default="process", choices=["process", "serial", "dask", "batch"],
                    help="batch: step runs that differ only in controller gains together")
    sp.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://127.0.0.1:8786")
    sp.add_argument("--scheduler-timeout", type=float, default=10.0,
                    help="seconds to connect to the dask scheduler (default 10)")
    sp.add_argument("--workers", type=int, default=2,
                    help="processes (process) or threads (batch), 1-256; at most the CPU count "
                    "are used")
    common(sp, out_help="also write DIR/sweep.json")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("tune", help="suggest M_bar and check the stability bounds")
    sp.add_argument("robot", help="robot name or URDF/TOML path")
    sp.add_argument("--target", type=float, default=0.9, help="Hsia margin target (default 0.9)")
    sp.add_argument("--samples", type=int, default=200,
                    help=f"workspace samples, 1-{MAX_SAMPLES}")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--gamma", type=float, default=0.0, help="TDCAC gamma for eq. 20, rad/s")
    sp.add_argument("--period", type=float, default=1e-3, help="L, s")
    common(sp)
    sp.set_defaults(func=cmd_tune)

    sp = sub.add_parser("view", help="re-export plots and animation from a saved result")
    sp.add_argument("result", help="result .npz")
    sp.add_argument("--no-animation", action="store_true")
    common(sp, out_help="output directory (default: beside the result)")
    sp.set_defaults(func=cmd_view)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 I/O failure, 2 user error,
    130 interrupted, 143 terminated)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handled = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if handled else None
    try:
        return int(args.func(args) or 0)
    except TdcacError as exc:
        print(f"tdcac-arm: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except Terminated:
        print("tdcac-arm: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("tdcac-arm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # disk full, permissions changed mid-run: no traceback
        print(f"tdcac-arm: error: {' '.join(str(exc).split()) or type(exc).__name__}",
              file=sys.stderr)
        return 1
    finally:
        if handled:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
