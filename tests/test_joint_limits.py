"""Joint limits as hard stops (issue 14): unilateral constraints of the plant's friction LCP.

Known answers: a joint driven into its stop stays within the limit for any torque and lands
exactly on it; the stop's impulse is the momentum lost (inelastic impact); friction and a
stop on the same joint (static friction holds a pull away from the stop, a larger pull
leaves it with (tau - F_c) / m); a UR5 resting on two stops at once moves its other joints
as the model with those two joints locked (Pinocchio's reduced model) and the stop torques
are the constraint torques; the linear motor on its +-0.15 m rail stops at 0.15 m; with the
stops off the old behaviour (the run leaves the limits and has diverged). Far from the stops
nothing changes, bit for bit; the batch plant equals the single run with and without stops;
a reference that leaves the limits is refused before simulating, in the API and the CLI.
"""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tdcac_arm import ConfigError, DivergenceError, Plant, Robot
from tdcac_arm.batch import simulate_batch
from tdcac_arm.cli import main
from tdcac_arm.controllers import TDC, Controller
from tdcac_arm.plant import stop_positions
from tdcac_arm.simulation import SimOptions, simulate
from tdcac_arm.trajectory import DecayingSine

from helpers import PAPER, force_driven_motor

M, DT, RAIL = 3.0, 1e-4, 0.15  # the mover (kg), the plant step (s), the rail's end (m)


class Constant(Controller):
    """Commands ``u`` at every sample."""

    name = "constant"

    def __init__(self, n, u):
        super().__init__(n)
        self.u = np.asarray(u, float)

    def update(self, obs):
        return self.u.copy()


# ------------------------------------------------------------------------------ 1 DOF
@settings(max_examples=30, deadline=None)
@given(log_force=st.floats(-3.0, 308.2), side=st.sampled_from([1.0, -1.0]),
       coulomb=st.sampled_from([0.0, 10.0]))
def test_a_joint_driven_into_its_stop_stays_within_the_limit_for_any_torque(log_force, side,
                                                                           coulomb):
    """From 1 mm before the stop at 0.5 m/s, under 1 mN to 1.6e308 N towards it."""
    force = side * 10.0**log_force
    plant = Plant(force_driven_motor(coulomb=coulomb), DT)
    plant.reset(q=[side * (RAIL - 1e-3)], v=[side * 0.5])
    for _ in range(100):
        plant.step(np.array([force]))
        assert abs(plant.state.q[0]) <= RAIL + 1e-9
    assert plant.state.q[0] == side * RAIL and plant.state.v[0] == 0.0  # landed, at rest
    # resting on it: the stop carries the whole push (the friction's share is 0)
    assert plant.stop_torque[0] == pytest.approx(force, rel=1e-12)
    assert plant.friction_torque[0] == 0.0


def test_the_stop_impulse_is_the_momentum_lost():
    """Frictionless, no force: the mover coasts into the stop and stops dead (inelastic)."""
    v0 = 2.0
    plant = Plant(force_driven_motor(coulomb=0.0), DT)
    plant.reset(q=[0.1 + 0.37 * v0 * DT], v=[v0])  # lands in the middle of a step
    impulse, vs = 0.0, []
    for _ in range(400):  # 250 steps to the stop
        plant.step(np.zeros(1))
        impulse += plant.stop_torque[0] * DT
        vs.append(plant.state.v[0])
    assert impulse == pytest.approx(M * v0, rel=1e-12)  # N s: all the momentum
    assert plant.state.q[0] == RAIL and plant.state.v[0] == 0.0
    assert min(vs) == 0.0  # no bounce
    hit = int(np.argmax(np.array(vs) < v0))
    assert 0 < vs[hit] < v0 and vs[hit + 1] == 0.0  # the step that lands, then at rest


def test_friction_and_a_stop_on_the_same_joint():
    fc, fs = 10.0, 12.0
    robot = force_driven_motor(coulomb=fc, static=fs)
    plant = Plant(robot, DT)
    plant.reset(q=[-RAIL])  # resting on the lower stop
    plant.run(np.array([0.99 * fs]), 10000)  # pulled away, below breakaway: held by friction
    assert plant.state.q[0] == -RAIL and plant.state.v[0] == 0.0
    assert plant.friction_torque[0] == pytest.approx(0.99 * fs, rel=1e-12)
    assert plant.stop_torque[0] == 0.0
    plant.run(np.array([-50.0]), 100)  # pushed into it: the stop carries it (<= 0)
    assert plant.state.q[0] == -RAIL and plant.stop_torque[0] == pytest.approx(-50.0, rel=1e-12)
    assert plant.friction_torque[0] == 0.0
    f = 13.0  # above breakaway: leaves with the kinetic level, (f - F_c) / m
    vs = []
    for _ in range(20):
        plant.step(np.array([f]))
        vs.append(plant.state.v[0])
    np.testing.assert_allclose(vs, (f - fc) / M * DT * np.arange(1, 21), rtol=1e-9)
    assert plant.stop_torque[0] == 0.0
    # arriving at a stop is coming to rest: static friction then holds a pull below F_s
    plant.reset(q=[-RAIL + 1e-4], v=[-0.3])
    plant.run(np.zeros(1), 50)
    assert plant.state.q[0] == -RAIL and plant.state.v[0] == 0.0
    plant.run(np.array([0.5 * (fc + fs)]), 1000)
    assert plant.state.q[0] == -RAIL and plant.state.v[0] == 0.0


