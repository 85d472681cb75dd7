"""Hostile inputs to the loaders: every one is ONE typed error line, nothing on fd 2."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tdcac_arm.errors import ConfigError, FormatError, UnknownNameError
from tdcac_arm.io import load_toml
from tdcac_arm.plant import Plant
from tdcac_arm.robot import Robot
from tdcac_arm.scenario import load_scenario
from tdcac_arm.trajectory import load_trajectory


def _link(name, mass="1"):
    return (f'<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="0.01" '
            'iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, parent, child, extra="", axis="0 0 1", limit=True):
    lim = '<limit lower="-1" upper="1" effort="100" velocity="1"/>' if limit else ""
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child '
            f'link="{child}"/><axis xyz="{axis}"/>{lim}{extra}</joint>')


def _robot(*parts):
    return '<robot name="r"><link name="base"/>' + "".join(parts) + "</robot>"


OK = _robot(_link("l1"), _joint("j1", "base", "l1"))
TWO = _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"), _joint("j2", "l1", "l2"))


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def robot_toml(tmp_path):
    _write(tmp_path, "ok.urdf", OK)
    _write(tmp_path, "two.urdf", TWO)
    return lambda text: _write(tmp_path, "r.toml", text)


def test_locking_every_joint_is_a_config_error(robot_toml):
    with pytest.raises(ConfigError, match="at least one joint must stay unlocked"):
        Robot.load(robot_toml('urdf = "ok.urdf"\nlocked_joints = ["j1"]\n'))


def test_locking_a_joint_twice_names_it(robot_toml):
    with pytest.raises(ConfigError, match="'j1' is given twice"):
        Robot.load(robot_toml('urdf = "two.urdf"\nlocked_joints = ["j1", "j1"]\n'))


@pytest.mark.parametrize("text", [
    "payload_com = " + "[" * 100000 + "]" * 100000,
    "outputs = " + "{a = " * 5000 + "1" + "}" * 5000,
])
def test_deep_nesting_is_a_format_error(tmp_path, text):
    with pytest.raises(FormatError, match="nested too deeply"):
        load_toml(_write(tmp_path, "s.toml", text), "scenario file")


def test_huge_values_are_not_echoed_in_full():
    msg = str(ConfigError("description", "x" * 10_000_000, "a short text"))
    assert len(msg) < 400 and "10000000 characters" in msg
    deep: list = []
    node = deep
    for _ in range(100000):
        node.append([])
        node = node[0]
    assert len(str(ConfigError("payload_com", deep, "3 numbers"))) < 400
    assert len(str(UnknownNameError("controller", "c" * 100000, ["tdc", "tdcac"]))) < 400


def test_special_and_empty_files_are_refused(tmp_path):
    with pytest.raises(FormatError, match="not a regular file"):
        load_toml("/dev/zero", "scenario file")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(FormatError, match="not a regular file"):
        load_toml(fifo, "scenario file")  # would block forever on read
    with pytest.raises(FormatError, match="is a directory"):
        load_toml(tmp_path, "scenario file")
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(17 * 1024 * 1024)
    with pytest.raises(FormatError, match="too large"):
        load_toml(big, "scenario file")


@pytest.mark.parametrize("text, match", [
    ("", "XML_ERROR_EMPTY_DOCUMENT"),
    ("hello", "XML_ERROR_PARSING_TEXT"),
    (OK[:100], "XML_ERROR"),
    ('<robot name="r"><link name="base"/><link name="b2"/>' + _link("l1")
     + _joint("j1", "base", "l1") + "</robot>", "Two root links"),
    (_robot(_link("l1"), _joint("j1", "base", "l1", axis="nan 0 1")), "Malformed axis"),
    (_robot(_link("l1"), _joint("j1", "base", "l1", limit=False)), "does not specify limits"),
    (_robot(_link("l1", "abc"), _joint("j1", "base", "l1")), r"mass \[abc\] is not a float"),
    (_robot(_link("l1", "nan"), _joint("j1", "base", "l1")), r"mass \[nan\] is not a float"),
    ('urdf = "x.urdf"\n', "XML_ERROR"),
])
def test_urdf_parser_text_is_in_one_format_error(tmp_path, capfd, text, match):
    with pytest.raises(FormatError, match=match) as info:
        Robot.load(_write(tmp_path, "bad.urdf", text))
    assert "\n" not in str(info.value)
    assert capfd.readouterr().err == ""  # urdfdom's own printing is captured


def test_zero_axis_names_the_joint(tmp_path):
    with pytest.raises(ConfigError, match="joint 'j1' axis"):
        Robot.load(_write(tmp_path, "a.urdf", _robot(_link("l1"),
                                                     _joint("j1", "base", "l1", axis="0 0 0"))))


def test_kinematic_loop_is_not_a_tree(tmp_path):
    urdf = _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"),
                  _joint("j2", "l1", "l2"), _joint("j3", "base", "l2"))
    with pytest.raises(FormatError, match="not a tree: link 'l2' has two parent"):
        Robot.load(_write(tmp_path, "loop.urdf", urdf))


def test_mimic_joint_is_locked_with_a_note(tmp_path):
    """A mimic joint is never an independent joint: it is locked at its home value, with a
    warning and a note saying so; locking it explicitly gives the same model, silently."""
    urdf = _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"),
                  _joint("j2", "l1", "l2", '<mimic joint="j1" multiplier="2"/>'))
    _write(tmp_path, "m.urdf", urdf)
    with pytest.warns(UserWarning, match="j2: mimic joint locked"):
        auto = Robot.load(tmp_path / "m.urdf")
    assert auto.joint_names == ["j1"]
    assert any("j2 mimics j1: locked at its home value 0" in n for n in auto.source["notes"])
    assert auto.describe()["source"]["notes"] == auto.source["notes"]
    r = Robot.load(_write(tmp_path, "m.toml", 'urdf = "m.urdf"\nlocked_joints = ["j2"]\n'))
    assert r.joint_names == ["j1"] and "notes" not in r.source
    np.testing.assert_array_equal(r.mass_matrix([0.3]), auto.mass_matrix([0.3]))
    with pytest.raises(ConfigError, match="at least one joint must stay unlocked.*1 of them mimic"):
        Robot.from_urdf(tmp_path / "m.urdf", locked_joints=["j1"])


def test_effort_zero_is_unlimited(tmp_path):
    r = Robot.load(_write(tmp_path, "e.urdf", OK.replace('effort="100"', 'effort="0"')))
    assert r.effort_limit[0] == float("inf")


@pytest.mark.parametrize("text, match", [
    ('urdf = "ok.urdf"\n[sensor]\ndelay = 1.0\n', r"write 1, not 1.0"),
    ('urdf = "ok.urdf"\n[sensor]\ncounts_per_rev = 0.5\n', "counts_per_rev"),
    ('urdf = "ok.urdf"\nname = ""\n', "name = '' .*non-empty"),
    ('urdf = "ok.urdf"\n[actuator]\nunit = ""\n', "actuator.unit = '' .*non-empty"),
    ('urdf = "ok.urdf"\npackage_dirs = ["/nonexistent"]\n', "package_dirs.*does not exist"),
    ('urdf = ""\n', "urdf = '' .*non-empty"),
])
def test_robot_file_values(robot_toml, text, match):
    with pytest.raises(ConfigError, match=match):
        Robot.load(robot_toml(text))


def test_urdf_that_is_a_directory(robot_toml, tmp_path):
    with pytest.raises(FormatError, match="is a directory"):
        Robot.load(robot_toml(f'urdf = "{tmp_path}"\n'))


def test_counts_per_rev_on_a_prismatic_joint():
    with pytest.raises(ConfigError, match="prismatic"):
        Robot.load("linear_motor").with_params(encoder={"counts_per_rev": 1000})


@pytest.mark.parametrize("load", [Robot.load, load_scenario])
def test_empty_names(load):
    with pytest.raises(ConfigError, match="''.*non-empty"):
        load("")


def test_integral_floats_in_scenario_files(tmp_path):
    from tdcac_arm.scenario import _DEFAULTS  # noqa: F401  (the module loads)
    base = ('robot = "linear_motor"\ntrajectory = "paper_decaying_sine"\n'
            "duration = 1.0\n[controllers.tdc]\nmbar = 1.0\n")
    for extra, key in (("substeps = 10.0\n", "substeps"), ("seed = 1.0\n", "seed"),
                       ("[sensor]\ndelay = 1.0\n", "sensor.delay")):
        text = base.replace("duration", extra + "duration") if not extra.startswith("[") \
            else base + extra
        with pytest.raises(ConfigError, match=f"{key} = .*write 1"):
            load_scenario(_write(tmp_path, "s.toml", text))


def test_top_level_sensor_errors_name_sensor(tmp_path):
    text = ('robot = "ur5"\ntrajectory = "paper_decaying_sine"\nduration = 1.0\n'
            "[controllers.tdc]\nmbar = 1.0\n[sensor]\nresolution = 1e-300\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(_write(tmp_path, "s.toml", text))
    assert str(info.value).startswith("sensor.resolution")


def test_trajectory_n_and_with_params_keywords():
    for n in (0, "1", True, 1.0):
        with pytest.raises(ConfigError, match="n = "):
            load_trajectory("paper_decaying_sine", n)
    with pytest.raises(ConfigError, match="friktion.*allowed: friction"):
        Robot.load("linear_motor").with_params(friktion=1.0)


def test_plant_reset_outside_limits():
    plant = Plant(Robot.load("linear_motor"), 1e-4)
    with pytest.raises(ConfigError, match=r"q on joint slider .*joint limits"):
        plant.reset(q=[99.0])
    plant.reset(q=[0.1])
