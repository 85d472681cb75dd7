"""One hour of simulated time: the linear motor under TDCAC at 1 kHz (10 plant substeps).

Logging is decimated (log_every) so memory stays bounded; the error statistics in
result.metadata["all_samples"] still cover every sample. Shows a progress bar on stderr
when it is a terminal (none in a log); prints the max |error| (mm), the peak memory and
the wall time.

    python examples/long_run.py [--hours 1.0] [--log-every 1000]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np
from tqdm import tqdm

from tdcac_arm import Robot
from tdcac_arm.controllers import TDCAC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--log-every", type=int, default=1000)
    args = p.parse_args(argv)
    motor = Robot.load("linear_motor")
    t0 = time.perf_counter()
    # progress: simulated fraction in %, on stderr only when it is a terminal
    with tqdm(total=100, unit="%", desc="simulating", file=sys.stderr, leave=False,
              disable=not sys.stderr.isatty(), bar_format="{l_bar}{bar}| {n:.0f}/100% "
              "[{elapsed}<{remaining}]") as bar:
        def progress(f: float) -> None:
            bar.n = 100 * f
            bar.refresh()

        r = simulate(motor, TDCAC(1, mbar=0.3, gamma=1333.0),
                     load_trajectory("paper_decaying_sine", 1), args.hours * 3600.0,
                     log_every=args.log_every, progress=progress)
    wall = time.perf_counter() - t0
    stats = r.metadata["all_samples"]
    out = {"simulated_s": args.hours * 3600.0, "wall_s": wall, "samples": stats["samples"],
           "logged_samples": int(r.t.size), "max_abs_error_mm": stats["max_abs_error"][0] * 1e3,
           "rms_error_mm": stats["rms_error"][0] * 1e3,
           "last_hour_fraction_max_mm": float(np.abs(r.error[r.t > r.t[-1] * 0.9]).max() * 1e3),
           "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    for k, v in out.items():
        print(f"{k:28s} {v:.6g}" if isinstance(v, float) else f"{k:28s} {v}")
    return out


if __name__ == "__main__":
    main()
