"""Robot = model + parameters: joint kinds, name resolution, one parameter conversion (issue 11)."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import Actuator, ConfigError, FormatError, Robot, UnknownNameError
from tdcac_arm._data import data_dir
from tdcac_arm.io import load_toml
from tdcac_arm.robot import JOINT_KINDS, joint_kind
from tdcac_arm.robot_loading import read_robot_file, resolve_robot

MOTOR_URDF = data_dir("robots") / "linear_motor.urdf"


def test_joint_kinds_of_the_bundled_robots():
    motor, ur5 = Robot.load("linear_motor"), Robot.load("ur5")
    assert motor.joint_kinds == ("prismatic",)
    assert ur5.joint_kinds == ("revolute",) * 6
    assert motor.describe()["joint_types"] == ["prismatic"]
    assert ur5.describe()["joint_types"] == ["revolute"] * 6


def test_joint_kind_of_every_pinocchio_type():
    """Planar is its own kind (describe() once called it prismatic, the viewer did not)."""
    cases = {"rz": (pin.JointModelRZ(), "revolute"),
             "r_axis": (pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])), "revolute"),
             "px": (pin.JointModelPX(), "prismatic"),
             "p_axis": (pin.JointModelPrismaticUnaligned(np.array([0.0, 0.6, 0.8])), "prismatic"),
             "rubz": (pin.JointModelRUBZ(), "continuous"),
             "planar": (pin.JointModelPlanar(), "planar"),
             "ball": (pin.JointModelSpherical(), "spherical"),
             "free": (pin.JointModelFreeFlyer(), "free"),
             "screw": (pin.JointModelHZ(0.01), "helical")}
    model = pin.Model()
    for name, (jm, _) in cases.items():
        model.addJoint(0, jm, pin.SE3.Identity(), name)
    kinds = {model.names[j]: joint_kind(model, j) for j in range(1, model.njoints)}
    assert kinds == {name: kind for name, (_, kind) in cases.items()}
    assert set(kinds.values()) <= JOINT_KINDS


def write_robot_toml(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "robot.toml"
    p.write_text(f'name = "mover"\nurdf = "{MOTOR_URDF.as_posix()}"\n{body}')
    return p


def test_toml_and_with_params_convert_tables_the_same_way(tmp_path):
    friction = {"coulomb": 2.0, "coulomb_negative": 1.5, "static": 3.0, "viscous": 0.5,
                "stribeck_velocity": 0.01}
    actuator = {"type": "dc_motor", "torque_constant": 16.0, "resistance": 15.2, "back_emf": 16.0}
    path = write_robot_toml(tmp_path, """armature = 0.25
[friction]
coulomb = 2.0
coulomb_negative = 1.5
static = 3.0
viscous = 0.5
stribeck_velocity = 0.01
[actuator]
type = "dc_motor"
torque_constant = 16.0
resistance = 15.2
back_emf = 16.0
[sensor]
resolution = 1e-5
""")
    from_toml = Robot.from_toml(path)
    by_hand = Robot.from_urdf(MOTOR_URDF).with_params(
        friction=friction, armature=0.25, actuator=actuator, encoder={"resolution": 1e-5})
    assert from_toml.friction.to_dict() == by_hand.friction.to_dict()
    assert from_toml.friction.to_dict()["static"] == [3.0]
    np.testing.assert_array_equal(from_toml.armature, [0.25])
    np.testing.assert_array_equal(from_toml.armature, by_hand.armature)
    assert from_toml.actuator.params == by_hand.actuator.params
    np.testing.assert_array_equal(from_toml.actuator.gain, [16.0 / 15.2])
    assert from_toml.encoder.to_dict() == by_hand.encoder.to_dict()
    assert from_toml.source["robot_file"] == str(path.resolve())


def test_defaults_without_tables_are_frictionless_torque_drive_at_urdf_limit():
    r = Robot.from_urdf(MOTOR_URDF)
    assert not r.friction.has_dry and r.actuator.kind == "torque"
    np.testing.assert_array_equal(r.effort_limit, [1000.0])
    np.testing.assert_array_equal(r.encoder.resolution, [0.0])


def test_actuator_table_of_another_type_starts_afresh():
    motor = Robot.load("linear_motor")
    torque = motor.with_params(actuator={"type": "torque"})
    assert torque.actuator.kind == "torque"
    np.testing.assert_array_equal(torque.effort_limit, [1000.0])  # the URDF effort limit, N
    volts = motor.with_params(actuator={"voltage_limit": 24.0})  # same type: others kept
    assert volts.actuator.params["torque_constant"] == [16.0]
    np.testing.assert_array_equal(volts.actuator.limit, [24.0])


def test_resolve_robot_names_and_files(tmp_path):
    assert resolve_robot("linear_motor").kind == "robot_file"
    assert resolve_robot("z1").kind == "example_robot_data"  # ur5 is bundled: robot_file
    assert resolve_robot(MOTOR_URDF).kind == "urdf"
    with pytest.raises(FormatError, match="does not exist"):
        resolve_robot(tmp_path / "missing.urdf")
    with pytest.raises(UnknownNameError, match="linear_motor"):
        resolve_robot("no_such_robot")


def test_read_robot_file_rejects_unknown_keys(tmp_path):
    f = read_robot_file(write_robot_toml(tmp_path, "armature = 0.1\n"))
    assert f.model.kind == "urdf" and f.model.where == MOTOR_URDF and f.options["armature"] == 0.1
    with pytest.raises(ConfigError, match="unknown robot key"):
        read_robot_file(write_robot_toml(tmp_path, "mass = 3.0\n"))
    with pytest.raises(ConfigError, match="friction key"):
        read_robot_file(write_robot_toml(tmp_path, "[friction]\nstiction = 1.0\n"))


def test_load_toml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("x = [unclosed")
    with pytest.raises(FormatError, match="robot file .*bad.toml.* not valid TOML"):
        load_toml(bad, "robot file")
    with pytest.raises(FormatError, match="does not exist"):
        load_toml(tmp_path / "none.toml")


def test_locked_joints_reduce_model_and_visuals():
    panda = Robot.load("panda")
    geom = panda.visual_model()
    assert panda.n == 7 and panda.home.shape == (7,) and not panda.home.flags.writeable
    assert geom.ngeoms > 0
    assert max(g.parentJoint for g in geom.geometryObjects) < panda.model.njoints


def test_torque_unit_survives_override():
    r = Robot.load("linear_motor").with_params(actuator=Actuator.torque(1, 50.0, unit="N"))
    assert r.with_params(actuator={"limit": 20.0}).actuator.unit == "N"
