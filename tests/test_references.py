"""tdcac_arm.references: sine, chirp, waypoints and samples against closed forms, the start-up
ramp's continuity, the default settle and transient estimate, and user Trajectory classes in
simulate and the sweep's batch executor."""

import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from tdcac_arm import ConfigError
from tdcac_arm.references.base import Trajectory, blend_in, smoothstep
from tdcac_arm.references.periodic import Chirp, Sine
from tdcac_arm.references.samples import Samples, write_csv
from tdcac_arm.references.startup import default_settle, startup_transient, time_constant
from tdcac_arm.references.waypoints import INTERPOLATIONS, Waypoints
from tdcac_arm.trajectory import check_below_nyquist, trajectory_from_dict

H = 1e-6  # s, central differences


def fd(traj, t):
    """Central differences of q and qdot at times t (N,)."""
    qp, vp, _ = traj.sample((t + H)[:, None])
    qm, vm, _ = traj.sample((t - H)[:, None])
    return (qp - qm) / (2 * H), (vp - vm) / (2 * H)


# ------------------------------------------------------------------------------ sine
def test_sine_is_the_closed_form_after_the_ramp_and_without_one():
    a, f, ph, off = np.array([0.2, -0.1]), np.array([0.5, 2.0]), np.array([0.3, -1.0]), 0.1
    s0 = Sine.create(2, a, f, ph, off, ramp=0.0)
    t = np.linspace(0, 3, 301)[:, None]
    w = 2 * np.pi * f
    q, qd, qdd = s0.sample(t)
    np.testing.assert_allclose(q, off + a * np.sin(w * t + ph), rtol=0, atol=1e-15)
    np.testing.assert_allclose(qd, a * w * np.cos(w * t + ph), rtol=0, atol=1e-14)
    np.testing.assert_allclose(qdd, -a * w * w * np.sin(w * t + ph), rtol=0, atol=1e-13)
    s = Sine.create(2, a, f, ph, off)  # default ramp: half a period of the lowest f
    assert s.ramp == 1.0 and s.to_dict()["ramp"] == 1.0
    late = np.linspace(1.0, 3.0, 50)[:, None]
    for x, y in zip(s.sample(late), s0.sample(late)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-15)  # w = 1, w' = w'' = 0 from T on


