"""Hostile inputs to the references (sine, chirp, samples files, tool paths, user classes)
found by attacking them as a new user: each test pins the fix of one finding with a known
answer (the value a default takes, the key and value an error names, a file read exactly)."""

import gzip
import json
import warnings

import numpy as np
import pytest

from tdcac_arm import ConfigError, Robot
from tdcac_arm.references.base import MAX_RAMP, Trajectory
from tdcac_arm.references.checks import check_reference
from tdcac_arm.references.paths import Circle, Line
from tdcac_arm.references.periodic import Chirp, Sine
from tdcac_arm.references.samples import Samples, write_csv
from tdcac_arm.references.startup import default_settle
from tdcac_arm.scenario import scenario_from_dict
from tdcac_arm.trajectory import (check_below_nyquist, check_time_range, check_within_limits,
                                  trajectory_from_dict)

HOME = [0.0, -1.2, 1.2, -1.0, -1.57, 0.0]
JOINTS = ["a", "b", "c"]


@pytest.fixture(scope="module")
def hostile_ur5() -> Robot:
    return Robot.load("ur5")


def _ur5_scenario(traj: dict, duration: float = 0.3) -> dict:
    return {"robot": "ur5", "duration": duration, "period": 1e-3, "substeps": 1,
            "trajectory": traj, "controllers": {"tdc": {"mbar": [1.0, 1.3, 1.1, 0.16, 0.16, 0.06]}}}


def _log(tmp_path, name="log.csv"):
    t = np.linspace(0.0, 0.5, 51)
    q = np.column_stack([np.sin(t), np.cos(t), t**2])
    return write_csv(tmp_path / name, t, q, JOINTS), t, q


# ------------------------------------------------------------------ ramps (sine, chirp)
def test_a_tiny_frequency_caps_the_default_ramp_instead_of_overflowing():
    """f = 1e-300 Hz gave a default ramp of 5e299 s whose square overflowed (OverflowError)."""
    s = Sine.create(1, 0.1, 1e-300)
    assert s.ramp == MAX_RAMP
    q, qd, qdd = s.sample(np.array([[0.0], [1.0]]))
    assert np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()


def test_a_ramp_not_shorter_than_the_run_is_warned_about():
    """ramp = 1e7 s on a 0.3 s run was silently accepted: the reference never leaves rest."""
    spec = {"type": "sine", "amplitude": 0.1, "frequency_hz": 0.5, "offset": HOME, "ramp": 1e7}
    with pytest.warns(UserWarning, match=r"trajectory.ramp = 1e\+07 s is not shorter than the run"):
        scenario_from_dict(_ur5_scenario(spec))
    with warnings.catch_warnings():  # a ramp inside the run: no warning
        warnings.simplefilter("error")
        scenario_from_dict(_ur5_scenario({**spec, "ramp": 0.1}))


def test_a_ramp_shorter_than_a_period_is_refused_naming_the_ramp():
    """ramp = 1e-6 s started the sine with a velocity jump between two samples, unwarned."""
    spec = {"type": "sine", "amplitude": 0.1, "frequency_hz": 0.5, "offset": HOME}
    with pytest.raises(ConfigError, match=r"trajectory.ramp = 0.001 .* 500 Hz .* longer than one "
                       "controller period"):
        scenario_from_dict(_ur5_scenario({**spec, "ramp": 1e-3}))
    assert scenario_from_dict(_ur5_scenario({**spec, "ramp": 2e-3})).trajectory.ramp == 2e-3
    # a default ramp (half a period of f) counts as f itself: a 499 Hz sine still passes
    s = Sine.create(1, 1e-4, 499.0)
    assert (s.max_frequency_hz, s.frequency_key) == (499.0, "frequency_hz")
    assert (Sine.create(1, 0.1, 1.0, ramp=1e-3).max_frequency_hz,
            Sine.create(1, 0.1, 1.0, ramp=1e-3).frequency_key) == (500.0, "ramp")


