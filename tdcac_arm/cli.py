"""The `tdcac-arm` command line (also `python -m tdcac_arm`).

User errors (bad names, values, files) print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from . import __version__
from .errors import TdcacError

__all__ = ["main"]


def _progress_bar(quiet: bool, desc: str, total: float = 1.0):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=quiet, leave=False, file=sys.stderr)


def cmd_list(args: argparse.Namespace) -> int:
    """`list robots|scenarios|controllers|trajectories`: names, as text or JSON."""
    from ._data import bundled_names
    from .controllers import CONTROLLERS
    from .robot_loading import bundled_robot_names, example_robot_data_names

    what = args.what
    if what == "robots":
        data = {"bundled": bundled_robot_names(), "example_robot_data": example_robot_data_names()}
    elif what == "scenarios":
        data = {"scenarios": bundled_names("scenarios")}
    elif what == "controllers":
        data = {"controllers": sorted(CONTROLLERS)}
    else:
        data = {"trajectories": bundled_names("trajectories")}
    if args.json:
        print(json.dumps(data))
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
        print(json.dumps({"tdc_max_error_mm": r.tdc_max_error_mm,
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
    from .runner import run_outputs
    from .scenario import load_scenario

    sc = load_scenario(args.scenario)
    names = args.controllers.split(",") if args.controllers else None
    bar = _progress_bar(args.quiet, sc.name, 1.0)

    def prog(name: str, f: float) -> None:
        bar.set_postfix_str(name)
        bar.n = round(f, 3)
        bar.refresh()

    metrics = run_outputs(sc, args.out, names, animation=not args.no_animation, progress=prog)
    bar.close()
    if args.live:
        from .result import Result
        from .viz.live import serve_live

        serve_live(sc.robot, Result.load(Path(args.out) / "result.npz"))
    if args.json:
        print(json.dumps({"scenario": sc.name, "out": str(args.out), "controllers": metrics}))
    elif not args.quiet:
        for name, m in metrics.items():
            worst = max(m["max_abs_error"])
            print(f"{name:16s} max |e| {worst:.3e} (worst joint)  "
                  f"{'DIVERGED' if m['diverged'] else ''}")
        print(f"outputs in {args.out}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """`compare SCENARIO`: max |e| per joint (rad or m) per controller, without files."""
    from .runner import compare
    from .scenario import load_scenario

    sc = load_scenario(args.scenario)
    names = args.controllers.split(",") if args.controllers else sc.controller_names
    for n in names:
        sc.controller(n)
    data = compare(sc, names)
    if args.json:
        print(json.dumps(data))
    else:
        print(f"scenario {data['scenario']}: max |e| per joint ({', '.join(data['joints'])})")
        for name, c in data["controllers"].items():
            vals = " ".join(f"{x:.2e}" for x in c["max_abs_error"])
            print(f"  {name:16s} {vals} {'DIVERGED' if c['diverged'] else ''}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """`sweep SCENARIO --param KEY=V1,V2`: the cartesian product of parameter values."""
    from .io import atomic_write_text, ensure_dir
    from .runner import parse_param, sweep

    params = dict(parse_param(p) for p in args.param)
    if not params:
        raise TdcacError("sweep needs at least one --param KEY=V1,V2,...")
    bar = _progress_bar(args.quiet, "sweep", 1.0)

    def prog(i: int, n: int) -> None:
        bar.total = n
        bar.n = i
        bar.refresh()

    data = sweep(args.scenario, params, args.controller, executor=args.executor,
                 workers=args.workers, scheduler=args.scheduler, progress=prog)
    bar.close()
    if args.out:
        atomic_write_text(ensure_dir(args.out) / "sweep.json", json.dumps(data, indent=2))
    if args.json:
        print(json.dumps(data))
    elif not args.quiet:
        for row in data["runs"]:
            res = ("DIVERGED" if row.get("diverged") else row.get("error") or
                   f"max |e| {max(row['max_abs_error']):.3e}")
            print(f"  {row['params']}  {res}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """`tune ROBOT`: suggested M_bar, the Hsia margin and the eq. 20 bound per joint."""
    from .robot import Robot
    from .tuning import eq20_bound, suggest_mbar

    robot = Robot.load(args.robot)
    mbar, margin = suggest_mbar(robot, target=args.target, samples=args.samples, seed=args.seed)
    bound = eq20_bound(robot, args.period, args.gamma, samples=args.samples, seed=args.seed)
    data = {"robot": robot.name, "joints": robot.joint_names, "mbar": mbar.tolist(),
            "hsia": margin.to_dict(), "eq20_bound": bound.tolist(), "gamma": args.gamma,
            "period": args.period, "command_unit": robot.actuator.unit}
    if args.json:
        print(json.dumps(data))
    else:
        print(f"{robot.name}: suggested M_bar (command units per acceleration), Hsia margin "
              f"{margin.norm:.3f} (spectral radius {margin.spectral_radius:.3f}) "
              f"over {margin.samples} configurations")
        for j, m, b in zip(robot.joint_names, mbar, bound):
            print(f"  {j:24s} M_bar {m:10.4g}   eq. 20 bound {b:10.4g}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """`view RESULT.npz`: re-export plots and the animation of a saved result."""
    from .io import ensure_dir
    from .result import Result
    from .robot import Robot
    from .runner import export_animation, export_plots

    r = Result.load(args.result)
    out = ensure_dir(args.out or Path(args.result).parent)
    export_plots({r.metadata.get("controller_key", "run"): r}, out)
    robot_meta = r.metadata.get("robot", {})
    src = robot_meta.get("source", {})
    name = src.get("robot_file") or src.get("urdf") or src.get("example_robot_data") or robot_meta.get("name")
    if not args.no_animation and name:
        export_animation(Robot.load(name), r, out / "animation.html")
    if not args.quiet:
        print(f"plots and animation written to {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = argparse.ArgumentParser(prog="tdcac-arm", description="TDC / TDCAC for robot arms with "
                                "exact dry friction, on Pinocchio.")
    p.add_argument("--version", action="version", version=f"tdcac-arm {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp: argparse.ArgumentParser, out: str | None = None) -> None:
        sp.add_argument("--quiet", action="store_true", help="no progress bars or summaries")
        sp.add_argument("--json", action="store_true", help="machine-readable output on stdout")
        if out is not None:
            sp.add_argument("--out", default=out, help=f"output directory (default {out})")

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
    sp.add_argument("--live", action="store_true", help="serve the live meshcat viewer afterwards")
    common(sp, "run_out")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("compare", help="compare controllers on a scenario")
    sp.add_argument("scenario")
    sp.add_argument("--controllers", help="comma-separated, e.g. tdc,tdcac (default: all)")
    common(sp)
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("sweep", help="sweep scenario parameters (dotted keys)")
    sp.add_argument("scenario")
    sp.add_argument("--param", action="append", default=[],
                    help="KEY=V1,V2,... e.g. controllers.tdcac.gamma=1,10,100 (repeatable)")
    sp.add_argument("--controller", help="scenario controller to sweep (default: the first)")
    sp.add_argument("--executor", default="process", choices=["process", "serial", "dask", "batch"],
                    help="batch: step runs that differ only in controller gains together")
    sp.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://127.0.0.1:8786")
    sp.add_argument("--workers", type=int, default=2, help="processes for --executor process")
    common(sp, None)
    sp.add_argument("--out", default=None, help="also write DIR/sweep.json")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("tune", help="suggest M_bar and check the stability bounds")
    sp.add_argument("robot", help="robot name or URDF/TOML path")
    sp.add_argument("--target", type=float, default=0.9, help="Hsia margin target (default 0.9)")
    sp.add_argument("--samples", type=int, default=200, help="workspace samples")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--gamma", type=float, default=0.0, help="TDCAC gamma for eq. 20, rad/s")
    sp.add_argument("--period", type=float, default=1e-3, help="L, s")
    common(sp)
    sp.set_defaults(func=cmd_tune)

    sp = sub.add_parser("view", help="re-export plots and animation from a saved result")
    sp.add_argument("result", help="result .npz")
    sp.add_argument("--no-animation", action="store_true")
    common(sp, None)
    sp.add_argument("--out", default=None, help="output directory (default: beside the result)")
    sp.set_defaults(func=cmd_view)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 user error, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except TdcacError as exc:
        print(f"tdcac-arm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdcac-arm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
