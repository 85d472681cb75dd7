"""tdcac_arm.drive: armature inductance (current as a state) and cogging, against closed forms
(locked-rotor step response, its time constant L/R, the current limit's hitting time),
invariants (energy balance, energy with the ripple potential, stick under ripple) and the
L -> 0 limit (the algebraic motor of tdcac_arm.actuators)."""

import numpy as np
import pytest

from tdcac_arm import ConfigError, Robot
from tdcac_arm.controllers import TDC
from tdcac_arm.drive import Cogging, DrivenPlant, MotorElectrics
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory

KT, R, KE, M = 16.0, 15.2, 16.0, 3.0  # the paper's linear motor (robots/linear_motor.toml)


def coil(tau_e, **kw):
    return MotorElectrics.create(1, inductance=tau_e * R, resistance=R, back_emf=KE,
                                 torque_gain=KT, **kw)


def motor(**actuator):
    return Robot.load("linear_motor").with_params(actuator=actuator)


def test_locked_rotor_step_response_is_the_closed_form():
    """i(t) = u/R (1 - exp(-t R/L)) at every step end; i(L/R) = (1 - 1/e) u/R."""
    tau_e, dt, u = 1e-3, 1e-4, np.array([10.0])
    el = coil(tau_e)
    assert el.time_constant[0] == pytest.approx(tau_e, rel=1e-15)
    i, t = np.zeros(1), 0.0
    for _ in range(100):
        i, mean = el.step(i, u, np.zeros(1), dt)
        i_prev_exact = u / R * (1 - np.exp(-t / tau_e))
        t += dt
        exact = u / R * (1 - np.exp(-t / tau_e))
        np.testing.assert_allclose(i, exact, rtol=1e-9)
        # the mean is the closed-form integral over the step
        integral = u / R * dt - (exact - i_prev_exact) * tau_e
        np.testing.assert_allclose(mean * dt, integral, rtol=1e-9)
        if abs(t - tau_e) < dt / 2:
            np.testing.assert_allclose(i, (1 - np.exp(-1)) * u / R, rtol=1e-9)


def test_a_sticking_joint_sees_the_electrical_step_exactly():
    """The plant path: held by static friction, v stays exactly 0 and the friction torque
    is N K_T i(t) of the closed form at each step."""
    robot = motor(inductance=2e-3 * R).with_params(friction={"coulomb": 1e3})
    plant = DrivenPlant(robot, 1e-4)
    plant.reset(q=np.zeros(1))
    u = np.array([20.0])
    for k in range(1, 60):
        f, v = plant.hold(u, 1)
        assert plant.state.v[0] == 0.0
        mean_exact = u / R * (1 - 2e-3 / 1e-4 * np.exp(-(k - 1) * 0.05) * (1 - np.exp(-0.05)))
        np.testing.assert_allclose(f, KT * mean_exact, rtol=1e-9)
        np.testing.assert_allclose(plant.current, u / R * (1 - np.exp(-k * 0.05)), rtol=1e-9)


def test_current_limit_reached_at_the_closed_form_time():
    """u/R = 2 i_max: the current reaches i_max at t* = tau ln 2 and stays there."""
    tau_e, i_max = 1e-3, 0.5
    el = coil(tau_e, current_limit=i_max)
    u = np.array([2 * i_max * R])
    t_star = tau_e * np.log(2.0)
    dt = 1e-3  # one step over t*
    i, mean = el.step(np.zeros(1), u, np.zeros(1), dt)
    integral = 2 * i_max * t_star - 2 * i_max * tau_e * (1 - np.exp(-t_star / tau_e)) \
        + i_max * (dt - t_star)
    assert i[0] == i_max
    np.testing.assert_allclose(mean * dt, integral, rtol=1e-12)
    i2, mean2 = el.step(i, u, np.zeros(1), dt)  # held at the limit
    assert i2[0] == i_max and mean2[0] == pytest.approx(i_max, rel=1e-12)
    i3, _ = el.step(i2, -u, np.zeros(1), 1e-6)  # and leaves it when the drive reverses
    assert i3[0] < i_max


