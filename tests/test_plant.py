"""tdcac_arm.plant: the exact dry-friction plant (LCP step, stick/slip) against known answers
(issue 2, item 8). The friction laws it applies are in test_friction.py."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from tdcac_arm import Plant
from tdcac_arm.plant import solve_box_lcp

from helpers import force_driven_motor

M = 3.0  # mover mass, kg


def energy(robot, q, v):
    model = robot.model
    data = model.createData()
    Mq = pin.crba(model, data, q)
    Mq = np.triu(Mq) + np.triu(Mq, 1).T
    return 0.5 * v @ Mq @ v + pin.computePotentialEnergy(model, data, q), 0.5 * v @ Mq @ v


def test_ur5_energy_conserved_without_friction(bare_ur5):
    robot = bare_ur5.with_params(armature=0.05)
    # the elbow swings past its pi limit: the stops off (their inelastic impact dissipates)
    plant = Plant(robot, 1e-4, friction=False, joint_limits=False)
    plant.reset(q=np.array([0.3, -1.2, 1.0, 0.4, -0.6, 0.2]), v=np.array([0.5, 0, -0.5, 1, 0, -1.0]))
    e0, _ = energy(robot, plant.state.q, plant.state.v)
    drift, kmax = 0.0, 0.0
    tau = np.zeros(6)
    for k in range(20000):
        plant.step(tau)
        if k % 50 == 0:
            e, ke = energy(robot, plant.state.q, plant.state.v)
            drift, kmax = max(drift, abs(e - e0)), max(kmax, ke)
    assert kmax > 1.0  # the arm really swings under gravity
    assert drift / kmax <= 1e-3


def test_plant_acceleration_is_pin_aba(bare_ur5, rng):
    robot = bare_ur5.with_params(armature=np.linspace(0.1, 0.6, 6))
    plant = Plant(robot, 1e-4, friction=False)
    for _ in range(5):
        q, v, tau = rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 6), rng.uniform(-50, 50, 6)
        plant.reset(q=q, v=v)
        plant.step(tau)
        acc = (plant.state.v - v) / 1e-4
        ref = pin.aba(robot.model, robot.model.createData(), q, v, tau)
        np.testing.assert_allclose(acc, ref, rtol=0, atol=1e-10 * (1 + np.abs(ref).max()))


@pytest.mark.parametrize("shape", ["constant", "sine"])
def test_motor_sticks_below_breakaway(shape):
    robot = force_driven_motor(coulomb=10.0, static=12.0)
    plant = Plant(robot, 1e-4)
    for k in range(100000):  # 10 s
        f = 11.9 if shape == "constant" else 11.9 * np.sin(2 * np.pi * 0.7 * k * 1e-4)
        plant.step(np.array([f]))
    assert abs(plant.state.q[0]) < 1e-12
    assert plant.state.v[0] == 0.0
    assert plant.friction_torque[0] == pytest.approx(f, abs=1e-9)


def test_voltage_driven_motor_sticks_below_breakaway(motor):
    """The bundled motor under a voltage whose force K_T/R u is just under F_c."""
    plant = Plant(motor, 1e-4)
    u = 0.99 * motor.friction.static[0] / motor.actuator.gain[0]
    plant.run(motor.actuator.gain * u, 100000)
    assert abs(plant.state.q[0]) < 1e-12 and plant.state.v[0] == 0.0


def test_breakaway_acceleration_uses_coulomb_level():
    fc, fs = 10.0, 12.0
    f = fs * 1.001
    plant = Plant(force_driven_motor(coulomb=fc, static=fs), 1e-4)
    vs = [0.0]
    for _ in range(20):
        plant.step(np.array([f]))
        vs.append(plant.state.v[0])
    acc = np.diff(vs) / 1e-4
    np.testing.assert_allclose(acc, (f - fc) / M, rtol=1e-9)
    plant.reset()
    plant.run(np.array([fs * 0.999]), 20)
    assert plant.state.v[0] == 0.0


def test_sliding_to_rest_under_coulomb():
    fc, v0, dt = 10.0, 0.5, 1e-4
    plant = Plant(force_driven_motor(coulomb=fc), dt)
    plant.reset(v=np.array([v0]))
    k = 0
    while plant.state.v[0] != 0.0:
        plant.step(np.zeros(1))
        k += 1
        assert k < 10000
    t_stop, d_stop = M * v0 / fc, M * v0**2 / (2 * fc)
    assert abs(k * dt - t_stop) <= dt * (1 + 1e-9)
    assert abs(plant.state.q[0] - d_stop) <= v0 * dt
    plant.run(np.zeros(1), 1000)  # stays at rest
    assert plant.state.v[0] == 0.0 and plant.state.q[0] == pytest.approx(d_stop, abs=v0 * dt)


def stick_slip_reference(amp, omega, fc, fs, t_end):
    """Event-driven exact solution of m x'' = F(t) - friction, stick/slip switching."""
    force = lambda t: amp * np.sin(omega * t)  # noqa: E731
    t, x, v, mode = 0.0, 0.0, 0.0, 0  # mode 0 stick, +-1 slip direction
    segments = []
    while t < t_end - 1e-12:
        if mode == 0:
            ev = lambda tt, y: abs(force(tt)) - fs  # noqa: E731
            ev.terminal, ev.direction = True, 1
            sol = solve_ivp(lambda tt, y: [0.0, 0.0], (t, t_end), [x, 0.0], events=ev,
                            max_step=1e-3, rtol=1e-12, atol=1e-14, dense_output=True)
            segments.append(sol)
            if sol.status == 1:
                t = sol.t_events[0][0]
                mode = int(np.sign(force(t)))
            else:
                t = t_end
        else:
            d = mode
            rhs = lambda tt, y, d=d: [y[1], (force(tt) - d * fc) / M]  # noqa: E731
            ev = lambda tt, y: y[1]  # noqa: E731
            ev.terminal, ev.direction = True, -d
            sol = solve_ivp(rhs, (t, t_end), [x, v], events=ev, method="DOP853", rtol=1e-12,
                            atol=1e-14, max_step=1e-3, dense_output=True)
            segments.append(sol)
            if sol.status == 1:
                t = sol.t_events[0][0]
                x, v = sol.y_events[0][0][0], 0.0
                f = force(t)
                mode = 0 if abs(f) <= fs else int(np.sign(f))
            else:
                t = t_end
    return segments


def max_error_vs_reference(amp, omega, fc, fs, dt, t_end):
    segs = stick_slip_reference(amp, omega, fc, fs, t_end)

    def x_ref(t):
        for s in segs:
            if s.t[0] - 1e-12 <= t <= s.t[-1] + 1e-12:
                return s.sol(t)[0]
        raise AssertionError(t)

    plant = Plant(force_driven_motor(coulomb=fc, static=fs), dt)
    err = 0.0
    n = int(round(t_end / dt))
    stride = max(1, int(round(1e-3 / dt)))
    for k in range(n):
        plant.step(np.array([amp * np.sin(omega * k * dt)]))
        if (k + 1) % stride == 0:
            err = max(err, abs(plant.state.q[0] - x_ref((k + 1) * dt)))
    return err, len(segs)


def test_sinusoidal_stick_slip_matches_event_driven_reference():
    """Coulomb friction under a sine force: stick, slip, stick, slip back, ... for 4 s."""
    err, phases = max_error_vs_reference(13.0, 2 * np.pi * 0.5, 10.0, 10.0, 1e-4, 4.0)
    assert phases >= 8
    assert err < 1e-6


def test_stick_slip_with_breakaway_jump_converges_first_order():
    """With F_s > F_c the acceleration jumps by (F_s - F_c)/m at breakaway, so a fixed step
    resolves the breakaway instant to within one step: the error is O(dt) and shrinks with dt."""
    args = (13.0, 2 * np.pi * 0.5, 10.0, 12.0)
    e1, phases = max_error_vs_reference(*args, 1e-4, 2.0)
    e2, _ = max_error_vs_reference(*args, 2e-5, 2.0)
    assert phases >= 4
    bound = (12.0 - 10.0) / M * 1e-4 * 0.6  # jump x one step x slip duration
    assert e1 < bound
    assert 2.5 < e1 / e2 < 10  # first order: ~5x for a 5x smaller step


def test_ur5_holds_pose_with_static_friction_and_falls_without(bare_ur5):
    q0 = np.array([0.0, -1.0, 1.2, -0.5, 0.8, 0.0])
    robot = bare_ur5.with_params(armature=0.1)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    hold = robot.with_params(friction={"coulomb": np.abs(g) * 1.2 + 0.5})
    plant = Plant(hold, 1e-4)
    plant.reset(q=q0)
    plant.run(np.zeros(6), 50000)
    assert np.array_equal(plant.state.q, q0) and not plant.state.v.any()
    weak = robot.with_params(friction={"coulomb": np.abs(g) * 0.5})
    plant = Plant(weak, 1e-4)
    plant.reset(q=q0)
    plant.run(np.zeros(6), 5000)
    assert np.abs(plant.state.q - q0).max() > 1e-3


def test_viscous_decay_matches_closed_form():
    b, v0, dt = 6.0, 0.2, 1e-5
    plant = Plant(force_driven_motor(coulomb=0.0, viscous=b), dt)
    plant.reset(v=np.array([v0]))
    plant.run(np.zeros(1), 50000)  # 0.5 s
    t = 0.5
    v_exact = v0 * np.exp(-b * t / M)
    x_exact = v0 * M / b * (1 - np.exp(-b * t / M))
    assert plant.state.v[0] == pytest.approx(v_exact, rel=1e-3)
    assert plant.state.q[0] == pytest.approx(x_exact, rel=1e-3)


def test_voltage_motor_reduces_to_eq25(motor):
    """(M R/K_T) x'' + K_E x' + (R/K_T) F_f = u, step by step."""
    kt, r, ke = 16.0, 15.2, 16.0
    dt = 1e-4
    plant = Plant(motor, dt)
    plant.reset(v=np.array([0.05]))
    u = 30.0
    for _ in range(200):
        v0 = plant.state.v[0]
        plant.step(motor.actuator.gain * u)
        v1 = plant.state.v[0]
        lhs = M * r / kt * (v1 - v0) / dt + ke * v1 + r / kt * plant.friction_torque[0]
        assert lhs == pytest.approx(u, rel=1e-10)
    assert plant.friction_torque[0] == pytest.approx(motor.friction.coulomb[0])


def test_box_lcp_matches_brute_force(rng):
    """Random SPD problems: the pivoting solution satisfies every complementarity condition."""
    for _ in range(200):
        n = int(rng.integers(1, 7))
        A = rng.standard_normal((n, n))
        W = A @ A.T + 0.1 * np.eye(n)
        b = rng.standard_normal(n) * 3
        mu = rng.uniform(0, 2, n)
        lam, w, st = solve_box_lcp(W, b, -mu, mu, np.zeros(n, np.int8))
        np.testing.assert_allclose(w, b - W @ lam, atol=1e-9)
        assert (np.abs(lam) <= mu + 1e-12).all()
        stick = st == 0
        assert (w[stick] == 0).all()
        assert (w[(st > 0) & (mu > 0)] >= -1e-12).all() and (w[(st < 0) & (mu > 0)] <= 1e-12).all()
