"""Fingerprint every bundled scenario's results and the paper reproduction.

Used to show that a refactor changes no number: run it before and after and diff the
outputs (`python studies/bit_identity.py > before.json`, ..., `diff before.json after.json`).
Each controller's saved result file is hashed byte for byte, and each array separately so a
difference can be located; the paper's JSON is included as it is.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from tdcac_arm._data import bundled_names
from tdcac_arm.scenario import load_scenario


def fingerprint() -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in bundled_names("scenarios"):
            sc = load_scenario(name)
            for ctl in sc.controller_names:
                r = sc.run(ctl)
                path = r.save(Path(tmp) / f"{name}_{ctl}.npz")
                entry = {"file": hashlib.sha256(path.read_bytes()).hexdigest()}
                with np.load(path) as z:
                    for k in sorted(z.files):
                        entry[k] = hashlib.sha256(np.ascontiguousarray(z[k]).tobytes()).hexdigest()[:16]
                entry["metrics"] = r.metrics(settle=sc.settle, window=sc.window).to_dict()
                out[f"{name}/{ctl}"] = entry
                print(f"{name}/{ctl} done", file=sys.stderr)
        from tdcac_arm.paper import run_paper

        d = run_paper(Path(tmp) / "paper", quiet=True)
        out["paper"] = json.loads((Path(tmp) / "paper" / "paper.json").read_text())
        out["paper_report"] = hashlib.sha256((Path(tmp) / "paper" / "report.md").read_bytes()).hexdigest()
        del d
    return out


if __name__ == "__main__":
    print(json.dumps(fingerprint(), indent=1, sort_keys=True, default=str))
