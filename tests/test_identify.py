"""Friction identification (tdcac_arm.identify): round trips on synthetic data from this
project's own exact-stick plant and from the LuGre model, with known parameters; the
replay of the written [friction] block; the typed errors when data cannot determine a
parameter; file reading (column mapping, differentiation) and the model-based mode
(friction = torque - RNEA) against the plant's own friction."""

import gzip

import numpy as np
import pytest

from tdcac_arm import LuGre, Robot
from tdcac_arm.identify import IdentificationError, identify
from tdcac_arm.identify_data import (FrictionData, arm_friction, read_arm_log,
                                     read_friction_log)
from tdcac_arm.identify_toml import friction_toml, read_friction_block, replay
from tdcac_arm.plant import Plant

TRUE = dict(coulomb=2.0, coulomb_negative=1.5, static=3.0, stribeck_velocity=0.02,
            stribeck_exponent=2.0, viscous=5.0)


def plant_log(friction, steps=12_000, dt=1e-3, seed=0, resolution=1e-6, torque_noise=0.02):
    """Chirp drive of the 1-DOF slider (3 kg, torque drive) with the exact-stick plant:
    encoder-quantised position with noise, velocity by differentiating it, the plant's
    friction plus Gaussian torque-sensor noise."""
    rng = np.random.default_rng(seed)
    robot = Robot.load("linear_motor", actuator={"type": "torque"}, friction=friction)
    plant = Plant(robot, dt)
    t = np.arange(steps) * dt
    drive = 5.0 * np.sin(2 * np.pi * (1.0 * t + 0.15 * t ** 2))  # 1 -> ~4.6 Hz
    q, f = np.empty(steps), np.empty(steps)
    for k in range(steps):
        s = plant.step(np.array([drive[k]]))
        q[k], f[k] = s.q[0], plant.friction_torque[0]
    q_meas = np.round((q + rng.normal(0, 0.3 * resolution, steps)) / resolution) * resolution
    data = FrictionData("plant", t, q_meas, np.gradient(q_meas, t),
                        f + rng.normal(0, torque_noise, steps), "differentiated")
    return data, q, f


@pytest.fixture(scope="module")
def stribeck_log():
    return plant_log(TRUE)


def test_stribeck_round_trip_on_the_exact_stick_plant(stribeck_log):
    """Quantised, noisy encoder (velocity differentiated), noisy torque: every Stribeck
    parameter within 5 % (Coulomb levels, static, viscous) or 15 % (v_s, delta) of the
    plant's; the offset within 0.05 N; the stick samples (exact rest) left out."""
    data, _, _ = stribeck_log
    r = identify(data, "stribeck")
    p = r.params
    for k in ("coulomb", "coulomb_negative", "static", "viscous"):
        assert p[k] == pytest.approx(TRUE[k], rel=0.05), k
    for k in ("stribeck_velocity", "stribeck_exponent"):
        assert p[k] == pytest.approx(TRUE[k], rel=0.15), k
    assert abs(p["offset"]) < 0.05
    assert r.excluded_stick > 100 and r.fit[0].stick_samples == r.excluded_stick
    # the standard errors are honest: the truth lies within 5 of them (model error incl.)
    for k in ("coulomb", "coulomb_negative", "static", "viscous"):
        assert abs(p[k] - TRUE[k]) < 5 * r.stderr[k] + 0.01 * TRUE[k], k
    # sliding rows are fitted down to the torque noise (0.02 N) plus the velocity noise
    assert r.fit[0].rms_sliding_Nm < 0.06


def test_coulomb_viscous_round_trip_and_offset_convention():
    """Coulomb-viscous plant with a sensor bias of +0.3 N: the data fix only F_c+ + o and
    F_c- - o; with both levels positive the offset is 0 by convention, so the asymmetric
    levels come back as 2.3 and 1.2 (within 3 %) and the viscous within 5 %."""
    fr = dict(coulomb=2.0, coulomb_negative=1.5, viscous=5.0)
    data, _, _ = plant_log(fr, steps=8000, seed=1)
    biased = FrictionData("biased", data.t, data.q, data.v, data.tau + 0.3)
    r = identify(biased, "coulomb_viscous")
    assert r.params["offset"] == 0.0
    assert r.params["coulomb"] == pytest.approx(2.3, rel=0.03)
    assert r.params["coulomb_negative"] == pytest.approx(1.2, rel=0.03)
    assert r.params["viscous"] == pytest.approx(5.0, rel=0.05)
    # a bias beyond a level: that level is 0 and the rest is the offset
    r2 = identify(FrictionData("b", data.t, data.q, data.v, data.tau + 2.5), "coulomb_viscous")
    assert r2.params["coulomb_negative"] == 0.0
    assert r2.params["offset"] == pytest.approx(1.0, abs=0.05)
    assert r2.params["coulomb"] == pytest.approx(3.5, rel=0.03)