def _coil_energy(i0, i1, mean, u, v, el, dt):
    """Exact integrals over one step (u, v held): input u int i, loss R int i^2."""
    a = 1 / el.time_constant[0]
    i_inf = (u - KE * v) / R
    c = i0 - i_inf
    int_i2 = i_inf**2 * dt + 2 * i_inf * c * (1 - np.exp(-a * dt)) / a \
        + c**2 * (1 - np.exp(-2 * a * dt)) / (2 * a)
    return u * mean * dt, R * int_i2


def _energy_residual(dt):
    """Frictionless mover from rest under 8 V for 0.2 s: |input - resistive loss - magnetic
    energy - kinetic energy| / input."""
    robot = motor(inductance=2e-3 * R)
    plant = DrivenPlant(robot, dt, friction=False)
    plant.reset(q=np.zeros(1))
    el = plant.electrics
    u = 8.0
    e_in = e_r = 0.0
    for _ in range(int(round(0.2 / dt))):
        i0, v0 = plant.current[0], plant.state.v[0]
        plant.hold(np.array([u]), 1)
        a, b = _coil_energy(i0, plant.current[0], plant.mean_current[0], u, v0, el, dt)
        e_in += a
        e_r += b
    i, v = plant.current[0], plant.state.v[0]
    stored = 0.5 * el.inductance[0] * i**2 + 0.5 * M * v**2
    return abs(e_in - e_r - stored) / e_in


def test_energy_balance_of_the_coil_and_the_mover():
    """Electrical input = resistive loss + magnetic + kinetic energy to O(dt) (the back-EMF
    is held over each plant step): < 0.1 % at 0.1 ms, halving with dt."""
    fine, coarse = _energy_residual(1e-4), _energy_residual(2e-4)
    assert fine < 1e-3
    assert coarse / fine == pytest.approx(2.0, rel=0.2)


def test_vanishing_inductance_gives_the_algebraic_motor_in_closed_loop():
    """TDC on the paper's motor and trajectory (1 s): tau_e = 1 us gives the max error of
    the algebraic motor (tau_e = 0) to 1 %."""
    ref = load_trajectory("paper_decaying_sine", 1)
    errs = []
    for actuator in ({}, {"inductance": 1e-6 * R}):
        r = simulate(motor(**actuator), TDC(1, mbar=0.3), ref, 1.0, period=1e-3, substeps=10)
        errs.append(np.abs(r.error).max())
    assert errs[1] == pytest.approx(errs[0], rel=0.01)


def test_no_element_or_zero_inductance_is_the_plain_actuator():
    plain = Robot.load("linear_motor").actuator
    assert not plain.driven and plain.electrics is None and plain.cogging is None
    zero = motor(inductance=0.0).actuator
    assert not zero.driven and zero.gain == plain.gain and zero.damping == plain.damping


def test_ripple_torque_is_felt_exactly_by_a_sticking_joint():
    """Held at rest by static friction, the friction torque (plant sign: opposing +motion,
    i.e. the friction force is its negative) balances the ripple at that position exactly."""
    spec = dict(amplitude=0.8, period=0.016, phase=0.3, harmonics=[1.0, 0.3, 0.1],
                harmonic_phases=[0.0, 1.0, -0.5])
    cog = Cogging.create(1, **spec)
    robot = motor(**{f"cogging_{k}": v for k, v in spec.items()}).with_params(
        friction={"coulomb": 5.0})
    plant = DrivenPlant(robot, 1e-4)
    for q0 in (-0.011, 0.0, 0.0042, 0.031):
        plant.reset(q=np.array([q0]))
        f, _ = plant.hold(np.zeros(1), 5)
        assert plant.state.v[0] == 0.0 and plant.state.q[0] == q0
        np.testing.assert_allclose(f / 5, cog.torque(np.array([q0])), rtol=1e-12, atol=1e-15)
    # the closed form of the three harmonics at one position
    q = 0.0042
    x = 2 * np.pi * q / 0.016
    expected = 0.8 * (np.sin(x + 0.3) + 0.3 * np.sin(2 * x + 1.3) + 0.1 * np.sin(3 * x - 0.2))
    assert cog.torque(np.array([q]))[0] == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("dt", [1e-4, 5e-5])