def test_a_chirp_default_ramp_is_at_least_half_a_period_of_its_highest_frequency():
    """sweep_time = 1e-9 s capped the default ramp at 1e-9 s: a 400 Hz chirp began as a jump."""
    c = Chirp.create(1, 0.05, 1e-6, 400.0, 1e-9, method="logarithmic")
    assert c.ramp == pytest.approx(0.5 / 400.0)
    assert Chirp.create(1, 0.05, 0.2, 5.0, 20.0).ramp == 2.5  # the usual case: unchanged


# ------------------------------------------------------------------ user classes
class _Still(Trajectory):
    def __init__(self, **members):
        self.__dict__.update(members)

    @property
    def n(self):
        return self.__dict__.get("joints", 3)

    def sample(self, t):
        z = np.zeros(np.shape(t)[:-1] + (3,)) if np.ndim(t) else np.zeros(3)
        return z, z, z


@pytest.mark.parametrize("freq", [float("nan"), -3.0, "fast", True])
def test_a_user_max_frequency_that_is_not_a_number_is_refused(freq):
    """NaN / negative / text passed the Nyquist check or failed with a TypeError."""
    class Odd(_Still):
        max_frequency_hz = freq
    with pytest.raises(ConfigError, match=r"trajectory \(Odd\).max_frequency_hz .* a number of "
                       "Hz >= 0"):
        check_below_nyquist(Odd(), 1e-3)


def test_a_malformed_user_bounds_or_time_range_is_refused():
    class BadBounds(_Still):
        def bounds(self):
            return "x"
    with pytest.raises(ConfigError, match=r"bounds\(\) .* two arrays of 3 numbers"):
        check_within_limits(BadBounds(), -np.ones(3), np.ones(3), JOINTS)  # was a ValueError
    with pytest.raises(ConfigError, match=r"time_range .* t0 <= t1"):
        check_time_range(_Still(time_range=(1.0, float("nan"))), 0.3, 1e-3)
    with pytest.raises(ConfigError, match=r"duration = 0.3 .* at most 0.101 s"):
        check_time_range(_Still(time_range=(0.0, 0.1)), 0.3, 1e-3)


def test_check_reference_names_what_a_user_class_gets_wrong():
    """A to_dict() that is not JSON data made Result.save fail after the run."""
    check_reference(_Still(), 3, 0.3, 1e-3)  # the defaults pass
    for to_dict, match in ((lambda: [1, 2], "a dict with a 'type'"),
                           (lambda: {"type": "x", "o": object()}, "JSON data"),
                           (lambda: {"type": "x", "v": float("nan")}, "JSON data")):
        with pytest.raises(ConfigError, match=match):
            check_reference(_Still(to_dict=to_dict), 3, 0.3, 1e-3)
    with pytest.raises(ConfigError, match=r"\(_Still\).n = '3' is invalid: an integer"):
        check_reference(_Still(joints="3"), 3, 0.3, 1e-3)
    with pytest.raises(ConfigError, match=r"\.n = 2 is invalid: 3: the robot has 3 joints"):
        check_reference(_Still(joints=2), 3, 0.3, 1e-3)


# ------------------------------------------------------------------ samples files
def test_a_gzip_csv_is_read_exactly_as_the_plain_one(tmp_path):
    path, t, q = _log(tmp_path)
    gz = tmp_path / "log.csv.gz"
    gz.write_bytes(gzip.compress(path.read_bytes()))
    a, b = Samples.load(path, JOINTS), Samples.load(gz, JOINTS)
    np.testing.assert_array_equal(b.positions, q)
    np.testing.assert_array_equal(b.times, a.times)
    (tmp_path / "bad.csv.gz").write_bytes(b"\x1f\x8bnot gzip")
    with pytest.raises(ConfigError, match="a readable gzip-compressed UTF-8 CSV file"):
        Samples.load(tmp_path / "bad.csv.gz", JOINTS)


