"""tdcac_arm.simulation: the sampled-data loop. The command is held (ZOH) over the period,
decimated logging keeps every k-th sample, divergence is typed and truncates the result, a
disturbance adds to the command, SimOptions validates its fields, and SampledLoop steps one
run and a batch of identical runs alike.

Known answers use the frictionless force-driven linear motor (3 kg, no gravity along the
rail): the plant steps semi-implicit Euler (tdcac_arm.plant), so a force F held from rest
gives exactly v(t_k) = F t_k / m and x(t_k) = F t_k (t_k + dt) / (2 m) at the samples, with
dt = L / substeps; that is F t^2 / (2 m) plus the first-order term F t dt / (2 m).
"""

import numpy as np
import pytest

from tdcac_arm import ConfigError, DivergenceError, Encoder
from tdcac_arm.batch import stack_controllers
from tdcac_arm.controllers import TDCAC, Controller
from tdcac_arm.scenario import scenario_from_dict
from tdcac_arm.simulation import (SampledLoop, SimOptions, divergence_reason, options_with,
                                  simulate)
from tdcac_arm.trajectory import DecayingSine

from helpers import MOTOR_SCENARIO, PAPER, force_driven_motor

L, SUB = 1e-3, 10
DT = L / SUB
AT_REST = DecayingSine.create(1, 0.0, 0.25)  # amplitude 0: the reference stays at 0


class Scripted(Controller):
    """Commands ``command(k)`` at sample k and records what it was given."""

    name = "scripted"

    def __init__(self, n, command):
        super().__init__(n)
        self.command = command

    def reset(self, period):
        super().reset(period)
        self.times, self.u_prev = [], []

    def update(self, obs):
        self.times.append(obs.t)
        self.u_prev.append(obs.u_prev.copy())
        return np.atleast_1d(np.asarray(self.command(len(self.times) - 1), float))


@pytest.fixture(scope="module")
def mover():
    robot = force_driven_motor(coulomb=0.0)
    assert robot.model.inertias[robot.model.njoints - 1].mass == 3.0  # the mover, kg
    assert robot.actuator.gain[0] == 1.0 and robot.actuator.damping[0] == 0.0
    return robot


def run(robot, command, duration=0.05, **kw):
    ctl = Scripted(1, command)
    kw.setdefault("encoder", Encoder.create(1))
    return simulate(robot, ctl, AT_REST, duration, period=L, substeps=SUB, **kw), ctl


def euler_held(commands, m=3.0):
    """Positions and velocities at the samples for force commands[k] held over period k,
    stepped as the plant does (v += dt F / m; x += dt v)."""
    x = v = 0.0
    xs, vs = [], []
    for f in commands:
        xs.append(x)
        vs.append(v)
        for _ in range(SUB):
            v += DT * f / m
            x += DT * v
    return np.array(xs), np.array(vs)


# ------------------------------------------------------------------------------ ZOH
def test_constant_command_gives_the_held_force_parabola(mover):
    F, m = 6.0, 3.0
    r, ctl = run(mover, lambda k: F)
    t = r.t
    np.testing.assert_allclose(t, np.arange(50) * L, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.qdot[:, 0], F * t / m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.q[:, 0], F * t * (t + DT) / (2 * m), rtol=1e-12, atol=1e-18)
    # the continuous-time parabola, up to the integrator's first-order term
    np.testing.assert_allclose(r.q[:, 0] - F * t**2 / (2 * m), F * t * DT / (2 * m), rtol=1e-9,
                               atol=1e-18)
    assert r.q[-1, 0] == pytest.approx(F / (2 * m) * 0.049 * (0.049 + DT), rel=1e-12)  # 2.4 mm
    np.testing.assert_array_equal(r.command[:, 0], F)
    np.testing.assert_array_equal(r.applied_torque[:, 0], F)  # gain 1, no back-EMF
    np.testing.assert_array_equal(r.friction_torque[:, 0], 0.0)
    np.testing.assert_allclose(ctl.times, t, rtol=0, atol=1e-15)


