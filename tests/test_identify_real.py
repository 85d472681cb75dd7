"""Identification on measured friction nobody here produced (../shared/data/friction: a
Franka Panda joint 2 at three speeds, a FAIRINO arm's joints 1-3 at slow speed): on every
file the RMS over every row of the ``auto`` fit (of the models the data determine, the
one with the lowest RMS) is at most the best RMS of the publishing
authors' classical models (CV, Dahl, Stribeck, LuGre; their README) on that file.

Kept fast: each file is fitted on a decimated copy (every k-th row, at most ~2000 rows)
and evaluated on every row of the full file, as the README computes its RMS. The full
fits, the out-of-sample table and the figures: studies/identify_real.py and
docs/identification.md."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tdcac_arm.identify import identify
from tdcac_arm.identify_data import read_friction_log
from tdcac_arm.identify_toml import replay

_spec = importlib.util.spec_from_file_location(
    "identify_real", Path(__file__).resolve().parents[1] / "studies" / "identify_real.py")
_study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_study)
DATA, PUBLISHED = _study.DATA, _study.PUBLISHED  # the README's table of published RMS

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"no measured data in {DATA}")


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_fit_beats_the_published_best_on_every_file(name):
    d = read_friction_log(DATA / name)
    assert len(d.t) > 10_000
    k = int(np.ceil(len(d.t) / 2000))
    r = identify(d.every(k), "auto")
    rms = float(np.sqrt(np.mean((r.predict(d) - d.tau) ** 2)))
    best = min(x for x in PUBLISHED[name] if x is not None)
    assert rms <= best, (name, rms, best)
    # replay: the written block, reloaded and driven along the logged velocity by what the
    # plant applies (LuGre.step / Friction.kinetic) plus the stated bias, gives that RMS
    _, replayed = replay(r, d)
    assert float(np.sqrt(np.mean((replayed - d.tau) ** 2))) == pytest.approx(rms, rel=1e-12)


def test_auto_takes_the_lowest_rms_not_the_first_determined():
    # Franka high run: LuGre is determined but Stribeck fits better (docs table: 0.381 vs
    # 0.384 on all rows); auto used to take LuGre because it is tried first
    d = read_friction_log(DATA / "franka_case3_high.csv.gz")
    r = identify(d.every(int(np.ceil(len(d.t) / 2000))), "auto")
    assert r.model == "stribeck"
    note = next(n for n in r.notes if n.startswith("lugre"))
    worse, best = (float(x) for x in note.split("RMS ")[1].split(" of")[0].split(" > "))
    assert best == pytest.approx(r.fit[0].rms_Nm, rel=1e-3) and worse > best
