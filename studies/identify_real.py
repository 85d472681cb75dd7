#!/usr/bin/env python
"""Friction identification on the shared measured data (../shared/data/friction): the tables
and figures of docs/identification.md.

For every file: each model (coulomb_viscous, stribeck, lugre, and auto) fitted on all its
rows, RMS over every row (as the data's README computes the published RMS) beside the
authors' published CV / Dahl / Stribeck / LuGre RMS; a parameter the data do not determine
is shown as "n/d (parameter)". Then out of sample: each Franka speed fitted, the other two
validated (and, for comparison, the three fitted together). Then the replay check: the written [friction] block reloaded and driven along the
logged velocity (Friction.kinetic / LuGre.step, what the plant applies) reproduces the
fitted friction; its RMS with and without the bias terms the plant does not apply.

Prints markdown on stdout; with --figures DIR writes the figures there.

Usage::

    python studies/identify_real.py --figures docs/figures/identification
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: threads only cost

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from tdcac_arm.identify import IdentificationError, identify  # noqa: E402
from tdcac_arm.identify_data import read_friction_log  # noqa: E402
from tdcac_arm.identify_toml import replay  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "friction"


def published_rms(readme: Path) -> dict[str, tuple[float | None, ...]]:
    """The data README's table of the authors' RMS per file: CV, Dahl, Stribeck, LuGre in
    N*m (None where it says "diverged"), read from its rows ``| file.csv.gz | ... |``."""
    out: dict[str, tuple[float | None, ...]] = {}
    for line in readme.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[0].endswith(".csv.gz"):
            out[cells[0]] = tuple(None if c == "diverged" else float(c) for c in cells[3:])
    return out


PUBLISHED = published_rms(DATA / "README.md") if (DATA / "README.md").is_file() else {}
MODELS = ("coulomb_viscous", "stribeck", "lugre", "auto")
FRANKA = ("franka_case3_slow.csv.gz", "franka_case3_middle.csv.gz", "franka_case3_high.csv.gz")


def _fit(data, model, **kw):
    try:
        return identify(data, model, **kw), None
    except IdentificationError as exc:
        return None, exc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--figures", help="folder for the figures")
    ap.add_argument("--fourier", type=int, default=0)
    args = ap.parse_args()
    files = {n: read_friction_log(Path(args.data) / n) for n in PUBLISHED}
    print(f"## In sample (fit on all rows of the file, RMS over every row, N*m; "
          f"--fourier {args.fourier})\n")
    print("| file | rows | stick rows | CV | Stribeck | LuGre | auto (model) | published best "
          "(CV / Dahl / Stribeck / LuGre) | auto <= best |")
    print("|---|---|---|---|---|---|---|---|---|")
    chosen = {}
    for name, d in files.items():
        cells = []
        for m in MODELS:
            t0 = time.perf_counter()
            r, err = _fit(d, m, fourier=args.fourier)
            dt = time.perf_counter() - t0
            if r is None:
                cells.append(f"n/d ({err.parameter})")
            else:
                txt = f"{r.fit[0].rms_Nm:.3f}"
                cells.append(txt + (f" ({r.model})" if m == "auto" else ""))
                if m == "auto":
                    chosen[name] = r
            print(f"<!-- {name} {m}: {dt:.1f} s -->")
        pub = PUBLISHED[name]
        best = min(x for x in pub if x is not None)
        stick = chosen[name].fit[0].stick_samples
        pub_txt = " / ".join("div." if x is None else f"{x:g}" for x in pub)
        ok = chosen[name].fit[0].rms_Nm <= best
        print(f"| {name} | {len(d.t)} | {stick} | {' | '.join(cells)} | {best:g} ({pub_txt}) "
              f"| {'yes' if ok else 'NO'} |")

    print("\n## Out of sample (fit on one Franka speed, RMS over every row of each file, "
          "N*m)\n")
    print("| model | fitted on | slow | middle | high |")
    print("|---|---|---|---|---|")
    for m in ("coulomb_viscous", "stribeck", "lugre"):
        for name in FRANKA:
            others = [files[o] for o in FRANKA if o != name]
            r, err = _fit(files[name], m, validate=others, fourier=args.fourier)
            if r is None:
                print(f"| {m} | {name} | n/d ({err.parameter}) | | |")
                continue
            rms = {f.file: f.rms_Nm for f in r.fit + r.validation}
            print(f"| {m} | {name.split('_')[-1].split('.')[0]} | " + " | ".join(
                (f"**{rms[o]:.3f}**" if o == name else f"{rms[o]:.3f}") for o in FRANKA) + " |")
        r, err = _fit([files[o] for o in FRANKA], m, fourier=args.fourier)
        if r is None:
            print(f"| {m} | all three | n/d ({err.parameter}) | | |")
        else:
            print(f"| {m} | all three | " + " | ".join(f"**{f.rms_Nm:.3f}**" for f in r.fit) + " |")
    print("\n(bold: a fitted file)\n")

    print("## Replay: the written block driven along the logged velocity\n")
    print("| file | model | fit RMS | replay RMS (plant + bias terms) | replay RMS (plant "
          "terms only) |")
    print("|---|---|---|---|---|")
    for name, r in chosen.items():
        plant, total = replay(r, files[name])
        tau = files[name].tau
        print(f"| {name} | {r.model} | {r.fit[0].rms_Nm:.4f} | "
              f"{np.sqrt(np.mean((total - tau) ** 2)):.4f} | "
              f"{np.sqrt(np.mean((plant - tau) ** 2)):.4f} |")

    if args.figures:
        from tdcac_arm.viz.identify_plots import plot_identified_time, plot_identified_velocity
        from tdcac_arm.viz.plots import save_figure

        out = Path(args.figures)
        out.mkdir(parents=True, exist_ok=True)
        mid = files["franka_case3_middle.csv.gz"]
        others = [files[o] for o in FRANKA if o != "franka_case3_middle.csv.gz"]
        for m in ("stribeck", "lugre"):
            r = identify(mid, m, validate=others)
            save_figure(plot_identified_velocity(r, [mid, *others]),
                        out / f"franka_{m}_velocity.png", dpi=110)
            save_figure(plot_identified_time(r, [mid, *others]), out / f"franka_{m}_time.png",
                        dpi=110)
        z = files["fairino_zhixian_slow.csv.gz"]
        for m in ("coulomb_viscous", "lugre"):
            r = identify(z, m)
            save_figure(plot_identified_velocity(r, [z]), out / f"fairino_zhixian_{m}_velocity.png",
                        dpi=110)
            save_figure(plot_identified_time(r, [z]), out / f"fairino_zhixian_{m}_time.png",
                        dpi=110)


if __name__ == "__main__":
    main()