def test_ramp_starts_at_rest_and_is_c2():
    s = Sine.create(3, 0.2, [0.5, 1.0, 3.0], [0.0, 1.0, 2.0], 0.0, ramp=0.7)
    q, qd, qdd = s.sample(0.0)
    np.testing.assert_allclose(q, 0.2 * np.sin([0.0, 1.0, 2.0]), atol=1e-15)
    assert np.abs(qd).max() == 0 and np.abs(qdd).max() == 0
    for tj in (0.7, 0.35):  # the ramp's end and its middle: left and right limits agree
        left, right = s.sample(tj - 1e-9), s.sample(tj + 1e-9)
        for x, y, tol in zip(left, right, (1e-8, 1e-7, 1e-5)):  # jerk ~1e3 x 2e-9 s
            np.testing.assert_allclose(x, y, rtol=0, atol=tol)
    t = np.linspace(0.01, 2.0, 80)
    dq, dqd = fd(s, t)
    _, qd, qdd = s.sample(t[:, None])
    np.testing.assert_allclose(dq, qd, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(dqd, qdd, rtol=1e-6, atol=1e-6)


def test_blend_in_of_zero_length_is_the_reference_itself():
    ref = (np.ones(2), np.ones(2), np.ones(2))
    assert blend_in(0.3, 0.0, ref, np.zeros(2)) is ref


# ----------------------------------------------------------------------------- chirp
@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_instantaneous_frequency_is_the_one_asked_for(method):
    f0, f1, T = 0.5, 4.0, 5.0
    c = Chirp.create(1, 1.0, f0, f1, T, method, ramp=0.0)

    def f_asked(t):
        return f0 + (f1 - f0) * t / T if method == "linear" else f0 * (f1 / f0) ** (t / T)

    phi, f, dfdt = c.frequency(np.linspace(0, T, 11))
    np.testing.assert_allclose(f, f_asked(np.linspace(0, T, 11)), rtol=1e-14)
    # the zero crossings of q = sin(phi) are where phi = m pi: closed form, found by brentq
    if method == "linear":
        k = (f1 - f0) / T
        tm = [(-f0 + np.sqrt(f0**2 + k * m)) / k for m in range(1, 17)]
    else:
        lnk = np.log(f1 / f0)
        tm = [T * np.log1p(m * lnk / (2 * f0 * T)) / lnk for m in range(1, 17)]

    def q(t):
        return float(c.sample(t)[0][0])

    found = [brentq(q, t - 0.02, t + 0.02, xtol=1e-14) for t in tm]
    np.testing.assert_allclose(found, tm, atol=1e-11)
    # instantaneous frequency = phi' / 2 pi, checked against the phase's central difference
    t = np.linspace(0.1, T - 0.1, 40)
    dphi = (c.frequency(t + H)[0] - c.frequency(t - H)[0]) / (2 * H)
    np.testing.assert_allclose(dphi / (2 * np.pi), f_asked(t), rtol=1e-7)
    dq, dqd = fd(c, t)
    _, qd, qdd = c.sample(t[:, None])
    np.testing.assert_allclose(dq, qd, atol=1e-6)
    np.testing.assert_allclose(dqd, qdd, atol=1e-4)


def test_chirp_keeps_f1_after_the_sweep_with_a_continuous_phase():
    c = Chirp.create(1, 1.0, 1.0, 3.0, 2.0, "logarithmic", ramp=0.0)
    phi, f, dfdt = c.frequency(np.array([2.0 - 1e-9, 2.0 + 1e-9, 3.0]))
    assert phi[1] - phi[0] == pytest.approx(2 * np.pi * 3.0 * 2e-9, rel=1e-3)
    assert f[2] == pytest.approx(3.0, rel=1e-15) and dfdt[2] == 0.0
    assert phi[2] - phi[1] == pytest.approx(2 * np.pi * 3.0 * (1 - 1e-9), rel=1e-9)


def test_frequencies_above_nyquist_are_refused():
    check_below_nyquist(Chirp.create(1, 0.1, 1.0, 499.0, 1.0), 1e-3)
    with pytest.raises(ConfigError, match="frequency_end_hz.*Nyquist"):
        check_below_nyquist(Chirp.create(1, 0.1, 1.0, 500.0, 1.0), 1e-3)
    with pytest.raises(ConfigError, match="frequency_hz.*Nyquist"):
        check_below_nyquist(Sine.create(2, 0.1, [1.0, 600.0]), 1e-3)


# ------------------------------------------------------------------------- waypoints
TIMES = [0.0, 0.8, 2.0, 2.5]
POS = np.array([[0.0, 1.0], [0.4, 0.2], [-0.3, 0.5], [0.1, 1.0]])


@pytest.mark.parametrize("how", INTERPOLATIONS)
def test_waypoints_pass_through_and_are_c2_at_the_joins(how):
    w = Waypoints.create(2, TIMES, POS, how)
    q, _, _ = w.sample(np.array(TIMES)[:, None])
    np.testing.assert_allclose(q, POS, atol=1e-14)
    for tj in TIMES[1:-1]:
        left, right = w.sample(tj - 1e-8), w.sample(tj + 1e-8)
        for x, y, tol in zip(left, right, (1e-7, 1e-6, 1e-4)):
            np.testing.assert_allclose(x, y, rtol=0, atol=tol)
    _, qd, qdd = w.sample(np.array([[0.0], [2.5], [3.0]]))
    assert np.abs(qd).max() < 1e-12  # at rest at both ends, and holding after
    if how != "cubic_spline":
        assert np.abs(qdd).max() < 1e-9
    if how == "stops":
        _, qd, qdd = w.sample(np.array(TIMES)[:, None])
        assert np.abs(qd).max() < 1e-12 and np.abs(qdd).max() < 1e-9
    t = np.linspace(0.05, 2.45, 60)
    dq, dqd = fd(w, t)
    _, qd, qdd = w.sample(t[:, None])
    np.testing.assert_allclose(dq, qd, atol=1e-6)
    np.testing.assert_allclose(dqd, qdd, atol=1e-4)


def test_waypoints_from_a_file_table_and_their_errors():
    w = trajectory_from_dict({"type": "waypoints", "times": TIMES, "positions": POS.ravel().tolist(),
                              "interpolation": "stops"}, 2)
    assert isinstance(w, Waypoints) and w.max_frequency_hz == pytest.approx(2.0)
    with pytest.raises(ConfigError, match="positions.*2 per waypoint"):
        trajectory_from_dict({"type": "waypoints", "times": TIMES, "positions": [0.0] * 7}, 2)
    with pytest.raises(ConfigError, match=r"times\[2\].*increase"):
        Waypoints.create(2, [0.0, 1.0, 1.0, 2.0], POS)


# --------------------------------------------------------------------------- samples
def _logged(n=3, k=41, seed=0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.02, 0.05, k - 1)])
    q = np.cumsum(rng.normal(0, 0.01, (k, n)), axis=0)
    return t, q