def test_the_motor_driven_by_a_large_voltage_stops_at_the_end_of_its_rail():
    motor = Robot.load("linear_motor").with_params(actuator={"voltage_limit": np.inf})
    at_rest = DecayingSine.create(1, 0.0, 0.25)
    r = simulate(motor, Constant(1, [1000.0]), at_rest, 0.2)  # 1000 V: ~1 kN
    assert r.diverged is None and r.q.max() <= RAIL + 1e-9 and r.q[-1, 0] == RAIL
    assert r.qdot[-1, 0] == 0.0
    # at rest on the stop the stop carries the whole drive torque (K_T / R u, no back-EMF)
    assert r.stop_torque[-1, 0] == pytest.approx(16.0 / 15.2 * 1000.0, rel=1e-12)
    assert r.applied_torque[-1, 0] == pytest.approx(r.stop_torque[-1, 0], rel=1e-12)
    assert (r.stop_torque >= 0.0).all() and r.stop_torque[0, 0] == 0.0  # upper stop: >= 0
    # the stops off: the old behaviour, the mover passes 0.15 m and the run has diverged
    off = simulate(motor, Constant(1, [1000.0]), at_rest, 0.2, joint_limits=False,
                   on_divergence="return")
    assert off.diverged is not None and "left the joint limits" in off.diverged.reason
    with pytest.raises(DivergenceError, match="left the joint limits"):
        simulate(motor, Constant(1, [1000.0]), at_rest, 0.2, joint_limits=False)
    assert not off.stop_torque.any()


def test_the_switch_is_checked():
    with pytest.raises(ConfigError, match="joint_limits"):
        SimOptions(joint_limits="yes")
    with pytest.raises(ConfigError, match="joint_limits"):
        Plant(force_driven_motor(), DT, joint_limits=1)


def test_stop_positions_are_the_finite_limits():
    lower, upper = stop_positions(force_driven_motor())
    assert lower.tolist() == [-RAIL] and upper.tolist() == [RAIL]


# ------------------------------------------------------------------------------ UR5
@pytest.fixture(scope="module")
def ur5(bare_ur5):
    return bare_ur5.with_params(armature=0.1)


def test_a_ur5_resting_on_two_stops_moves_as_the_arm_with_those_joints_locked(ur5):
    """Elbow driven onto +pi and wrist 1 onto -2 pi (arriving at different steps); once both
    rest there, the other four joints follow Pinocchio's reduced model (those two locked at
    their limits, same semi-implicit Euler) and the stop torques are the constraint torques
    tau - (M a + h) of the locked joints."""
    model = ur5.model
    lower, upper = stop_positions(ur5)
    elbow, wrist1 = ur5.joint_index("elbow_joint"), ur5.joint_index("wrist_1_joint")
    locked = [elbow, wrist1]
    free = [i for i in range(6) if i not in locked]
    tau = np.zeros(6)
    tau[elbow], tau[wrist1] = 60.0, -20.0  # into the stops, beyond gravity and coupling
    q0 = np.array([0.3, -1.0, upper[elbow] - 0.01, lower[wrist1] + 0.02, 0.4, 0.0])
    plant = Plant(ur5, DT)
    plant.reset(q=q0, v=np.array([0.0, 0.0, 1.0, -0.5, 0.0, 0.0]))
    steps = 0
    while not (plant.state.q[elbow] == upper[elbow] and plant.state.q[wrist1] == lower[wrist1]
               and not plant.state.v[locked].any()):
        plant.step(tau)
        steps += 1
        assert (plant.state.q >= lower).all() and (plant.state.q <= upper).all()
        assert steps < 2000
    red = pin.buildReducedModel(model, [j + 1 for j in locked], plant.state.q)
    rdata = red.createData()
    qf, vf = plant.state.q[free].copy(), plant.state.v[free].copy()
    data = model.createData()
    for _ in range(2000):  # 0.2 s: the shoulder falls, the wrists swing
        q, v = plant.state.q.copy(), plant.state.v.copy()
        plant.step(tau)
        vf = vf + DT * pin.aba(red, rdata, qf, vf, tau[free])
        qf = qf + DT * vf
        assert (np.abs(plant.state.q[locked] - q0[locked] - [0.01, -0.02]) <= 1e-9).all()
        a = (plant.state.v - v) / DT
        constraint = tau - pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(plant.stop_torque[locked], constraint[locked], rtol=1e-6)
    np.testing.assert_allclose(plant.state.q[free], qf, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plant.state.v[free], vf, rtol=0, atol=1e-9)
    assert np.abs(plant.state.q[free] - q0[free]).max() > 0.05  # the free joints did move
    assert plant.stop_torque[elbow] > 0 and plant.stop_torque[wrist1] < 0  # upper, lower


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.0, 6.0))
def test_a_ur5_with_friction_never_leaves_its_limits(ur5, seed, scale):
    """Random torques up to 10^6 N m from a random start near the limits: every joint stays
    within them at every step (the stops of several joints coupled through M)."""
    rng = np.random.default_rng(seed)
    robot = ur5.with_params(friction={"coulomb": rng.uniform(0, 5, 6), "viscous": 0.2})
    lower, upper = stop_positions(robot)
    plant = Plant(robot, DT)
    side = rng.choice([-1.0, 1.0], 6)
    plant.reset(q=np.where(side > 0, upper, lower) - side * rng.uniform(0, 0.01, 6),
                v=rng.uniform(-2, 2, 6))
    for _ in range(10):
        tau = rng.standard_normal(6) * 10.0**scale
        for _ in range(20):
            plant.step(tau)
            q = plant.state.q
            assert (q >= lower - 1e-9).all() and (q <= upper + 1e-9).all()


