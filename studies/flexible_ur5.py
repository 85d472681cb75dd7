"""TDC against TDCAC on the UR5 of ``ur5_reversals`` with one geared elbow: a harmonic drive
(N = 100) whose rotor inertia is the elbow's armature moved behind the gear, flexible
(k = 1e5 or 1e4 N m/rad) and/or backlashed (1 arcmin), tdcac_arm.gears. The controllers are
the scenario's (M_bar from the rigid robot, as a user would tune them); the link-side friction
is the robot file's. Prints the elbow's and the worst other joint's max / RMS error after the
settle, mrad, and the elbow's gear resonance.

    python studies/flexible_ur5.py [--duration 2.0] [--sweep] [--json out.json]
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import pinocchio as pin

from tdcac_arm.io import atomic_write_text
from tdcac_arm.scenario import load_scenario
from tdcac_arm.simulation import simulate

ELBOW, N = 2, 100.0
ARCMIN = np.radians(1 / 60)
CASES = {  # name: (stiffness N m/rad, backlash rad total); None: the rigid elbow
    "rigid": None,
    "k=1e5": (1e5, 0.0),
    "k=1e4": (1e4, 0.0),
    "k=1e5, backlash 1'": (1e5, ARCMIN),
    "k=1e4, backlash 1'": (1e4, ARCMIN),
}
SWEEP = {f"k={k:.0e}": (k, 0.0) for k in (1e8, 1e7, 1e6, 3e5)}  # --sweep: stiffer gears
ZETA = 0.05  # damping ratio of the gear's relative mode (assumed; harmonic drives: 0.02-0.1)


def geared(robot, stiffness: float, backlash: float) -> tuple:
    """``robot`` with its elbow's armature behind a gear; returns (robot, c, w_r rad/s)."""
    arm = robot.armature.copy()
    jr = float(arm[ELBOW])  # the reflected rotor inertia N^2 J_m
    arm[ELBOW] = 0.0
    q = robot.home
    m_inv = pin.computeMinverse(robot.model, robot.model.createData(), robot.configuration(q))
    jl = 1.0 / m_inv[ELBOW, ELBOW] - jr  # the link's apparent inertia without the rotor
    mu = 1.0 / (1.0 / jl + 1.0 / jr)
    c = 2 * ZETA * np.sqrt(stiffness * mu)
    one = np.zeros(robot.n)
    one[ELBOW] = 1.0
    act = {"motor_inertia": (jr / N**2 * one).tolist(),
           "gear_ratio": np.where(one > 0, N, 1.0).tolist(),
           "gear_stiffness": (stiffness * one).tolist(), "gear_damping": (c * one).tolist(),
           "backlash": (backlash * one).tolist()}
    return robot.with_params(armature=arm, actuator=act), c, np.sqrt(stiffness / mu)


def study(duration: float, cases: dict) -> list[dict]:
    sc = load_scenario("ur5_reversals", {"duration": duration})
    rows = []
    for case, spec in cases.items():
        robot, c, w_r = (sc.robot, 0.0, float("inf")) if spec is None else geared(sc.robot, *spec)
        for name in ("tdc", "tdcac"):
            r = simulate(robot, sc.controller(name), sc.trajectory, duration,
                         options=sc.options, on_divergence="return")
            met = r.metrics(settle=sc.settle)
            mx, rms = np.asarray(met.max_abs_error) * 1e3, np.asarray(met.rms_error) * 1e3
            others = [j for j in range(robot.n) if j != ELBOW]
            rows.append({"case": case, "controller": name, "diverged": bool(met.diverged),
                         "gear_damping": c, "resonance_rad_s": w_r,
                         "elbow_max_mrad": float(mx[ELBOW]), "elbow_rms_mrad": float(rms[ELBOW]),
                         "others_max_mrad": float(mx[others].max()),
                         "others_rms_mrad": float(rms[others].max())})
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--duration", type=float, default=2.0)
    p.add_argument("--sweep", action="store_true", help="also k = 1e8, 1e7, 1e6, 3e5 N m/rad")
    p.add_argument("--json", help="also write the rows to this JSON file")
    a = p.parse_args(argv)
    rows = study(a.duration, {**CASES, **(SWEEP if a.sweep else {})})
    print(f"UR5 ur5_reversals, {a.duration:g} s, elbow geared N = {N:g}, zeta = {ZETA}: "
          "max / RMS |e| after the settle, mrad")
    print("| elbow | w_r rad/s | controller | elbow | worst other joint |")
    print("|---|---|---|---|---|")
    for r in rows:
        flag = " (diverged)" if r["diverged"] else ""
        print(f"| {r['case']} | {r['resonance_rad_s']:.0f} | {r['controller']} | "
              f"{r['elbow_max_mrad']:.3f} / {r['elbow_rms_mrad']:.3f}{flag} | "
              f"{r['others_max_mrad']:.3f} / {r['others_rms_mrad']:.3f} |")
    if a.json:
        atomic_write_text(a.json, json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