def test_a_duplicated_column_is_refused(tmp_path):
    """A second 'a' column silently replaced the first."""
    path, _, _ = _log(tmp_path)
    lines = path.read_text().splitlines()
    dup = [lines[0] + ",a"] + [row + ",9" for row in lines[1:]]
    (tmp_path / "dup.csv").write_text("\n".join(dup) + "\n")
    with pytest.raises(ConfigError, match=r"header = 'a' is invalid: a name per column, each once"):
        Samples.load(tmp_path / "dup.csv", JOINTS)


def test_a_bad_cell_is_named_by_row_line_and_column(tmp_path):
    path, _, _ = _log(tmp_path)
    lines = path.read_text().splitlines()
    cells = lines[4].split(",")
    (tmp_path / "empty.csv").write_text("\n".join(
        lines[:4] + [",".join(cells[:2] + [""] + cells[3:])] + lines[5:]) + "\n")
    with pytest.raises(ConfigError, match=r"row 4 \(line 5\), column b = '' is invalid: a number"):
        Samples.load(tmp_path / "empty.csv", JOINTS)
    (tmp_path / "short.csv").write_text("\n".join(lines[:4] + [",".join(cells[:3])] + lines[5:]))
    with pytest.raises(ConfigError, match=r"row 4 \(line 5\) = '3 values' is invalid: 4 comma"):
        Samples.load(tmp_path / "short.csv", JOINTS)
    (tmp_path / "semi.csv").write_text(path.read_text().replace(",", ";"))
    with pytest.raises(ConfigError, match=r"separated by ';'"):
        Samples.load(tmp_path / "semi.csv", JOINTS)


def test_npz_files_that_are_not_real_number_archives_are_refused(tmp_path):
    t = np.linspace(0, 0.5, 51)
    (tmp_path / "fake.npz").write_bytes(b"PK\x03\x04" + bytes(200))  # was zipfile.BadZipFile
    np.save(tmp_path / "arr.npy", t)
    (tmp_path / "arr.npy").rename(tmp_path / "bare.npz")  # was a TypeError
    for name in ("fake.npz", "bare.npz"):
        with pytest.raises(ConfigError, match="a readable NPZ file"):
            Samples.load(tmp_path / name, JOINTS)
    for kind, values in (("complex128", t + 0j), ("bool", t > 0), ("<U32", t.astype(str))):
        np.savez(tmp_path / "k.npz", time=t, a=values, b=t, c=t)  # complex lost its imaginary part
        with pytest.raises(ConfigError, match=f"array a = '{kind}' is invalid: real numbers"):
            Samples.load(tmp_path / "k.npz", JOINTS)


def test_a_large_csv_is_read_back_exactly(tmp_path):
    """1e5 rows through numpy's parser (a 60 MB log: 29 s before, 6 s now), to the last bit."""
    t = np.arange(100_000) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t), t])
    s = Samples.load(write_csv(tmp_path / "big.csv", t, q, JOINTS), JOINTS)
    np.testing.assert_array_equal(s.times, t)
    np.testing.assert_array_equal(s.positions, q)  # repr precision: read back exactly