def test_fourier_terms_recover_a_position_dependence(stribeck_log):
    """A sinusoidal bias 0.4 sin(2 pi (q - q0) / P) in the basis' own period: with K = 1 its
    coefficient within 2 %; with K = 2 (terms correlated over the half period the data
    cover) the fitted bias function (offset included) within 0.03 N RMS of the true one."""
    data, _, _ = stribeck_log
    from tdcac_arm.friction_models import Bias

    bias = Bias.of(2, [data])
    w = 2 * np.pi * (data.q - bias.q0) / bias.period
    shifted = FrictionData("f", data.t, data.q, data.v, data.tau + 0.4 * np.sin(w))
    r1 = identify(shifted, "stribeck", fourier=1)
    assert r1.params["fourier_sin1"] == pytest.approx(0.4, rel=0.02)
    r2 = identify(shifted.every(2), "stribeck", fourier=2)
    names = r2.bias.names()
    fitted = r2.bias.basis(data.q) @ np.array([r2.params[n] for n in names])
    assert np.sqrt(np.mean((fitted - 0.4 * np.sin(w)) ** 2)) < 0.03


def lugre_log(seed=0, steps=6000, dt=2e-3):
    """Velocity reversals at two amplitudes (pre-sliding and sliding), friction from
    LuGre.simulate with known parameters, plus torque noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * dt
    v = 0.05 * np.sin(2 * np.pi * 0.5 * t) * (1 + 0.8 * np.sin(2 * np.pi * 0.07 * t))
    truth = dict(sigma0=2000.0, sigma1=3.0, sigma2=1.5, coulomb=0.3, static=0.5,
                 stribeck_velocity=0.01)
    lu = LuGre.create(1, **truth)
    lu.z = lu.steady_state(v[:1])
    f = lu.simulate(v[:, None], dt)[:, 0]
    q = np.concatenate([[0.0], np.cumsum(v[1:] * dt)])
    return FrictionData("lugre", t, q, v, f + rng.normal(0, 0.005, steps)), truth, f


def test_lugre_round_trip():
    """Output-error fit of LuGre data: the levels and sigma2 within 3 %, sigma0 within 15 %,
    v_s within 10 %; RMS down to the noise (5 mN)."""
    data, truth, _ = lugre_log()
    r = identify(data, "lugre")
    p = r.params
    for k in ("coulomb", "static", "sigma2"):
        assert p[k] == pytest.approx(truth[k], rel=0.03), k
    assert p["sigma0"] == pytest.approx(truth["sigma0"], rel=0.15)
    assert p["stribeck_velocity"] == pytest.approx(truth["stribeck_velocity"], rel=0.1)
    assert r.fit[0].rms_Nm < 0.0065
    assert r.excluded_stick == 0


def test_lugre_simulate_is_step_bit_for_bit():
    rng = np.random.default_rng(3)
    v = rng.normal(0, 0.02, (500, 2))
    v[100:150] = 0.0
    dt = rng.uniform(1e-3, 3e-3, 500)
    kw = dict(sigma0=[1e4, 3e3], sigma1=[30.0, 1.0], sigma2=[0.5, 0.1], coulomb=[0.3, 1.0],
              static=[0.5, 1.5], stribeck_velocity=[0.01, 0.02])
    a, b = LuGre.create(2, **kw), LuGre.create(2, **kw)
    F = a.simulate(v, dt)
    G = np.array([b.step(v[k], dt[k]) + b.sigma2 * v[k] for k in range(500)])
    assert np.array_equal(F, G) and np.array_equal(a.z, b.z)
    assert LuGre.create(1, **{k: x[0] for k, x in kw.items()}).to_dict()["sigma0"] == [1e4]


@pytest.mark.parametrize("model", ["stribeck", "lugre"])
def test_replay_of_the_written_block(stribeck_log, model):
    """The [friction] block reloaded from its text and driven along the logged velocity
    (Friction.kinetic / LuGre.step, what the plant applies) plus the bias terms gives the
    fitted prediction bit for bit, so the replay RMS is the stated RMS."""
    data, _, _ = stribeck_log if model == "stribeck" else lugre_log()[:1] + (None, None)
    small = data.every(2)
    r = identify(small, model, fourier=1)
    plant_part, total = replay(r, small)
    assert np.array_equal(total, r.predict(small))
    assert np.sqrt(np.mean((total - small.tau) ** 2)) == pytest.approx(r.fit[0].rms_Nm,
                                                                       rel=1e-12)
    got_model, vals = read_friction_block(friction_toml(r))
    assert got_model == model and vals == r.plant_params()
    assert "# not applied by the plant" in friction_toml(r) and "fourier_cos1" in friction_toml(r)


def test_replay_through_the_plant_reproduces_the_friction(stribeck_log):
    """The identified Stribeck block, loaded into the robot file's [friction] and stepped
    by the exact-stick plant under the same drive, reproduces the logged (noise-free)
    friction with an RMS of at most 5 % of its RMS."""
    data, _, f_true = stribeck_log
    r = identify(data, "stribeck")
    _, vals = read_friction_block(friction_toml(r))
    _, _, f_replay = plant_log(vals, torque_noise=0.0)
    assert np.sqrt(np.mean((f_replay - f_true) ** 2)) < 0.05 * np.sqrt(np.mean(f_true ** 2))


def test_errors_name_the_parameter(stribeck_log):
    data, _, _ = stribeck_log
    pos = data.v > -1e-9
    one_way = FrictionData("one way", data.t[pos], data.q[pos], data.v[pos], data.tau[pos])
    with pytest.raises(IdentificationError, match="coulomb_negative: only 0 sliding samples "
                       "with v <") as exc:
        identify(one_way, "coulomb_viscous")
    assert exc.value.parameter == "coulomb_negative"
    slow = np.abs(data.v) < 0.01  # below the Stribeck velocity 0.02 only
    crawl = FrictionData("slow", data.t[slow], data.q[slow], data.v[slow], data.tau[slow])
    with pytest.raises(IdentificationError, match="no motion above the Stribeck velocity"):
        identify(crawl, "stribeck")
    from tdcac_arm.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="did you mean 'lugre'"):
        identify(data, "lugr")
    flat = FrictionData("flat", data.t, np.zeros_like(data.q), data.v, data.tau)
    with pytest.raises(IdentificationError, match="position does not vary"):
        identify(flat, "coulomb_viscous", fourier=1)


def test_no_stribeck_dip_is_an_error():
    """Coulomb-viscous data fitted with a Stribeck curve: either static = coulomb (v_s and
    delta have no effect) or a dip as wide as the speed range (the Coulomb level is never
    reached): the parameter is named, with the advice to fit coulomb_viscous."""
    data, _, _ = plant_log(dict(coulomb=2.0, viscous=5.0), steps=3000, seed=2,
                           torque_noise=0.0)
    with pytest.raises(IdentificationError, match="fit coulomb_viscous") as exc:
        identify(data, "stribeck")
    assert exc.value.parameter in ("coulomb", "stribeck_velocity", "stribeck_exponent")


def test_read_files_columns_and_differentiation(tmp_path):
    t = np.linspace(0, 1, 201) ** 1.5  # irregular
    q = 0.3 * t ** 2
    rows = "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), q.tolist(),
                                                              (2 * q).tolist()))
    (tmp_path / "identify_log.csv").write_text("t,pos,tf\n" + rows + "\n")
    d = read_friction_log(tmp_path / "identify_log.csv", "time=t,position=pos,torque=tf")
    assert d.velocity_source == "differentiated"
    np.testing.assert_allclose(d.v[1:-1], 0.6 * t[1:-1], rtol=1e-9)  # exact for a quadratic
    (tmp_path / "identify_log.csv.gz").write_bytes(gzip.compress(
        ("time_s,q_rad,dq_rad_s,ddq_rad_s2,tau_friction_Nm\n" + "\n".join(
            f"{a!r},{b!r},1.0,0,{b!r}" for a, b in zip(t.tolist(), q.tolist()))).encode()))
    g = read_friction_log(tmp_path / "identify_log.csv.gz")
    assert g.velocity_source == "logged" and np.array_equal(g.tau, q)
    from tdcac_arm.errors import ConfigError, FormatError, UnknownNameError

    with pytest.raises(UnknownNameError, match="unknown torque column 'nope'"):
        read_friction_log(tmp_path / "identify_log.csv", "time=t,position=pos,torque=nope")
    with pytest.raises(ConfigError, match="no torque column"):
        read_friction_log(tmp_path / "identify_log.csv", "time=t,position=pos")
    (tmp_path / "identify_bad.csv").write_text("time_s,q_rad,tau_friction_Nm\n0,0,1\n1,0,x\n")
    with pytest.raises(FormatError, match="row 3: 'x' is not a number"):
        read_friction_log(tmp_path / "identify_bad.csv")
    (tmp_path / "identify_nan.csv").write_text("time_s,q_rad,tau_friction_Nm\n0,0,1\n1,nan,1\n")
    with pytest.raises(FormatError, match="row 3, column 'q_rad': not finite"):
        read_friction_log(tmp_path / "identify_nan.csv")
    (tmp_path / "identify_trunc.csv.gz").write_bytes(gzip.compress(b"time_s,q\n0,1\n")[:-6])
    with pytest.raises(FormatError, match="cannot read it as CSV or gzip"):
        read_friction_log(tmp_path / "identify_trunc.csv.gz")
    with pytest.raises(UnknownNameError, match="unknown velocity column 'qd'"):
        read_friction_log(tmp_path / "identify_log.csv", "time=t,position=pos,torque=tf,"
                          "velocity=qd")
    with pytest.raises(ConfigError, match="role 'time' is given twice"):
        read_friction_log(tmp_path / "identify_log.csv", "time=t,time=pos")
    (tmp_path / "identify_back.csv").write_text(
        "time_s,q_rad,tau_friction_Nm\n0,0,1\n1,0,1\n0.5,0,1\n2,0,1\n")
    with pytest.raises(FormatError, match="time must increase strictly"):
        read_friction_log(tmp_path / "identify_back.csv")


def test_model_based_friction_is_the_plants(tmp_path):
    """An arm log from the plant (q_k, v_k, a_k = (v_k+1 - v_k) / dt, tau_k): torque minus
    RNEA is the plant's own friction torque of each joint, to 1e-9 N*m."""
    robot = Robot.load("ur5")
    dt, steps = 1e-3, 300
    plant = Plant(robot, dt)
    rng = np.random.default_rng(0)
    g = robot.gravity(robot.home) if hasattr(robot, "gravity") else None
    import pinocchio as pin

    base = pin.computeGeneralizedGravity(robot.model, robot.model.createData(),
                                         robot.configuration(robot.home)) if g is None else g
    Q, V, A, TAU, F = [], [], [], [], []
    for k in range(steps):
        tau = base + 20 * np.sin(0.02 * k + np.arange(robot.n)) + rng.normal(0, 1, robot.n)
        q0, v0 = plant.state.q.copy(), plant.state.v.copy()
        s = plant.step(tau)
        Q.append(q0), V.append(v0), A.append((s.v - v0) / dt), TAU.append(tau)
        F.append(plant.friction_torque.copy())
    names = robot.joint_names
    head = ["time"] + [f"{r}_{j}" for r in ("q", "dq", "ddq", "tau") for j in names]
    lines = [",".join(head)] + [",".join(map(repr, [k * dt, *Q[k].tolist(), *V[k].tolist(),
                                                     *A[k].tolist(), *TAU[k].tolist()]))
                                for k in range(steps)]
    (tmp_path / "identify_arm.csv").write_text("\n".join(lines) + "\n")
    log = read_arm_log(tmp_path / "identify_arm.csv", robot)
    for j, name in enumerate(names):
        d = arm_friction(log, robot, name)
        np.testing.assert_allclose(d.tau, np.array(F)[:, j], atol=1e-9)
