"""docs/trajectories.md: every TOML example builds its kind on the UR5, every kind has one,
the Python class of the page runs in simulate, and examples/custom_reference.py runs."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tdcac_arm import Robot
from tdcac_arm._data import data_dir
from tdcac_arm.trajectory import TRAJECTORY_SCHEMA, trajectory_from_dict

ROOT = Path(__file__).parent.parent
DOC = (ROOT / "docs" / "trajectories.md").read_text()
TOML = re.findall(r"```toml\n(.*?)```", DOC, re.S)
PYTHON = re.findall(r"```python\n(.*?)```", DOC, re.S)


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.mark.parametrize("text", TOML, ids=[re.search(r'type = "(\w+)"', t).group(1) for t in TOML])
def test_every_toml_example_builds(text, ur5):
    spec = tomllib.loads(text)["trajectory"]
    n = 1 if spec["type"] == "decaying_sine" else ur5.n
    traj = trajectory_from_dict(spec, n, robot=ur5 if n > 1 else None,
                                base_dir=data_dir("trajectories"))
    q, qd, qdd = traj.sample(np.linspace(0, 1, 5)[:, None])
    assert q.shape == (5, n) and np.isfinite(q).all() and traj.to_dict()["type"] == spec["type"]


def test_every_kind_has_an_example():
    shown = {tomllib.loads(t)["trajectory"]["type"] for t in TOML}
    assert shown == set(TRAJECTORY_SCHEMA.variants)


def test_the_page_class_runs_in_simulate(motor):
    from tdcac_arm.controllers import TDC
    from tdcac_arm.simulation import simulate

    scope: dict = {}
    exec(PYTHON[0], scope)
    ref = scope["Square"](1, 0.005, 0.5, [0.0])
    r = simulate(motor, TDC(1, mbar=0.3), ref, 0.2, substeps=2)
    assert r.metadata["trajectory"]["type"] == "custom"
    np.testing.assert_allclose(r.q_ref[:, 0], ref.sample(r.t[:, None])[0][:, 0], rtol=0,
                               atol=1e-15)
    assert np.abs(r.q_ref[0]).max() == 0.0  # blended in from rest


def test_custom_reference_example_runs():
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "custom_reference.py"),
                           "--smoke"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "max tool error" in proc.stdout