def test_a_trajectory_file_is_found_relative_to_the_scenario(tmp_path, monkeypatch):
    """trajectory = "trj/x.toml" was looked up in the current folder, not the scenario's."""
    (tmp_path / "trj").mkdir()
    (tmp_path / "trj" / "x.toml").write_text('type = "sine"\namplitude = 0.1\nfrequency_hz = 0.5\n'
                                             f"offset = {HOME}\nramp = 0.1\n")
    (tmp_path / "s.toml").write_text('robot = "ur5"\nduration = 0.3\ntrajectory = "trj/x.toml"\n'
                                     '[controllers.tdc]\nmbar = 1.0\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    from tdcac_arm.scenario import load_scenario

    sc = load_scenario(str(tmp_path / "s.toml"))
    assert sc.trajectory.to_dict()["frequency_hz"] == [0.5] * 6


# ------------------------------------------------------------------ tool paths
@pytest.mark.parametrize("robot_name,frame,orientation,match", [
    ("ur5", "base_link", "hold", "no joint moves it, and a path needs 6"),
    ("linear_motor", "slider", "free", "only 1 joint moves it, and a path needs 3"),
])
def test_a_frame_too_few_joints_move_is_refused(robot_name, frame, orientation, match):
    """A 1-DOF robot gave numpy's LinAlgError; a fixed frame a 0/0 warning, then 'workspace'."""
    robot = Robot.load(robot_name)
    with pytest.raises(ConfigError, match=f"trajectory.frame = '{frame}' is invalid: .*{match}"):
        trajectory_from_dict({"type": "line", "frame": frame, "end": [0.1, 0.0, 0.0],
                              "duration": 0.3, "orientation": orientation}, robot.n, robot=robot)


def test_a_path_too_fast_for_the_controller_is_refused_before_the_ik(hostile_ur5, monkeypatch):
    """1000 turns in 0.3 s ran the IK for seconds, then blamed 'trajectory.ik_step = None'."""
    from tdcac_arm import task_space

    monkeypatch.setattr(task_space.ToolPathTrajectory, "solve", classmethod(
        lambda *a, **k: pytest.fail("the IK ran")))
    spec = {"type": "circle", "frame": "tool0", "radius": 0.01, "normal": [0, 0, 1],
            "turns": 1000, "duration": 0.3}
    with pytest.raises(ConfigError, match=r"trajectory.turns = 1000.0 .* 3335 Hz"):
        trajectory_from_dict(spec, 6, robot=hostile_ur5, period=1e-3)
    with pytest.raises(ConfigError, match=r"trajectory.ramp = 1e-06 .* 500000 Hz"):
        trajectory_from_dict({"type": "line", "frame": "tool0", "end": [0.55, 0.15, 0.4],
                              "duration": 0.3, "ramp": 1e-6}, 6, robot=hostile_ur5, period=1e-3)


def test_an_ik_grid_that_cannot_follow_names_the_path_not_ik_step(hostile_ur5, monkeypatch):
    from tdcac_arm import task_space

    monkeypatch.setattr(task_space, "MIN_STEP", 4e-3)  # fail at the second halving: fast
    spec = {"type": "circle", "frame": "tool0", "radius": 0.05, "normal": [0, 0, 1],
            "turns": 10, "duration": 1.0, "center": [0.5, 0.1, 0.4]}
    with pytest.raises(ConfigError, match=r"trajectory \(circle, frame tool0\) = \{'duration': 1.0"
                       r".* a path slow enough for the inverse kinematics: even on a grid of "
                       r"0.005 s .* lengthen duration or ramp"):
        trajectory_from_dict(spec, 6, robot=hostile_ur5)


def test_path_ramps_count_in_the_highest_frequency_and_fit_short_circles():
    """A circle of less than a turn had a default ramp over duration / 2: always refused."""
    c = Circle.create("tool0", 0.05, [0, 0, 1], 0.25, 0.3)
    assert c.ramp == 0.15 and (c.max_frequency_hz, c.frequency_key) == (0.5 / 0.15, "ramp")
    default = Circle.create("tool0", 0.1, [0, 0, 1], 3, 4.0)  # ur5_circle: unchanged
    assert default.ramp == pytest.approx(4 / 6) and default.frequency_key == "turns"
    line = Line.create("tool0", [0.5, 0, 0.4], 2.0, ramp=0.01)
    assert (line.max_frequency_hz, line.frequency_key) == (50.0, "ramp")
    assert Line.create("tool0", [0.5, 0, 0.4], 2.0).max_frequency_hz == 0.5


# ------------------------------------------------------------------ settle, task space
def test_undamped_error_dynamics_are_named_as_such_in_the_settle_note():
    """K_D = 0 printed 'no controller with K_P, K_D error dynamics'."""
    value, note = default_settle([(1e4, 0.0)], 1.0)
    assert value == 0.0 and "do not decay (K_P = 0 or K_D = 0" in note
    assert "no controller" in default_settle([], 1.0)[1]


def test_task_space_metrics_keep_the_ik_when_the_run_diverged_early(hostile_ur5):
    from types import SimpleNamespace

    from tdcac_arm.task_space import task_space_metrics

    ik = {"max_position_residual_m": 1e-11}
    q = np.tile(HOME, (10, 1))
    r = SimpleNamespace(t=np.arange(10) * 1e-3, q=q, q_ref=q, diverged="x",
                        metadata={"trajectory": {"frame": "tool0", "ik": ik}})
    ts = task_space_metrics(r, hostile_ur5, settle=0.5)
    assert ts["ik"] == ik and ts["max_position_error_mm"] is None
    assert "diverged" in ts["null_reason"]
    assert task_space_metrics(r, hostile_ur5)["max_position_error_mm"] == 0.0
    with pytest.raises(ConfigError, match="settle = nan"):
        task_space_metrics(r, hostile_ur5, settle=float("nan"))
    with pytest.raises(ConfigError, match=r"result.q shape = \[10, 3\]"):
        task_space_metrics(SimpleNamespace(**{**r.__dict__, "q": q[:, :3]}), hostile_ur5)
    json.dumps(ts, allow_nan=False)


def test_a_default_circle_centre_is_recorded_and_the_tool_starts_on_the_circle(hostile_ur5):
    """The record said nothing of the centre (the robot's home, at run time); and the tool
    must start on the circle, at centre + radius x, at rest (no initial jump)."""
    from tdcac_arm.task_space import tool_poses

    traj = trajectory_from_dict({"type": "circle", "frame": "tool0", "radius": 0.05,
                                 "normal": [0, 0, 1], "turns": 1, "duration": 1.0}, 6,
                                robot=hostile_ur5)
    home = tool_poses(hostile_ur5, "tool0", hostile_ur5.home)[0][0]
    d = traj.to_dict()
    np.testing.assert_allclose(d["center"], home, rtol=0, atol=1e-15)
    q0, qd0, qdd0 = traj.sample(0.0)
    start = tool_poses(hostile_ur5, "tool0", q0)[0][0]
    np.testing.assert_allclose(start, home + [0.05, 0, 0], rtol=0, atol=1e-9)
    assert np.abs(qd0).max() < 1e-9 and np.abs(qdd0).max() < 1e-6
    again = trajectory_from_dict({k: v for k, v in d.items() if k != "ik"}, 6, robot=hostile_ur5)
    np.testing.assert_allclose(again.sample(0.37)[0], traj.sample(0.37)[0], rtol=0, atol=1e-12)


def test_a_downward_chirp_above_nyquist_names_its_start_frequency():
    """f0 = 600 Hz > f1 = 1 Hz was reported as 'trajectory.frequency_end_hz = [600.0]'."""
    down = Chirp.create(1, 1e-4, 600.0, 1.0, 2.0)
    with pytest.raises(ConfigError, match=r"trajectory.frequency_start_hz = \[600.0\] .* 600 Hz"):
        check_below_nyquist(down, 1e-3)
    with pytest.raises(ConfigError, match=r"trajectory.frequency_end_hz = \[600.0\]"):
        check_below_nyquist(Chirp.create(1, 1e-4, 1.0, 600.0, 2.0), 1e-3)


def test_a_path_too_long_for_the_ik_grid_is_refused_before_allocating(hostile_ur5):
    """duration = 1e7 s (allowed by the schema) asked for 1e9 IK nodes: memory exhausted."""
    spec = {"type": "circle", "frame": "tool0", "radius": 0.05, "normal": [0, 0, 1],
            "turns": 1, "duration": 1e7}
    with pytest.raises(ConfigError, match=r"trajectory.duration = 10000000.0 .*\(this needs 1e\+09"):
        trajectory_from_dict(spec, 6, robot=hostile_ur5)