def test_frictionless_joint_conserves_energy_with_the_ripple_potential(dt):
    """Torque drive, no friction: 1/2 M v^2 + V(q) stays constant (symplectic Euler: a
    bounded O(dt) oscillation, no drift) while the mover crosses many ripple periods."""
    spec = dict(cogging_amplitude=2.0, cogging_period=0.01, cogging_harmonics=[1.0, 0.5])
    robot = Robot.load("linear_motor").with_params(actuator={"type": "torque", **spec})
    plant = DrivenPlant(robot, dt, friction=False, joint_limits=False)
    plant.reset(q=np.zeros(1), v=np.array([0.2]))
    cog = plant.cogging
    energy = lambda: 0.5 * M * plant.state.v[0] ** 2 + cog.potential(plant.state.q)[0]
    e0, worst = energy(), 0.0
    for _ in range(int(round(0.5 / dt))):
        plant.hold(np.zeros(1), 1)
        worst = max(worst, abs(energy() - e0))
    assert plant.state.q[0] > 5 * 0.01  # crossed several periods
    assert worst / e0 < 0.02 * dt / 1e-4


def test_robot_file_keys_and_their_errors():
    act = motor(inductance=0.01, current_limit=3.0, cogging_amplitude=0.5,
                cogging_period=0.016).actuator
    assert act.driven and act.electrics.current_limit[0] == 3.0
    assert act.params["inductance"] == [0.01] and act.params["cogging_period"] == 0.016
    with pytest.raises(ConfigError, match="current_limit"):
        motor(current_limit=3.0)
    with pytest.raises(ConfigError, match="cogging_period"):
        motor(cogging_amplitude=0.5)
    with pytest.raises(ConfigError, match="harmonic"):
        motor(cogging_amplitude=0.5, cogging_period=0.01, cogging_harmonics=[1.0, 0.2],
              cogging_harmonic_phases=[0.0])
    with pytest.raises(ConfigError, match="inductance"):
        Robot.load("linear_motor").with_params(actuator={"type": "torque", "inductance": 0.1})


def _locked(**actuator):
    robot = motor(inductance=1e-3 * R, **actuator).with_params(friction={"coulomb": 1e4})
    return robot


def test_current_loop_has_its_stated_bandwidth():
    """PI with K_p = L w_c, K_i = R w_c: i / i_ref = w_c / (s + w_c) in the continuous
    limit; sampled at w_c T = 0.01 the locked-rotor step reaches 1 - 1/e at t = 1/w_c to 1 %,
    and the integral removes the steady-state error."""
    w_c, dt = 1000.0, 1e-5
    plant = DrivenPlant(_locked(current_loop_bandwidth=w_c, current_loop_period=dt), dt)
    plant.reset(q=np.zeros(1))
    u = np.array([10.0])  # i_ref = u / R
    plant.hold(u, int(round(1 / w_c / dt)))
    assert plant.current[0] == pytest.approx((1 - np.exp(-1)) * 10 / R, rel=0.01)
    plant.hold(u, 5000)  # 50 time constants
    assert plant.current[0] == pytest.approx(10 / R, rel=1e-9)


