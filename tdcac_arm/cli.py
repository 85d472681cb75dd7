"""The `tdcac-arm` command line (also `python -m tdcac_arm`).

User errors (bad names, values, options, files) print one line on stderr and exit with
status 2; Ctrl-C exits 130 and SIGTERM 143, each with one line, after the output folder
was left as it was (see tdcac_arm.outdir.output_transaction). Every value is checked before
the long work starts. JSON output (``--json``, every subcommand) is strict: never NaN or
Infinity (null plus a reason), SI units. Text output is tables with joint names and units
(mrad or mm per joint kind); ``--quiet`` hides progress bars only, which are drawn only
when stderr is a terminal and are cleared before an error is printed.

The subcommand handlers live in tdcac_arm.commands; this module keeps the parser, main()
and the error and exit handling.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any, NoReturn, Sequence

from . import __version__
from .commands import (MAX_SAMPLES, Terminated, cmd_compare, cmd_identify, cmd_list, cmd_paper,
                       cmd_run, cmd_sweep, cmd_tune, cmd_view)
from .console import close_bars
from .errors import TdcacError

__all__ = ["main"]


def _on_sigterm(signum: int, frame: Any) -> NoReturn:
    raise Terminated


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line errors (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        where = self.prog.removeprefix("tdcac-arm").strip()
        print(f"tdcac-arm: error: {where + ': ' if where else ''}{message} (see {self.prog} "
              "--help)", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = _Parser(prog="tdcac-arm", description="TDC / TDCAC for robot arms with "
                                "exact dry friction, on Pinocchio.")
    p.add_argument("--version", action="version", version=f"tdcac-arm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sp: argparse.ArgumentParser, out: str | None = None, out_help: str = "") -> None:
        sp.add_argument("--quiet", action="store_true", help="no progress bars (summaries "
                        "still print; bars are drawn only when stderr is a terminal)")
        sp.add_argument("--json", action="store_true", help="machine-readable output on stdout")
        if out is not None or out_help:
            sp.add_argument("--out", default=out, help=out_help or f"output directory, replaced "
                            f"as a whole when the run completes (default {out})")

    def figure_formats(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--formats", help="figure formats, comma-separated from png, svg, pdf "
                        "(default png)")

    sp = sub.add_parser("list", help="list robots, scenarios, controllers or trajectories")
    sp.add_argument("what", choices=["robots", "scenarios", "controllers", "trajectories"])
    common(sp)
    sp.set_defaults(func=cmd_list)

    sp = sub.add_parser("paper", help="reproduce the paper's linear-motor experiment")
    common(sp, "paper_out")
    sp.add_argument("--write-robot", action="store_true",
                    help="write the calibrated F_c into robots/linear_motor.toml (maintainers)")
    sp.add_argument("--sensitivity", action="store_true",
                    help="also the one-effect-at-a-time study of the TDCAC gap (a few minutes; "
                         "paper.json \"sensitivity\")")
    sp.set_defaults(func=cmd_paper)

    sp = sub.add_parser("run", help="run a scenario and write results, plots and animation")
    sp.add_argument("scenario", help="bundled scenario name or TOML path")
    sp.add_argument("--controllers", help="comma-separated subset of the scenario's controllers")
    sp.add_argument("--no-animation", action="store_true", help="skip animation.html")
    figure_formats(sp)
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
    sp.add_argument("--controller", help="scenario controller to sweep (default: the one the "
                    "controllers.<key>.* parameters name, else the first)")
    sp.add_argument("--executor", default="process", choices=["process", "serial", "dask", "batch"],
                    help="batch: step runs that differ only in controller gains together")
    sp.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://127.0.0.1:8786")
    sp.add_argument("--scheduler-timeout", type=float, default=None,
                    help="seconds to connect to the dask scheduler (default 10; dask only)")
    sp.add_argument("--workers", type=int, default=2,
                    help="processes (process) or threads (batch), 1-256; at most the CPU count "
                    "are used")
    figure_formats(sp)
    common(sp, out_help="also write DIR/sweep.json and the sweep plot")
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

    sp = sub.add_parser("view", help="re-export plots and animation from saved results")
    sp.add_argument("results", nargs="+", metavar="RESULT",
                    help="result_<name>.npz files or run folders (every result in them)")
    sp.add_argument("--no-animation", action="store_true")
    figure_formats(sp)
    common(sp, out_help="output directory (default: the folder of the first result)")
    sp.set_defaults(func=cmd_view)

    sp = sub.add_parser("identify", help="identify a joint's friction model from measured data")
    sp.add_argument("files", nargs="+", metavar="FILE", help="CSV or CSV.gz logs to fit")
    sp.add_argument("--model", required=True, help="coulomb_viscous, stribeck, lugre or auto (of "
                    "those the data determine, the lowest RMS; a tie keeps lugre, then stribeck)")
    sp.add_argument("--validate", nargs="+", metavar="FILE", help="logs evaluated, not fitted")
    sp.add_argument("--fourier", type=int, default=0, help="K Fourier terms in position "
                    "(a bias the plant does not apply; default 0)")
    sp.add_argument("--columns", help="column names per role, e.g. time=t,position=q,"
                    "velocity=qd,torque=tau (with --robot: prefixes, e.g. position=pos_)")
    sp.add_argument("--robot", help="model-based mode: the files log q_J, dq_J, [ddq_J], tau_J "
                    "of every joint J; friction = tau - RNEA")
    sp.add_argument("--joint", help="the joint identified (with --robot; else a label)")
    sp.add_argument("--stick-velocity", type=float, default=None,
                    help="|v| below it is stick, rad/s or m/s (default: 3 x the velocity "
                    "noise per file)")
    figure_formats(sp)
    common(sp, out_help="also write DIR/identify.json, friction.toml and the figures")
    sp.set_defaults(func=cmd_identify)
    return p


def _safe_streams() -> None:
    """stdout and stderr never fail on a character their encoding lacks (a scenario name
    under PYTHONIOENCODING=ascii): it is printed as a backslash escape."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):  # replaced or closed stream
            pass