def test_far_from_the_stops_nothing_changes(ur5):
    """The UR5 with friction, 0.5 s well inside its limits: bit-identical with and without."""
    robot = ur5.with_params(friction={"coulomb": 2.0, "static": 2.5})
    states = []
    for limits in (True, False):
        plant = Plant(robot, DT, joint_limits=limits)
        plant.reset(q=robot.home, v=np.full(6, 0.1))
        plant.run(np.array([5.0, 40.0, 10.0, 1.0, 0.5, 0.2]), 5000)
        states.append((plant.state.q.copy(), plant.state.v.copy(), plant.friction_torque.copy()))
        assert not plant.stop_torque.any()
    for a, b in zip(*states):
        np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------------------------ loop
@pytest.mark.parametrize("limits", [True, False])
def test_batch_equals_single_runs_with_and_without_stops(limits):
    """The unstable TDC (mbar = 7) swings the motor into its rail's ends: with the stops it
    hits them, without them it leaves the limits; the batch gives each run's numbers."""
    motor = Robot.load("linear_motor").with_params(actuator={"voltage_limit": np.inf})
    traj = DecayingSine.create(1, 0.01, 0.25)
    opts = SimOptions(joint_limits=limits)
    ctls = lambda: [TDC(1, mbar=m, **PAPER) for m in (0.3, 7.0)]  # noqa: E731
    rows = simulate_batch(motor, ctls(), traj, 0.5, options=opts)
    single = [simulate(motor, c, traj, 0.5, options=opts, on_divergence="return")
              for c in ctls()]
    for row, r in zip(rows, single):
        assert row["max_abs_error"] == r.summary()["max_abs_error"]  # bit for bit
        np.testing.assert_allclose(row["rms_error"], r.summary()["rms_error"], rtol=1e-12)
        assert row["diverged"] == (r.diverged is not None)
    assert [row["diverged"] for row in rows] == [False, not limits]
    if limits:
        assert np.abs(single[1].stop_torque).max() > 0 and np.abs(single[1].q).max() <= RAIL


@pytest.mark.parametrize("limits", [True, False])
def test_a_reference_beyond_the_limits_is_refused_before_simulating(limits):
    with pytest.raises(ConfigError, match="joint slider"):
        simulate(force_driven_motor(), TDC(1, mbar=3.0), DecayingSine.create(1, 0.2, 0.25),
                 0.01, joint_limits=limits)


def test_the_cli_refuses_a_reference_beyond_the_limits_in_one_line(tmp_path, capsys):
    spec = tmp_path / "past_the_rail.toml"
    spec.write_text('robot = "linear_motor"\nduration = 0.1\n'
                    '[trajectory]\ntype = "decaying_sine"\namplitude = 0.2\nfrequency_hz = 0.25\n'
                    '[controllers.tdc]\nmbar = 0.3\n')
    assert main(["run", str(spec), "--out", str(tmp_path / "out"), "--no-animation"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "slider" in err and "limits" in err
    assert not (tmp_path / "out").exists()
