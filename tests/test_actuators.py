"""tdcac_arm.actuators: the affine drive tau = gain sat(u) - damping qdot, with the DC motor's
gain N K_T / R and back-EMF damping N^2 K_T K_E / R checked against the paper's linear motor
(K_T = 16 N/A, R = 15.2 ohm, K_E = 16 V s/m, N = 1; robots/linear_motor.toml)."""

import numpy as np
import pytest

from tdcac_arm import Actuator, ConfigError, Robot

KT, R, KE = 16.0, 15.2, 16.0


def paper_motor(**kw):
    return Actuator.dc_motor(1, torque_constant=KT, resistance=R, back_emf=KE, **kw)


def test_paper_motor_gain_and_back_emf_damping():
    a = paper_motor()
    assert a.kind == "dc_motor" and a.unit == "V" and a.n == 1
    assert a.gain[0] == pytest.approx(16.0 / 15.2, rel=1e-15)  # N/V
    assert a.damping[0] == pytest.approx(256.0 / 15.2, rel=1e-15)  # N s/m
    assert a.limit[0] == np.inf
    assert a.params == {"torque_constant": [16.0], "resistance": [15.2], "back_emf": [16.0],
                        "gear_ratio": [1.0], "voltage_limit": [np.inf]}


def test_the_bundled_linear_motor_has_the_paper_drive():
    a = Robot.load("linear_motor").actuator
    assert a.kind == "dc_motor" and a.unit == "V"
    assert a.gain[0] == pytest.approx(16.0 / 15.2, rel=1e-15)
    assert a.damping[0] == pytest.approx(256.0 / 15.2, rel=1e-15)
    assert a.limit[0] == 48.0


def test_gear_ratio_scales_gain_by_n_and_damping_by_n_squared():
    a = Actuator.dc_motor(2, torque_constant=[0.1, 0.05], resistance=[2.0, 0.5],
                          back_emf=[0.1, 0.05], gear_ratio=[50.0, 100.0], voltage_limit=24.0)
    np.testing.assert_allclose(a.gain, [50 * 0.1 / 2.0, 100 * 0.05 / 0.5], rtol=1e-15)
    np.testing.assert_allclose(a.damping, [50**2 * 0.1 * 0.1 / 2.0, 100**2 * 0.05 * 0.05 / 0.5],
                               rtol=1e-15)
    np.testing.assert_array_equal(a.limit, [24.0, 24.0])


def test_the_motor_with_no_load_runs_at_u_over_k_e():
    """tau = N K_T / R (u - K_E N qdot) vanishes at the no-load speed qdot = u / (K_E N)."""
    a = paper_motor(gear_ratio=2.0)
    u = np.array([12.0])
    assert a.torque_of(u, u / (KE * 2.0))[0] == pytest.approx(0.0, abs=1e-12)
    assert a.torque_of(u, np.zeros(1))[0] == pytest.approx(2 * KT / R * 12.0, rel=1e-15)


def test_saturation_clips_at_the_limit():
    a = Actuator.torque(3, limit=[1.0, 2.0, np.inf])
    np.testing.assert_array_equal(a.saturate(np.array([5.0, -5.0, -1e9])), [1.0, -2.0, -1e9])
    np.testing.assert_array_equal(a.saturate(np.array([-1.0, 2.0, 0.5])), [-1.0, 2.0, 0.5])
    m = paper_motor(voltage_limit=48.0)
    np.testing.assert_array_equal(m.saturate(np.array([60.0])), [48.0])
    np.testing.assert_array_equal(m.saturate(np.array([-48.5])), [-48.0])
    batch = m.saturate(np.array([[60.0], [-10.0]]))  # (B, n) as the batch executor passes
    np.testing.assert_array_equal(batch, [[48.0], [-10.0]])


@pytest.mark.parametrize("u, v", [(60.0, 0.1), (-60.0, -0.2), (10.0, -0.05), (0.0, 0.3)])
def test_torque_is_gain_times_saturated_command_minus_damping_times_velocity(u, v):
    a = paper_motor(voltage_limit=48.0)
    tau = a.torque_of(a.saturate(np.array([u])), np.array([v]))[0]
    assert tau == pytest.approx(16.0 / 15.2 * np.clip(u, -48.0, 48.0) - 256.0 / 15.2 * v, rel=1e-14)


def test_torque_of_takes_the_command_as_already_saturated():
    a = paper_motor(voltage_limit=48.0)
    assert a.torque_of(np.array([60.0]), np.zeros(1))[0] == pytest.approx(60.0 * 16 / 15.2)


def test_torque_drive_is_the_identity_with_an_effort_limit():
    a = Actuator.torque(2, limit=[150.0, 28.0])
    assert a.kind == "torque" and a.unit == "N*m"
    np.testing.assert_array_equal(a.gain, [1.0, 1.0])
    np.testing.assert_array_equal(a.damping, [0.0, 0.0])
    np.testing.assert_array_equal(a.torque_of(np.array([3.0, -4.0]), np.array([9.0, 9.0])),
                                  [3.0, -4.0])
    assert Actuator.torque(1, 50.0, unit="N").unit == "N"


def test_from_dict_builds_the_same_drives():
    d = Actuator.from_dict(1, {"type": "dc_motor", "torque_constant": KT, "resistance": R,
                               "back_emf": KE, "voltage_limit": 48.0}, np.array([1000.0]))
    ref = paper_motor(voltage_limit=48.0)
    for k in ("gain", "damping", "limit"):
        np.testing.assert_array_equal(getattr(d, k), getattr(ref, k))
    t = Actuator.from_dict(2, {}, np.array([10.0, 20.0]))  # torque drive, the effort limits
    assert t.kind == "torque"
    np.testing.assert_array_equal(t.limit, [10.0, 20.0])
    with pytest.raises(ConfigError, match="unknown key"):
        Actuator.from_dict(1, {"type": "torque", "gain": 2.0}, np.ones(1))


@pytest.mark.parametrize("bad, field", [
    ({"torque_constant": 0.0}, "actuator.torque_constant"),
    ({"resistance": 0.0}, "actuator.resistance"),
    ({"back_emf": -1.0}, "actuator.back_emf"),
    ({"gear_ratio": 0.0}, "actuator.gear_ratio"),
    ({"voltage_limit": 0.0}, "actuator.voltage_limit")])
def test_dc_motor_parameters_are_validated(bad, field):
    kw = {"torque_constant": KT, "resistance": R, "back_emf": KE, **bad}
    with pytest.raises(ConfigError) as info:
        Actuator.dc_motor(1, **kw)
    assert info.value.field == field


def test_zero_back_emf_is_allowed_and_gives_no_damping():
    a = Actuator.dc_motor(1, torque_constant=KT, resistance=R, back_emf=0.0)
    assert a.damping[0] == 0.0 and a.gain[0] == pytest.approx(KT / R)