def test_a_varying_command_is_held_over_each_period(mover):
    """Command k acts over [t_k, t_k + L) only: positions follow the held-force recursion,
    and the controller sees the previous applied command as u_prev (zero at the first)."""
    cmds = [6.0 * ((-1) ** (k // 3)) + 0.5 * k for k in range(40)]
    r, ctl = run(mover, lambda k: cmds[k], duration=0.04)
    x, v = euler_held(cmds)
    np.testing.assert_allclose(r.q[:, 0], x, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r.qdot[:, 0], v, rtol=1e-12, atol=1e-15)
    shifted, _ = euler_held([0.0] + cmds[:-1])  # a one-period late command would give this
    assert np.abs(r.q[:, 0] - shifted).max() > 1e-5
    np.testing.assert_array_equal(np.array(ctl.u_prev)[:, 0], [0.0] + cmds[:-1])


def test_saturated_command_is_what_is_held_and_logged(mover):
    robot = mover.with_params(actuator={"limit": 2.0})
    r, ctl = run(robot, lambda k: 6.0, duration=0.02)
    np.testing.assert_array_equal(r.command[:, 0], 6.0)
    np.testing.assert_array_equal(r.applied_command[:, 0], 2.0)
    np.testing.assert_allclose(r.qdot[:, 0], 2.0 * r.t / 3.0, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(np.array(ctl.u_prev)[1:, 0], 2.0)


# --------------------------------------------------------------------------- logging
@pytest.mark.parametrize("every", [3, 7])
def test_log_every_keeps_every_kth_sample_and_counts_all(mover, every):
    cmd = lambda k: 6.0 + np.sin(0.3 * k)  # noqa: E731
    full, _ = run(mover, cmd, duration=0.05)
    dec, _ = run(mover, cmd, duration=0.05, log_every=every)
    assert len(full.t) == 50 and len(dec.t) == len(range(0, 50, every))
    for k in ("t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command",
              "applied_torque", "friction_torque"):
        np.testing.assert_array_equal(getattr(dec, k), getattr(full, k)[::every], err_msg=k)
    a, b = dec.metadata["all_samples"], full.metadata["all_samples"]
    assert a["samples"] == b["samples"] == 50
    assert a["max_abs_error"] == b["max_abs_error"] == [float(np.abs(full.error).max())]
    assert a["rms_error"] == pytest.approx([np.sqrt((full.error**2).mean())], rel=1e-12)
    assert dec.metadata["options"]["log_every"] == every


def test_metadata_records_the_run(mover):
    r, _ = run(mover, lambda k: 1.0, duration=0.01, seed=4)
    meta = r.metadata
    assert meta["duration"] == 0.01 and meta["command_unit"] == "N*m"
    assert meta["options"]["period"] == L and meta["options"]["substeps"] == SUB
    assert meta["options"]["seed"] == 4 and meta["controller"]["name"] == "scripted"
    assert meta["trajectory"] == AT_REST.to_dict() and r.joint_names == ["slider"]


# ------------------------------------------------------------------------ divergence
def test_divergence_records_time_joint_reason_and_truncates(mover):
    """6 N from rest: x_k = t_k (t_k + dt) passes the 1 mm bound first at sample 32."""
    bound = 1e-3
    x, _ = euler_held([6.0] * 100)
    k_bad = int(np.argmax(x > bound))
    assert k_bad == 32
    r, _ = run(mover, lambda k: 6.0, error_bound=bound, on_divergence="return")
    d = r.diverged
    assert isinstance(d, DivergenceError)
    assert d.t == pytest.approx(k_bad * L, abs=1e-15) and d.joint == "slider"
    assert d.reason == f"|error| {x[k_bad]:.3g} > bound 0.001"
    assert len(r.t) == k_bad and r.t[-1] == pytest.approx((k_bad - 1) * L, abs=1e-15)
    np.testing.assert_allclose(r.q[:, 0], x[:k_bad], rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(d.last_good_q, r.q[-1])  # the last sample within bounds
    assert r.metadata["all_samples"]["samples"] == k_bad
    assert r.metrics().diverged
    with pytest.raises(DivergenceError) as info:
        run(mover, lambda k: 6.0, error_bound=bound)  # on_divergence="raise" is the default
    assert (info.value.t, info.value.joint, info.value.reason) == (d.t, d.joint, d.reason)


def test_non_finite_command_is_a_divergence(mover):
    r, _ = run(mover, lambda k: np.nan if k == 5 else 0.0, on_divergence="return")
    assert r.diverged.t == pytest.approx(5 * L, abs=1e-15)
    assert r.diverged.reason == "non-finite command or state" and len(r.t) == 5


def test_divergence_reason_names_the_first_offending_joint():
    assert divergence_reason(np.array([0.1, -2.0, 3.0]), np.zeros(3), 1.0) == (
        1, "|error| 2 > bound 1")
    assert divergence_reason(np.array([0.1, 0.2, 0.0]), np.array([0.0, 0.0, np.inf]), 1.0) == (
        2, "non-finite command or state")
    assert divergence_reason(np.array([np.nan, 5.0]), np.zeros(2), 1.0) == (
        0, "non-finite command or state")


# ----------------------------------------------------------------------- disturbance
def test_constant_disturbance_alone_moves_the_mover(mover):
    w, m = 4.5, 3.0
    seen = []

    def dist(t):
        seen.append(t)
        return np.array([w])

    r, _ = run(mover, lambda k: 0.0, disturbance=dist)
    t = r.t
    np.testing.assert_allclose(r.q[:, 0], w * t * (t + DT) / (2 * m), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r.qdot[:, 0], w * t / m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(seen, t, rtol=0, atol=1e-15)  # evaluated once per sample
    np.testing.assert_array_equal(r.applied_torque[:, 0], 0.0)  # the drive's torque only


def test_disturbance_adds_to_the_command_exactly(mover):
    cmd = lambda k: 2.0 * np.cos(0.2 * k)  # noqa: E731
    dist = lambda t: np.array([1.5 - 30.0 * t])  # noqa: E731
    a, _ = run(mover, lambda k: cmd(k) + dist(k * L)[0])
    b, _ = run(mover, cmd, disturbance=dist)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.qdot, b.qdot)


# ---------------------------------------------------------------------------- options
@pytest.mark.parametrize("kw, field", [
    ({"period": 0.0}, "L (period)"), ({"period": -1e-3}, "L (period)"),
    ({"substeps": 0}, "substeps"), ({"substeps": 100_001}, "substeps"),
    ({"substeps": 2.5}, "substeps"), ({"log_every": 0}, "log_every"),
    ({"error_bound": 0.0}, "error_bound"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"),
    ({"seed": True}, "seed"), ({"velocity_cutoff": 0.0}, "velocity_cutoff"),
    ({"acceleration_cutoff": -5.0}, "acceleration_cutoff")])
def test_sim_options_reject_bad_fields(kw, field):
    with pytest.raises(ConfigError) as info:
        SimOptions(**kw)
    assert info.value.field == field and field in str(info.value)
    assert info.value.value == next(iter(kw.values()))


def test_sim_options_defaults_and_overrides():
    o = SimOptions()
    assert (o.period, o.substeps, o.seed, o.error_bound, o.friction, o.log_every) == (
        1e-3, 10, 0, 1.0, True, 1)
    assert o.velocity_cutoff is None and o.acceleration_cutoff is None
    assert options_with(o, {}) is o
    p = options_with(o, {"substeps": 3, "seed": 2})
    assert (p.substeps, p.seed, p.period) == (3, 2, 1e-3) and o.substeps == 10
    with pytest.raises(ConfigError) as info:
        options_with(None, {"perod": 1e-3})
    assert info.value.value == "perod" and "period" in info.value.allowed


def test_simulate_rejects_a_duration_below_one_sample(mover):
    with pytest.raises(ConfigError, match="whole number of controller periods.*0.001 s"):
        run(mover, lambda k: 0.0, duration=4e-4)
    with pytest.raises(ConfigError, match="duration"):
        run(mover, lambda k: 0.0, duration=0.0)


def test_estimator_low_pass_is_settable():
    sc = scenario_from_dict({**MOTOR_SCENARIO, "duration": 1.0, "velocity_cutoff": 300.0})
    assert sc.options.velocity_cutoff == 300.0
    raw = scenario_from_dict({**MOTOR_SCENARIO, "duration": 1.0})
    a = sc.run("tdc").applied_command
    b = raw.run("tdc").applied_command
    tv = lambda x: np.abs(np.diff(x, axis=0)).sum()  # noqa: E731
    assert tv(a) < tv(b)  # filtering the velocity estimate smooths the command


# ------------------------------------------------------------------------ SampledLoop
def test_sampled_loop_gives_a_batch_of_identical_rows_the_single_run_commands(motor):
    """The same true positions fed to one run (n,) and to a batch of two identical runs
    (2, n) give the same requested and applied commands, bit for bit, with seeded encoder
    noise, quantisation, a low-pass estimator and saturation at the motor's 48 V."""
    steps = 300
    opts = SimOptions(seed=5, velocity_cutoff=500.0)
    enc = Encoder.create(1, resolution=1e-6, noise_std=2e-6)
    traj = DecayingSine.create(1, 0.01, 2.0)
    ctl = lambda: TDCAC(1, mbar=0.3, gamma=1333.0, **PAPER)  # noqa: E731
    q_true = 0.01 * np.sin(np.arange(steps) * 0.02)[:, None] + 2e-4  # (steps, 1)
    one = SampledLoop(motor, ctl(), traj, steps, opts, enc, q_true[0], np.random.default_rng(5))
    two = SampledLoop(motor, stack_controllers([ctl(), ctl()]), traj, steps, opts, enc,
                      np.repeat(q_true[:1], 2, axis=0),
                      [np.random.default_rng(5), np.random.default_rng(5)])
    saturated = 0
    for k in range(steps):
        t1, qd1, _, u1, ua1, e1 = one.sample(k, q_true[k])
        t2, qd2, _, u2, ua2, e2 = two.sample(k, np.repeat(q_true[k:k + 1], 2, axis=0))
        assert t1 == t2 == k * L and u1.shape == (1,) and u2.shape == (2, 1)
        for row in range(2):
            np.testing.assert_array_equal(u2[row], u1)
            np.testing.assert_array_equal(ua2[row], ua1)
            np.testing.assert_array_equal(e2[row], e1)
        np.testing.assert_array_equal(qd2, qd1)
        saturated += int(abs(u1[0]) > 48.0)
        one.u_prev, two.u_prev = ua1, ua2
    assert saturated > 0 and np.abs(ua1).max() <= 48.0  # the clip was exercised
    assert one.within_bounds(np.abs(e1), u1) and two.within_bounds(np.abs(e2), u2).tolist() == [
        True, True]
