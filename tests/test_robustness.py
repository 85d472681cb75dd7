"""Bad input gets a typed error naming the field, the value and what is allowed (issue 8).

Each case id here is a row of docs/robustness.md.
"""

import numpy as np
import pytest

from tdcac_arm import (Actuator, ConfigError, Encoder, FormatError, Friction, Robot, ShapeError,
                       TdcacError, UnknownNameError)
from tdcac_arm.controllers import TDC, TDCAC, make_controller
from tdcac_arm.io import ensure_dir
from tdcac_arm.result import Result
from tdcac_arm.runner import parse_param
from tdcac_arm.scenario import load_scenario, scenario_from_dict
from tdcac_arm.simulation import SimOptions, simulate
from tdcac_arm.trajectory import DecayingSine, load_trajectory, trajectory_from_dict
from tdcac_arm.tuning import suggest_mbar

from helpers import MOTOR_SCENARIO


def scen(**changes):
    d = {**MOTOR_SCENARIO, **changes}
    return lambda _tmp: scenario_from_dict(d)


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


PLANAR_URDF = ('<robot name="p"><link name="base"/><link name="l1"><inertial><mass value="1"/>'
               '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
               '</link><joint name="slide" type="planar"><parent link="base"/><child link="l1"/>'
               '</joint></robot>')

CASES = {
    "missing_urdf": (lambda t: Robot.from_urdf(t / "nope.urdf"), FormatError, "does not exist"),
    "malformed_urdf": (lambda t: Robot.from_urdf(write(t, "bad.urdf", "<robot><link")),
                       FormatError, "could not be parsed"),
    "unknown_robot": (lambda t: Robot.load("no_such_robot"), UnknownNameError, "linear_motor"),
    "unknown_locked_joint": (lambda t: Robot.from_example_robot_data("ur5", locked_joints=["j9"]),
                             UnknownNameError, "shoulder_pan_joint"),
    "unsupported_joint": (lambda t: Robot.from_urdf(write(t, "p.urdf", PLANAR_URDF)), ConfigError,
                          "a planar joint inside the chain"),
    "floating_base_kept": (lambda t: Robot.from_example_robot_data("so101", floating_base=True),
                           ConfigError, "floating bases are out of scope"),
    "lugre_key_without_lugre": (lambda t: Robot.load("linear_motor").with_params(
        friction={"sigma0": 1e5}), ConfigError, 'only with model = "lugre"'),
    "unknown_controller": (lambda t: make_controller("lqr", 1, mbar=1.0), UnknownNameError, "tdcac"),
    "unknown_gain": (lambda t: make_controller("tdc", 1, mbar=1.0, gamma=3.0), ConfigError,
                     "allowed: mbar, kp, kd"),
    "unknown_trajectory": (lambda t: load_trajectory("zigzag", 1), UnknownNameError,
                           "paper_decaying_sine"),
    "unknown_trajectory_type": (lambda t: trajectory_from_dict({"type": "spiral"}, 1),
                                UnknownNameError, "decaying_sine"),
    "unknown_scenario": (lambda t: load_scenario("nope"), UnknownNameError, "ur5_reversals"),
    "wrong_gain_length": (lambda t: TDC(3, mbar=[1.0, 2.0]), ShapeError, "3 values"),
    "nan_gain": (lambda t: TDC(1, mbar=0.3, kp=float("nan")), ConfigError, "finite"),
    "inf_gain": (lambda t: TDC(1, mbar=0.3, kd=float("inf")), ConfigError, "finite"),
    "negative_gain": (lambda t: TDC(1, mbar=0.3, kp=-1.0), ConfigError, ">= 0"),
    "mbar_not_positive": (lambda t: TDC(1, mbar=0.0), ConfigError, "> 0"),
    "gamma_negative": (lambda t: TDCAC(1, mbar=0.3, gamma=-5.0), ConfigError, "tdcac.gamma"),
    "substeps_zero": (lambda t: SimOptions(substeps=0), ConfigError, "substeps"),
    "period_not_positive": (lambda t: SimOptions(period=0.0), ConfigError, "L (period)"),
    "duration_negative": (scen(duration=-1.0), ConfigError, "duration"),
    "seed_not_int": (lambda t: SimOptions(seed=1.5), ConfigError, "seed"),
    "trajectory_outside_limits": (scen(trajectory={"type": "decaying_sine", "amplitude": 0.5,
                                                   "frequency_hz": 0.25}),
                                  ConfigError, "joint limits"),
    "static_below_coulomb": (lambda t: Friction.create(1, coulomb=3.0, static=2.0), ConfigError,
                             "F_s must be >= Coulomb"),
    "stribeck_velocity_zero": (lambda t: Friction.create(1, coulomb=1.0, static=2.0,
                                                         stribeck_velocity=0.0),
                               ConfigError, "stribeck_velocity"),
    "malformed_toml": (lambda t: load_scenario(write(t, "s.toml", "robot = [unclosed")),
                       FormatError, "not valid TOML"),
    "unknown_scenario_key": (scen(substep=3), ConfigError, "substep"),
    "unknown_robot_key": (scen(robot={"name": "linear_motor", "mass": 3}), ConfigError, "robot.mass"),
    "scenario_without_robot": (lambda t: scenario_from_dict({"trajectory": "paper_decaying_sine",
                                                             "controllers": {"tdc": {"mbar": 1}}}),
                               ConfigError, "needs a robot"),
    "scenario_bad_gain": (scen(controllers={"tdc": {"mbar": -1.0}}), ConfigError,
                          "controllers.tdc"),
    "unwritable_output_dir": (lambda t: ensure_dir(write(t, "file", "x") / "sub"), ConfigError,
                              "output directory"),
    "result_newer_format": (lambda t: Result.load(_newer_result(t)), FormatError, "format version"),
    "result_not_npz": (lambda t: Result.load(write(t, "r.npz", "not a zip")), FormatError,
                       "not a tdcac_arm result"),
    "trajectory_joint_mismatch": (lambda t: simulate(Robot.load("linear_motor"), TDC(1, mbar=0.3),
                                                     DecayingSine.create(2, 0.01, 0.25), 0.1),
                                  ConfigError, "trajectory (DecayingSine).n = 2 is invalid: 1: the robot has 1 joints"),
    "controller_joint_mismatch": (lambda t: simulate(Robot.load("linear_motor"), TDC(2, mbar=0.3),
                                                     load_trajectory("paper_decaying_sine", 1), 0.1),
                                  ConfigError, "controller joints"),
    "unknown_sensor_key": (lambda t: Encoder.from_dict(1, {"bits": 12}), ConfigError, "bits"),
    "sensor_delay_negative": (lambda t: Encoder.create(1, delay=-1), ConfigError, "sensor.delay"),
    "unknown_actuator_type": (lambda t: Actuator.from_dict(1, {"type": "hydraulic"}, np.ones(1)),
                              ConfigError, "torque, dc_motor"),
    "dc_motor_missing_keys": (lambda t: Actuator.from_dict(1, {"type": "dc_motor"}, np.ones(1)),
                              ConfigError, "resistance"),
    "negative_resistance": (lambda t: Actuator.dc_motor(1, torque_constant=1, resistance=-1,
                                                        back_emf=1), ConfigError, "resistance"),
    "negative_payload": (lambda t: Robot.load("linear_motor").with_params(payload=-1.0),
                         ConfigError, "payload"),
    "bad_param_syntax": (lambda t: parse_param("controllers.tdc.kp"), ConfigError, "KEY=V1,V2"),
    "bad_on_divergence": (lambda t: simulate(Robot.load("linear_motor"), TDC(1, mbar=0.3),
                                             load_trajectory("paper_decaying_sine", 1), 0.1,
                                             on_divergence="ignore"), ConfigError, "raise, return"),
    "tuning_target_range": (lambda t: suggest_mbar(Robot.load("linear_motor"), target=1.5),
                            ConfigError, "(0, 1)"),
    "robot_toml_two_sources": (lambda t: Robot.from_toml(write(
        t, "r.toml", 'urdf = "a.urdf"\nexample_robot_data = "ur5"\n')), ConfigError, "exactly one"),
}