def _one_line_warnings() -> Any:
    """Python warnings (ours, numpy's, matplotlib's) as one line each,
    ``tdcac-arm: warning: MESSAGE``, without source lines or paths; each once."""
    import contextlib
    import warnings

    @contextlib.contextmanager
    def scope() -> Any:
        old_format = warnings.formatwarning
        with warnings.catch_warnings():  # the filters are left as they are
            seen: set[str] = set()
            old_show = warnings.showwarning

            def show(message: Any, category: Any, filename: str, lineno: int,
                     file: Any = None, line: Any = None) -> None:
                text = " ".join(str(message).split())
                if text in seen:
                    return
                seen.add(text)
                close_bars()
                try:
                    print(f"tdcac-arm: warning: {text}", file=file or sys.stderr)
                except (OSError, ValueError):
                    pass

            warnings.formatwarning = lambda message, *a, **k: \
                f"tdcac-arm: warning: {' '.join(str(message).split())}\n"
            warnings.showwarning = show
            try:
                yield
            finally:
                warnings.showwarning = old_show
                warnings.formatwarning = old_format

    return scope()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 I/O failure, 2 user error,
    130 interrupted, 143 terminated)."""
    _safe_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    handled = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if handled else None
    try:
        with _one_line_warnings():
            return int(args.func(args) or 0)
    except TdcacError as exc:
        close_bars()
        print(f"tdcac-arm: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except Terminated:
        close_bars()
        print("tdcac-arm: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        close_bars()
        print("tdcac-arm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # disk full, permissions changed mid-run: no traceback
        close_bars()
        print(f"tdcac-arm: error: {' '.join(str(exc).split()) or type(exc).__name__}",
              file=sys.stderr)
        return 1
    finally:
        if handled:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
