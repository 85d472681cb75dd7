"""Conformance across real files: every robot example-robot-data ships, as a user would try it.

For each name of :func:`tdcac_arm.robot_loading.example_robot_data_names`:

1. load it with ``Robot.from_example_robot_data`` (a floating root is fixed to the world,
   mimic joints are locked: see tdcac_arm/robot_models.py);
2. first classify it by the structure of the model as example-robot-data builds it: an
   **arm** is one kinematic chain, possibly ending in a gripper (one branch point after at
   least 3 joints, each branch at most 2 joints). A floating base with several branches is a
   legged robot, humanoid or aerial manipulator, a floating base alone a drone, a fixed
   base with several longer branches a hand, a dual-arm or a mobile manipulator: out of
   scope, with that reason. An arm that does not load says why (the loader's message:
   unsupported joint, impossible inertia, ...);
3. for an arm, suggest M_bar (``tuning.suggest_mbar``, Hsia target 0.9); where no target
   below 1 is reachable without armature, ``tuning.suggest_armature`` gives the armature
   that reaches it, and the runs use it;
4. run TDC and TDCAC (M_bar = half the suggestion, as the bundled scenarios; gamma = 300
   rad/s) on a short reversal reference: eq. 28 at 1 Hz for 0.6 s (one reversal), 0.05 rad (5 mm on a
   prismatic joint, at most a quarter of the range) about home pulled inside the limits.
   The robot is as the file gives it: no friction unless the file has some.

Writes the table into docs/robots.md (between the conformance markers) and the list of
names that load as arms into tdcac_arm/_conformance.py, which ``tdcac-arm list robots``
reads (so listing stays instant). Rerun after upgrading example-robot-data or Pinocchio:

    python studies/conformance.py            # about 3 minutes on one core
    python studies/conformance.py --only kinova so101   # print rows, write nothing
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from importlib.metadata import version
from pathlib import Path

import numpy as np

from tdcac_arm import Robot
from tdcac_arm.controllers import TDC, TDCAC
from tdcac_arm.errors import TdcacError, shorten
from tdcac_arm.io import atomic_write_text
from tdcac_arm.robot_loading import example_robot_data_names
from tdcac_arm.robot_models import _erd_load, floating_roots
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine, check_within_limits
from tdcac_arm.tuning import suggest_armature, suggest_mbar

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "robots.md"
TABLE_PY = ROOT / "tdcac_arm" / "_conformance.py"
START, END = "<!-- conformance:start -->", "<!-- conformance:end -->"
DURATION, FREQ, GAMMA, TARGET = 0.6, 1.0, 300.0, 0.9


def structure(model) -> tuple[bool, str]:
    """(is an arm, why not) from the kinematic tree of a loaded model (see the docstring)."""
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    leaves = [j for j in range(1, model.njoints) if not children[j]]
    if len(leaves) == 1:
        return True, ""
    points = [j for j in range(model.njoints) if len(children[j]) > 1]
    if len(points) == 1:
        depth = sum(1 for _ in _ancestors(model, points[0]))
        lengths = [sum(1 for _ in _ancestors(model, leaf)) - depth for leaf in leaves]
        if depth >= 3 and max(lengths) <= 2:
            return True, ""
    return False, f"{len(leaves)} kinematic branches"


def _ancestors(model, j: int):
    while j:
        yield j
        j = model.parents[j]


def out_of_scope(name: str) -> str:
    """Why the raw example-robot-data model is no arm, or "" (it is one, or fails to load:
    then loading it says why)."""
    try:
        raw = _erd_load(name).model
    except (ImportError, ValueError, RuntimeError, OSError):
        return ""
    roots = floating_roots(raw)
    if roots and raw.njoints - 1 == len(roots):
        return "a free body without joints (an aerial vehicle)"
    arm, branches = structure(raw)
    if arm:
        return ""
    if roots:
        return (f"floating base with {branches} (legs, arms or rotors): a legged robot, "
                "humanoid or aerial manipulator")
    return f"fixed base with {branches}: a hand, dual-arm or mobile manipulator"


def reference(robot: Robot) -> DecayingSine:
    """Eq. 28 at FREQ about home pulled inside the limits, small amplitude per joint kind."""
    amp = np.array([0.005 if k == "prismatic" else 0.05 for k in robot.joint_kinds])
    lo, hi = robot.lower, robot.upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    amp = np.minimum(amp, 0.25 * span)
    pad = amp * 1.5  # eq. 28's overshoot of A stays below 1.5 A
    offset = np.clip(robot.home, lo + pad, hi - pad)
    return DecayingSine.create(robot.n, amp, FREQ, offset)


def check(name: str) -> dict:
    """One row: what loads, tunes and runs (errors are the row's text, never raised)."""
    row: dict = {"robot": name, "joints": "", "loads": "", "tune": "", "tdc": "", "tdcac": "",
                 "arm": False}
    why = out_of_scope(name)
    if why:
        row["loads"] = f"out of scope: {why}"
        return row
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # mimic notes are in robot.source
            robot = Robot.from_example_robot_data(name)
    except (TdcacError, ImportError, ValueError, RuntimeError, OSError) as exc:
        row["loads"] = f"no: {shorten(' '.join(str(exc).split()), 160)}"
        return row
    kinds = robot.joint_kinds
    row["joints"] = f"{robot.n} (" + ", ".join(
        f"{kinds.count(k)} {k}" for k in ("revolute", "continuous", "prismatic") if k in kinds) + ")"
    notes = robot.source.get("notes", [])
    how = [w for w, key in (("root fixed", "floating root"), ("mimic locked", "mimics"))
           if any(key in n for n in notes)]
    row["arm"] = True
    row["loads"] = "yes" + (f" ({', '.join(how)})" if how else "")
    try:
        mbar, margin = suggest_mbar(robot, TARGET)
        row["tune"] = f"M_bar ok (margin {margin.norm:.2f})"
    except TdcacError:
        try:
            arm_ = suggest_armature(robot, TARGET)
        except TdcacError as exc:
            row["tune"] = f"unreachable: {exc}"[:120]
            return row
        robot = robot.with_params(armature=arm_)
        mbar, margin = suggest_mbar(robot, TARGET)
        row["tune"] = ("needs armature " + str([float(f"{a:.3g}") for a in arm_])
                       + f" (then margin {margin.norm:.2f})")
    ref = reference(robot)
    if not ref.amplitude.any():
        row["tdc"] = row["tdcac"] = "no run: every joint's range is [0, 0]"
        return row
    check_within_limits(ref, robot.lower, robot.upper, robot.joint_names)
    for key, ctrl in (("tdc", TDC(robot.n, mbar=0.5 * mbar)),
                      ("tdcac", TDCAC(robot.n, mbar=0.5 * mbar, gamma=GAMMA))):
        try:
            r = simulate(robot, ctrl, ref, DURATION, on_divergence="return")
        except TdcacError as exc:
            row[key] = f"error: {exc}"[:100]
            continue
        err = float(np.abs(r.error).max()) * 1e3
        row[key] = f"{err:.3g}" + (" (diverged)" if r.diverged else "")
    return row


def markdown(rows: list[dict]) -> str:
    head = ("| robot | joints | loads | tune (Hsia 0.9) | TDC max error, mrad (mm) | "
            "TDCAC max error, mrad (mm) |\n| --- | --- | --- | --- | --- | --- |\n")
    # max |e| over the joints and the run: mrad, or mm on a prismatic joint
    return head + "".join(f"| `{r['robot']}` | {r['joints']} | {r['loads']} | {r['tune']} | "
                          f"{r['tdc']} | {r['tdcac']} |\n" for r in rows)


def write(rows: list[dict]) -> None:
    erd, pin_v = version("example-robot-data"), version("pin")
    loads = [r["robot"] for r in rows if r["arm"] and r["tdc"] and not r["tdc"].startswith("error")]
    out = {r["robot"]: r["loads"] for r in rows if r["robot"] not in loads}
    atomic_write_text(TABLE_PY, '"""Generated by studies/conformance.py: which example-robot-data '
                      'names load here as arms.\n\nDo not edit; rerun the script."""\n\n'
                      f"EXAMPLE_ROBOT_DATA_VERSION = {erd!r}\nPINOCCHIO_VERSION = {pin_v!r}\n"
                      f"LOADS = {tuple(loads)!r}\nOUT_OF_SCOPE = {{\n"
                      + "".join(f"    {k!r}: {v!r},\n" for k, v in out.items()) + "}\n")
    text = DOC.read_text()
    block = (f"{START}\n\nGenerated by `python studies/conformance.py` (example-robot-data "
             f"{erd}, Pinocchio {pin_v}): {len(loads)} of {len(rows)} names load as arms; "
             f"{sum(1 for r in rows if r['tdcac'][:1].isdigit())} ran both controllers.\n\n"
             f"{markdown(rows)}\n{END}")
    if START in text:
        text = text[:text.index(START)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    atomic_write_text(DOC, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", help="check these names; print, write nothing")
    args = ap.parse_args(argv)
    names = args.only or example_robot_data_names()
    rows = []
    for name in names:
        t = time.perf_counter()
        rows.append(check(name))
        print(f"{name}: {rows[-1]['loads']} | {rows[-1]['tune']} | {rows[-1]['tdc']} | "
              f"{rows[-1]['tdcac']} ({time.perf_counter() - t:.1f} s)", file=sys.stderr)
    if args.only:
        print(markdown(rows))
    else:
        write(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