def test_current_loop_holds_its_voltage_over_its_own_sample_time():
    dt, k = 1e-5, 4
    plant = DrivenPlant(_locked(current_loop_bandwidth=2000.0, current_loop_period=k * dt), dt)
    plant.reset(q=np.zeros(1))
    volts = []
    for _ in range(12):
        plant.hold(np.array([5.0]), 1)
        volts.append(plant._voltage[0])
    assert all(volts[j] == volts[j - j % k] for j in range(12))
    assert len(set(volts)) == 3
    with pytest.raises(ConfigError, match="multiple"):
        DrivenPlant(_locked(current_loop_bandwidth=2000.0, current_loop_period=2.5 * dt), dt)


def test_saturated_current_loop_is_the_voltage_drive_at_its_limit_without_windup():
    """A limit of 2 V against a 0.5 A reference (7.6 V at rest): while saturated the coil
    sees 2 V, i = 2/R (1 - exp(-t/tau)) exactly, and the clamped integral cannot wind up
    (the current never exceeds what 2 V gives)."""
    dt = 1e-5
    plant = DrivenPlant(_locked(current_loop_bandwidth=5000.0, voltage_limit=2.0), dt)
    plant.reset(q=np.zeros(1))
    for k in range(1, 200):
        plant.hold(np.array([0.5 * R]), 1)
        assert plant.current[0] == pytest.approx(2 / R * (1 - np.exp(-k * dt / 1e-3)), rel=1e-9)
    with pytest.raises(ConfigError, match="inductance"):
        motor(current_loop_bandwidth=1000.0)


def test_dead_time_applies_the_previous_command_for_its_steps():
    """Frictionless 3 kg mover, force drive: with a dead time of 3 of 10 plant steps the new
    force acts for 7 steps (v = 7 dt F / M), the old one for the first 3 of the next hold."""
    dt = 1e-4
    robot = Robot.load("linear_motor").with_params(actuator={"type": "torque",
                                                             "dead_time": 3 * dt})
    plant = DrivenPlant(robot, dt, friction=False)
    plant.reset(q=np.zeros(1))
    plant.hold(np.array([1.5]), 10)
    assert plant.state.v[0] == pytest.approx(7 * dt * 1.5 / M, rel=1e-12)
    plant.hold(np.array([0.0]), 10)  # 3 more steps of 1.5 N, then none
    assert plant.state.v[0] == pytest.approx(10 * dt * 1.5 / M, rel=1e-12)
    with pytest.raises(ConfigError, match="multiple"):
        DrivenPlant(Robot.load("linear_motor").with_params(
            actuator={"type": "torque", "dead_time": 0.5 * dt}), dt)
    with pytest.raises(ConfigError, match="dead_time"):
        Robot.load("linear_motor").with_params(actuator={"dead_time": -1.0})


def test_robot_file_with_drive_keys_loads_and_the_batch_executor_refuses_it(tmp_path):
    """The [actuator] keys pass the file schema; the batch executor has no drive elements
    and says so instead of ignoring them."""
    from tdcac_arm._data import data_dir
    from tdcac_arm.batch import simulate_batch

    (tmp_path / "linear_motor.urdf").write_bytes(
        (data_dir("robots") / "linear_motor.urdf").read_bytes())
    toml = (data_dir("robots") / "linear_motor.toml").read_text().replace(
        "voltage_limit = 48.0", "voltage_limit = 48.0\ninductance = 0.00456\n"
        "current_limit = 3.0\ncogging_amplitude = 0.5\ncogging_period = 0.012\n"
        "cogging_harmonics = [1.0, 0.2]\ndead_time = 2e-4")
    (tmp_path / "m.toml").write_text(toml)
    robot = Robot.load(str(tmp_path / "m.toml"))
    act = robot.actuator
    assert act.electrics.time_constant[0] == pytest.approx(3e-4, rel=1e-12)
    assert act.cogging.amplitude.tolist() == [[0.5, 0.1]] and act.dead_time == 2e-4
    with pytest.raises(ConfigError, match="batch"):
        simulate_batch(robot, [TDC(1, mbar=0.3)], load_trajectory("paper_decaying_sine", 1), 0.01)
