"""tdcac_arm.task_space: errors at the tool by forward kinematics against closed forms (a
rotation of the base joint moves the tool on a circle about the base axis), and the runner's
task_space block for the bundled ur5_circle."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from tdcac_arm import Robot
from tdcac_arm.task_space import task_space_metrics, tool_poses


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


def _fake(q, q_ref, t, frame="tool0"):
    return SimpleNamespace(t=t, q=q, q_ref=q_ref, metadata={"trajectory": {"type": "circle",
                                                                           "frame": frame}})


def test_base_rotation_error_is_the_chord_and_the_angle(ur5):
    t = np.linspace(0, 1, 11)
    q_ref = np.tile(ur5.home, (11, 1))
    delta = np.linspace(0, 2e-3, 11)  # rad on shoulder_pan (axis z through the origin)
    q = q_ref.copy()
    q[:, 0] += delta
    P, _ = tool_poses(ur5, "tool0", q_ref[:1])
    rho = np.hypot(P[0, 0], P[0, 1])  # distance of the tool from the base axis
    m = task_space_metrics(_fake(q, q_ref, t), ur5, settle=0.25)
    chord = 2 * rho * np.sin(delta[t >= 0.25] / 2)
    assert m["frame"] == "tool0" and m["samples"] == 8
    assert m["max_position_error_mm"] == pytest.approx(chord.max() * 1e3, rel=1e-9)
    assert m["rms_position_error_mm"] == pytest.approx(np.sqrt(np.mean(chord**2)) * 1e3, rel=1e-9)
    assert m["max_orientation_error_mrad"] == pytest.approx(2.0, rel=1e-9)


def test_joint_references_have_no_task_space_block(ur5):
    r = _fake(np.zeros((2, 6)), np.zeros((2, 6)), np.array([0.0, 0.1]))
    r.metadata = {"trajectory": {"type": "sine"}}
    assert task_space_metrics(r, ur5) is None
    m = task_space_metrics(r, ur5, frame="tool0", settle=1.0)
    assert m["max_position_error_mm"] is None and "no sample after 1 s" in m["null_reason"]


def test_ur5_circle_run_writes_the_task_space_block(tmp_path):
    from tdcac_arm.console import metrics_tables
    from tdcac_arm.result import Result
    from tdcac_arm.runner import run_outputs
    from tdcac_arm.scenario import load_scenario

    sc = load_scenario("ur5_circle", {"duration": 1.0})
    metrics = run_outputs(sc, tmp_path / "out", plots=False, animation=False)
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["reference"]["type"] == "circle" and doc["reference"]["ramp"] > 0
    for name in ("tdc", "tdcac"):
        ts = doc["controllers"][name]["task_space"]
        assert ts["frame"] == "tool0" and ts["ik"]["max_position_residual_m"] < 1e-9
        r = Result.load(tmp_path / "out" / f"result_{name}.npz")  # q and q_ref as always
        again = task_space_metrics(r, sc.robot, settle=sc.settle)
        assert again["max_position_error_mm"] == pytest.approx(ts["max_position_error_mm"],
                                                               rel=1e-12)
        assert 0 < ts["max_position_error_mm"] < 5.0
    # TDCAC's compensator cuts the tool error (measured 0.75 mm -> 0.09 mm over 4 s)
    assert (doc["controllers"]["tdcac"]["task_space"]["max_position_error_mm"]
            < doc["controllers"]["tdc"]["task_space"]["max_position_error_mm"])
    text = metrics_tables("t", sc.robot.joint_names, sc.robot.joint_kinds, metrics)
    assert "at the tool (frame tool0" in text and "max |e_p|" in text
    assert "default: 5 time constants" in text