def test_csv_round_trip_is_exact_at_the_file_times(tmp_path):
    t, q = _logged()
    names = ["a", "b", "c"]
    write_csv(tmp_path / "log.csv", t, q, names)
    s = Samples.load(tmp_path / "log.csv", names)
    np.testing.assert_array_equal(s.times, t)  # repr: every float read back exactly
    got = s.sample(t[:, None])[0]
    np.testing.assert_allclose(got, q, rtol=0, atol=1e-15)
    tm = 0.5 * (t[1:] + t[:-1])
    dq, dqd = fd(s, tm)
    _, qd, qdd = s.sample(tm[:, None])
    np.testing.assert_allclose(dq, qd, atol=1e-6)  # a C2 cubic spline: consistent derivatives
    np.testing.assert_allclose(dqd, qdd, atol=1e-3)


def test_file_velocities_and_accelerations_are_matched(tmp_path):
    t = np.linspace(0, 2, 21)
    q, qd, qdd = np.sin(t)[:, None], np.cos(t)[:, None], -np.sin(t)[:, None]
    write_csv(tmp_path / "x.csv", t, q, ["j"], qd, qdd)
    s = Samples.load(tmp_path / "x.csv", ["j"])
    got = s.sample(t[:, None])
    for x, y in zip(got, (q, qd, qdd)):
        np.testing.assert_allclose(x, y, atol=1e-14)
    tm = np.linspace(0.05, 1.95, 30)  # quintic Hermite of sin: error ~ h^6 / 6!
    np.testing.assert_allclose(s.sample(tm[:, None])[0][:, 0], np.sin(tm), atol=1e-9)
    np.savez(tmp_path / "x.npz", time=t, j=q[:, 0], j_vel=qd[:, 0])
    s2 = Samples.load(tmp_path / "x.npz", ["j"])
    np.testing.assert_allclose(s2.sample(t[:, None])[1], qd, atol=1e-14)
    assert s2.to_dict()["accelerations"] == "interpolant"


def test_samples_are_never_extrapolated_and_columns_are_checked(tmp_path):
    t, q = _logged()
    write_csv(tmp_path / "log.csv", t, q, ["a", "b", "c"])
    s = Samples.load(tmp_path / "log.csv", ["a", "b", "c"])
    with pytest.raises(ConfigError, match=r"defined from 0 to .* \(never extrapolated\)"):
        s.sample(t[-1] + 1e-3)
    with pytest.raises(ConfigError, match="missing: d"):
        Samples.load(tmp_path / "log.csv", ["a", "b", "d"])
    (tmp_path / "bad.csv").write_text("time,a\n0,0\n0.1,x\n")
    with pytest.raises(ConfigError, match=r"row 2 \(line 3\), column a = 'x' is invalid: a number"):
        Samples.load(tmp_path / "bad.csv", ["a"])
    write_csv(tmp_path / "late.csv", t + 0.5, q, ["a", "b", "c"])
    with pytest.raises(ConfigError, match="first time"):
        Samples.load(tmp_path / "late.csv", ["a", "b", "c"])