def _newer_result(tmp_path):
    import json
    import zipfile

    r = simulate(Robot.load("linear_motor"), TDC(1, mbar=0.3),
                 load_trajectory("paper_decaying_sine", 1), 0.01)
    p = r.save(tmp_path / "r.npz")
    with zipfile.ZipFile(p) as z:
        members = {n: z.read(n) for n in z.namelist()}
    import io

    meta = json.loads(str(np.load(io.BytesIO(members["__meta__.npy"]))))
    meta["format_version"] = 99
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.array(json.dumps(meta)))
    members["__meta__.npy"] = buf.getvalue()
    with zipfile.ZipFile(p, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    return p


MORE = {
    "seed_negative": (scen(seed=-1), ConfigError, "seed"),
    "outputs_not_table": (scen(outputs=1), ConfigError, "outputs"),
    "robot_sensor_not_table": (scen(robot={"name": "linear_motor", "sensor": "x"}), ConfigError,
                               "robot.sensor"),
    "robot_friction_not_table": (scen(robot={"name": "linear_motor", "friction": 1.0}),
                                 ConfigError, "friction"),
    "sensor_delay_text": (lambda t: Encoder.create(1, delay="2"), ConfigError, "sensor.delay"),
    "payload_com_text": (lambda t: Robot.load("linear_motor").with_params(
        payload=1.0, payload_com="abc"), ConfigError, "payload_com"),
    "friction_flag_text": (scen(friction="false"), ConfigError, "true or false"),
    "sweep_workers_zero": (lambda t: __import__("tdcac_arm.runner", fromlist=["sweep"]).sweep(
        "paper_linear_motor", {"controllers.tdc.kp": [1.0]}, workers=0), ConfigError, "--workers"),
    "simulate_unknown_option": (lambda t: simulate(Robot.load("linear_motor"), TDC(1, mbar=0.3),
                                                   load_trajectory("paper_decaying_sine", 1), 0.1,
                                                   perod=1e-3), ConfigError, "perod"),
    "cutoff_not_positive": (scen(velocity_cutoff=0.0), ConfigError, "velocity_cutoff"),
}
CASES.update(MORE)


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(case, tmp_path):
    fn, exc, needle = CASES[case]
    with pytest.raises(exc) as info:
        fn(tmp_path)
    assert isinstance(info.value, TdcacError)
    assert needle in str(info.value)


def test_robustness_doc_lists_every_case():
    from pathlib import Path

    doc = (Path(__file__).parent.parent / "docs" / "robustness.md").read_text()
    missing = [c for c in CASES if f"`{c}`" not in doc]
    assert not missing
    assert len(CASES) >= 30
