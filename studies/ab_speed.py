"""Paired A/B speed of this checkout against another git revision, in one process.

    python studies/ab_speed.py [--ref HEAD] [--repeats 7] [--duration 2.0]

The package as of ``--ref`` is extracted (``git archive``) into a temporary folder as
``tdcac_arm_ref`` beside links to the bundled data, and imported next to the working copy;
each measurement then alternates A (ref) and B (working copy) ``--repeats`` times (ABBA),
so both see the same machine load, and reports ratios B/A of the CPU times of this process
(``time.process_time``: the loops are single-threaded, and on a shared machine CPU time is
what another process's load disturbs least; < 1: B is faster). Measured: the ``ur5_reversals`` scenario with TDCAC (``--duration`` s
simulated, the closed loop the benchmarks time), the bare plant of the UR5 and the linear
motor (steps under a held torque, far from the joint limits) and the UR5 batch plant.
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def extract(ref: str, into: Path) -> None:
    """The package at ``ref`` as ``into/tdcac_arm_ref`` (data folders linked beside it)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "tdcac_arm"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "tdcac_arm").rename(into / "tdcac_arm_ref")
    for name in ("robots", "trajectories", "scenarios"):
        (into / name).symlink_to(ROOT / name)


def scenario_time(pkg: str, duration: float) -> float:
    scenario = importlib.import_module(f"{pkg}.scenario")
    sc = scenario.load_scenario("ur5_reversals", {"duration": duration, "settle": 0.0})
    t0 = time.process_time()
    sc.run("tdcac")
    return time.process_time() - t0


def plant_time(pkg: str, robot_name: str, steps: int) -> float:
    mod = importlib.import_module(pkg)
    robot = mod.Robot.load(robot_name)
    plant = mod.Plant(robot, 1e-4)
    # the UR5 from rest under a small torque (it sticks: the LCP path); the motor sliding at
    # a steady 1 mm/s (drive = friction + damping: the fast path); both far from the limits
    if robot.n > 1:
        tau, v0 = np.full(robot.n, 0.5), np.full(robot.n, 1e-3)
    else:
        v0 = np.array([1e-3])
        tau = robot.friction.coulomb + (robot.friction.viscous + robot.actuator.damping) * v0
    plant.reset(q=robot.home, v=v0)
    t0 = time.process_time()
    plant.hold(tau, steps)
    return time.process_time() - t0


def batch_time(pkg: str, runs: int, steps: int) -> float:
    """BatchPlant of the UR5: ``runs`` runs from rest under small torques (sticking: the LCP)."""
    mod = importlib.import_module(f"{pkg}.batch")
    robot = importlib.import_module(pkg).Robot.load("ur5")
    plant = mod.BatchPlant(robot, 1e-4, runs)
    plant.reset(robot.home)
    tau = np.ascontiguousarray(np.linspace(0.1, 1.0, runs)[:, None] * np.ones(robot.n))
    t0 = time.process_time()
    plant.hold(tau, steps)
    return time.process_time() - t0


def paired(fn, repeats: int) -> dict:
    """CPU times of ``fn(package)`` for A and B in ABBA order (no position favoured): the
    medians, the ratio of the minima (the least disturbed runs of a shared machine) and the
    median of the paired ratios."""
    fn("tdcac_arm_ref"), fn("tdcac_arm")  # compile, warm caches
    a, b = [], []
    for r in range(repeats):
        first, second = ("tdcac_arm_ref", "tdcac_arm") if r % 2 == 0 else ("tdcac_arm", "tdcac_arm_ref")
        x, y = fn(first), fn(second)
        a.append(x if r % 2 == 0 else y)
        b.append(y if r % 2 == 0 else x)
    ratios = [y / x for x, y in zip(a, b)]
    return {"ref_median_s": statistics.median(a), "new_median_s": statistics.median(b),
            "ratio_of_minima": min(b) / min(a), "median_paired_ratio": statistics.median(ratios)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default="HEAD")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--duration", type=float, default=2.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        extract(args.ref, Path(tmp))
        sys.path.insert(0, tmp)
        out = {
            "ur5_reversals_tdcac": paired(lambda p: scenario_time(p, args.duration), args.repeats),
            "ur5_plant_5k_steps": paired(lambda p: plant_time(p, "ur5", 5000), args.repeats),
            "motor_plant_100k_steps": paired(lambda p: plant_time(p, "linear_motor", 100000),
                                             args.repeats),
            "ur5_batch_64_runs_200_steps": paired(lambda p: batch_time(p, 64, 200), args.repeats),
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