# ----------------------------------------------------------------- start-up, settle
def test_default_settle_is_five_time_constants():
    assert time_constant(100.0, 20.0) == pytest.approx(0.1)  # (s + 10)^2
    assert time_constant([100.0, 400.0], [20.0, 50.0]) == pytest.approx(0.1)  # slowest joint
    # s^2 + 50 s + 400 = (s + 10)(s + 40): tau = 0.1 s; an underdamped pair: 1 / (K_D / 2)
    assert time_constant(10000.0, 10.0) == pytest.approx(0.2)
    value, text = default_settle([(100.0, 20.0), (10000.0, 10.0)], 10.0)
    assert value == pytest.approx(1.0) and "5 time constants tau = 0.2 s" in text
    assert default_settle([(100.0, 20.0)], 0.6)[0] == pytest.approx(0.3)  # half the run
    assert default_settle([], 1.0)[0] == 0.0


def test_startup_transient_is_v0_over_wn_e_when_critically_damped():
    s = Sine.create(1, 0.2, 0.5, ramp=0.0)
    v0 = 0.2 * 2 * np.pi * 0.5
    assert startup_transient(s, 100.0, 20.0)[0] == pytest.approx(v0 / (10 * np.e), rel=1e-12)
    assert startup_transient(Sine.create(1, 0.2, 0.5), 100.0, 20.0)[0] == 0.0  # ramped


def test_scenario_warns_of_a_startup_transient_only_without_a_ramp():
    from tdcac_arm.scenario import scenario_from_dict

    base = {"robot": "linear_motor", "duration": 1.5, "controllers": {"tdc": {"mbar": 0.3}}}
    with pytest.warns(UserWarning, match=r"expected start-up transient about 1.16 mm"):
        scenario_from_dict({**base, "trajectory": {"type": "sine", "amplitude": 0.01,
                                                   "frequency_hz": 0.5, "ramp": 0}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sc = scenario_from_dict({**base, "trajectory": {"type": "sine", "amplitude": 0.01,
                                                        "frequency_hz": 0.5}})
    assert sc.trajectory.ramp == 1.0


# ---------------------------------------------------------------- user classes
class Ramp(Trajectory):
    """q_d = c t^3 per joint (starts at rest); only the abstract members."""

    def __init__(self, n, c):
        self._n, self.c = n, c

    @property
    def n(self):
        return self._n

    def sample(self, t):
        t = np.asarray(t, float)
        one = np.ones(self._n)
        return self.c * t**3 * one, 3 * self.c * t**2 * one, 6 * self.c * t * one


def test_user_class_works_in_simulate_and_in_the_batch_executor(motor):
    from tdcac_arm.batch import simulate_batch
    from tdcac_arm.controllers import TDC
    from tdcac_arm.simulation import SimOptions, simulate

    ref = Ramp(1, 0.01)
    r = simulate(motor, TDC(1, mbar=0.3), ref, 0.05, substeps=2)
    assert r.metadata["trajectory"] == {"type": "custom", "class": f"{__name__}.Ramp"}
    np.testing.assert_allclose(r.q_ref[:, 0], 0.01 * r.t**3, atol=1e-18)
    rows = simulate_batch(motor, [TDC(1, mbar=0.3), TDC(1, mbar=0.3)], ref, 0.05,
                          options=SimOptions(substeps=2))
    assert rows[0]["max_abs_error"] == pytest.approx(r.summary()["max_abs_error"], rel=1e-12)
    assert ref.describe() == f"custom: class = {__name__}.Ramp"


def test_object_without_to_dict_is_refused_at_the_boundary(motor):
    from tdcac_arm.controllers import TDC
    from tdcac_arm.simulation import simulate

    class Bare:
        n = 1

        def sample(self, t):
            z = np.zeros_like(np.asarray(t, float)) + np.zeros(1)
            return z, z, z

    with pytest.raises(ConfigError, match="to_dict"):
        simulate(motor, TDC(1, mbar=0.3), Bare(), 0.01)


def test_smoothstep_is_quintic():
    w, dw, ddw = smoothstep(np.array([0.0, 0.5, 1.0, 2.0]), 2.0)
    np.testing.assert_allclose(w, [0.0, 10 * 0.25**3 - 15 * 0.25**4 + 6 * 0.25**5, 0.5, 1.0],
                               rtol=1e-15)
    assert dw[0] == dw[-1] == ddw[0] == ddw[-1] == 0.0
