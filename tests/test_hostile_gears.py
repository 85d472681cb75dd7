"""Hostile inputs to the gear model (tdcac_arm.gears): one regression test per fixed finding.

Each test states the known answer: the error names the key, or the physical quantity a
corrected input gives (the motor state the encoder reads, the reflected parameters)."""

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import ConfigError, Robot
from tdcac_arm.drive import DrivenPlant

JM, N, K = 1e-4, 100.0, 1e5  # kg m^2 at the motor, motor turns per link turn, N m/rad
ELBOW = [0.0, 0.0, JM, 0.0, 0.0, 0.0]  # only the UR5's elbow geared


def geared(robot="paper_link", **spec):
    return Robot.load(robot).with_params(actuator={"motor_inertia": JM, "gear_ratio": N,
                                                   "gear_stiffness": K, **spec})


def test_load_friction_of_one_or_more_is_refused():
    """mu >= 1: the link's friction level F + mu |tau_c| would always exceed tau_c, so the
    gear could never move the link (was accepted: the link silently never moved)."""
    with pytest.raises(ConfigError) as err:
        geared(load_friction=10.0)
    assert err.value.field == "actuator.load_friction" and "mu < 1" in str(err.value)
    assert geared(load_friction=0.99).actuator.gears.load_friction[0] == 0.99


def test_backlash_of_a_turn_or_wider_than_the_travel_is_refused():
    """2 b >= 2 pi at load; 2 b >= the joint's travel (upper - lower) when the plant is
    built (was accepted: 100 rad of play, the link never driven)."""
    with pytest.raises(ConfigError) as err:
        geared(backlash=100.0)
    assert err.value.field == "actuator.backlash"
    # the Panda's joint 4 travels 3.0 rad: 3.1 rad of play is below 2 pi but not below that
    play = [0.0, 0.0, 0.0, 3.1, 0.0, 0.0, 0.0]
    robot = geared("panda", motor_inertia=[JM if p else 0.0 for p in play], backlash=play)
    with pytest.raises(ConfigError, match="upper - lower = 3.002 rad or m of joint 'panda_j") as err:
        DrivenPlant(robot, 1e-4)
    assert err.value.field == "actuator.backlash"
    DrivenPlant(geared("panda", motor_inertia=JM, backlash=2.9), 1e-4)  # below: fine


@pytest.mark.parametrize("key", ["gear_stiffness", "gear_damping", "backlash",
                                 "motor_friction_coulomb", "motor_viscous", "load_friction"])
def test_a_list_value_on_a_rigid_joint_is_refused_a_scalar_only_gears(key):
    """A per-joint list with a nonzero entry on a rigid joint (motor_inertia 0) was silently
    ignored; a scalar applies to the geared joints alone (0 on the rigid ones)."""
    value = [0.5, 0.0, 0.5, 0.0, 0.0, 0.0]  # joint 0 is rigid
    with pytest.raises(ConfigError, match=r"joint index\(es\) \[0\]") as err:
        geared("ur5", motor_inertia=ELBOW, **{key: value})
    assert err.value.field == f"actuator.{key}"
    g = geared("ur5", motor_inertia=ELBOW, **{key: 0.5}).actuator.gears
    attr = {"gear_stiffness": "stiffness", "gear_damping": "damping", "backlash": "half_gap",
            "motor_friction_coulomb": "motor_coulomb"}.get(key, key)
    expected = 0.25 if key == "backlash" else 0.5  # half_gap = backlash / 2
    np.testing.assert_array_equal(getattr(g, attr), [0, 0, expected, 0, 0, 0])


def test_a_torque_drives_gear_ratio_list_on_rigid_joints_is_refused():
    """A torque drive's N is the gear model's alone: N != 1 listed for a rigid joint did
    nothing (was accepted); a scalar N gears the geared joints and reads back as 1 elsewhere."""
    with pytest.raises(ConfigError) as err:
        geared("ur5", motor_inertia=ELBOW, gear_ratio=[7.0, 7.0, N, 7.0, 7.0, 7.0])
    assert err.value.field == "actuator.gear_ratio"
    robot = geared("ur5", motor_inertia=ELBOW)
    assert robot.actuator.params["gear_ratio"] == [1.0, 1.0, N, 1.0, 1.0, 1.0]
    assert robot.actuator.gears.reflected_inertia[2] == pytest.approx(N**2 * JM)


def test_encoder_on_survives_a_with_params_round_trip():
    """with_params re-reads the actuator's params: encoder_on was missing from them, so any
    actuator update silently moved the encoder back to the link."""
    robot = geared(encoder_on="motor").with_params(actuator={"gear_damping": 3.0})
    assert robot.actuator.gears.encoder_on_motor.tolist() == [True]
    places = ["link", "motor", "motor", "link", "link", "link"]
    arm = geared("ur5", encoder_on=places).with_params(actuator={"gear_damping": 3.0})
    assert arm.actuator.gears.encoder_on_motor.tolist() == [p == "motor" for p in places]
    assert arm.actuator.gears.damping.tolist() == [3.0] * 6


def test_encoder_on_motor_from_a_robot_file_gears_only_the_geared_joints(tmp_path):
    """A robot file can only give encoder_on as a string: with the elbow alone geared,
    "motor" was refused, so no file could put a partly geared arm's encoder on its motor.
    Now the elbow reads theta = q_m / N, the rigid joints their link angle."""
    (tmp_path / "arm.toml").write_text(
        'example_robot_data = "ur5"\n[actuator]\ntype = "torque"\n'
        f'motor_inertia = {ELBOW}\ngear_ratio = {N}\ngear_stiffness = {K}\n'
        'encoder_on = "motor"\n')
    robot = Robot.load(str(tmp_path / "arm.toml"))
    assert robot.actuator.gears.encoder_on_motor.tolist() == [False, False, True] + [False] * 3
    robot.model.gravity = pin.Motion.Zero()
    plant = DrivenPlant(robot, 1e-4)
    q = np.zeros(6)
    plant.reset(q=q, motor_q=q + 0.003)
    np.testing.assert_array_equal(plant.sensed_position, [0, 0, 0.003, 0, 0, 0])


def test_a_link_held_at_rest_under_gravity_twists_the_gear_by_exactly_g_over_k():
    """The motor step predicted the link's response to the coupling torque as if nothing else
    acted on it, so a link at rest under a load (here gravity, the motor held by its
    friction) settled at the twist g (1/k + (k h + c) h m): 3.1x g / k at k = 1e8 with a
    damping ratio ~1 (non-physical: at rest the damper carries nothing). Now g / k to
    rounding, also for the stiff gear."""
    h = 1e-4
    for k in (1e4, 1e8):
        robot = geared(gear_ratio=10.0, motor_inertia=0.005, gear_stiffness=k,
                       gear_damping=2 * np.sqrt(0.3 * k), motor_friction_coulomb=1e4)
        robot = robot.with_params(friction={"coulomb": 0.0, "viscous": 2.0})
        plant = DrivenPlant(robot, h)
        plant.reset(q=np.array([0.5]))
        plant.hold(np.zeros(1), 30000)
        q = plant.state.q
        g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)[0]
        assert plant.gears.w[0] == 0.0  # the motor is held
        assert plant.gears.theta[0] - q[0] == pytest.approx(g / k, rel=1e-6)
