"""studies/conformance.py and what it generates (issue 14): the docs/robots.md table and the
static list behind `tdcac-arm list robots` agree with each other and with a fresh run."""

from __future__ import annotations

import sys
from pathlib import Path

import pinocchio as pin
import pytest

from tdcac_arm import _conformance
from tdcac_arm.robot_loading import example_robot_data_names

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "studies"))
import conformance  # noqa: E402


def table_rows() -> dict[str, list[str]]:
    text = (ROOT / "docs" / "robots.md").read_text()
    block = text[text.index(conformance.START):text.index(conformance.END)]
    rows = {}
    for line in block.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells
    return rows


def test_table_and_list_cover_every_name_once():
    rows = table_rows()
    names = example_robot_data_names()
    assert sorted(rows) == names
    assert set(_conformance.LOADS) | set(_conformance.OUT_OF_SCOPE) == set(names)
    assert not set(_conformance.LOADS) & set(_conformance.OUT_OF_SCOPE)
    for name in _conformance.LOADS:  # listed means: loads and ran both controllers
        assert rows[name][2].startswith("yes") and rows[name][4] and "error" not in rows[name][4]
    for name, why in _conformance.OUT_OF_SCOPE.items():
        assert rows[name][2] == why and not why.startswith("yes")


def test_structure_classifies_arms_grippers_and_branches():
    def chain(parents):
        model = pin.Model()
        ids = [0]
        for p in parents:
            ids.append(model.addJoint(ids[p], pin.JointModelRZ(), pin.SE3.Identity(), f"j{len(ids)}"))
        return model

    assert conformance.structure(chain([0, 1, 2]))[0]              # one chain
    assert conformance.structure(chain([0, 1, 2, 3, 3]))[0]        # a 2-finger gripper
    assert not conformance.structure(chain([0, 0, 1, 2]))[0]       # two arms on a base
    assert conformance.structure(chain([0, 1, 2, 2, 4, 5]))[1] == "2 kinematic branches"


@pytest.mark.parametrize("name", ["so101", "talos"])
def test_a_fresh_run_reproduces_the_committed_row(name):
    """Deterministic (seeded tuning samples, fixed reference): rerunning the script's check
    gives the table's row, so the table is regenerated, not written by hand."""
    if _conformance.EXAMPLE_ROBOT_DATA_VERSION != conformance.version("example-robot-data"):
        pytest.skip("the table was generated with another example-robot-data")
    row = conformance.check(name)
    cells = table_rows()[name]
    assert [row["joints"], row["loads"], row["tune"], row["tdc"], row["tdcac"]] == cells[1:]
