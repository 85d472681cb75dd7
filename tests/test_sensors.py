"""tdcac_arm.sensors: encoder rounding, counts per revolution, seeded noise, the delay line,
and the difference estimators with their first-order low-pass, against exact answers."""

import numpy as np
import pytest

from tdcac_arm import ConfigError, Encoder
from tdcac_arm.controllers import Controller
from tdcac_arm.sensors import DifferenceEstimator
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine

from helpers import force_driven_motor


# ------------------------------------------------------------------------------ encoder
def test_encoder_rounds_to_the_nearest_count():
    enc = Encoder.create(3, resolution=1e-3)
    y = enc.read(np.array([0.0123456, 0.0127, -0.0127]), None)
    np.testing.assert_allclose(y, [0.012, 0.013, -0.013], rtol=0, atol=1e-15)
    q = np.random.default_rng(0).uniform(-1, 1, (1000, 3))
    ys = np.array([enc.read(x, None) for x in q])
    counts = ys / 1e-3
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)  # whole counts
    assert np.abs(ys - q).max() <= 0.5e-3 + 1e-15  # the nearest one


def test_per_joint_resolution_and_ideal_joints_pass_through():
    enc = Encoder.create(2, resolution=[0.01, 0.0])
    q = np.array([0.1234, 0.1234])
    y = enc.read(q, None)
    assert y[0] == pytest.approx(0.12, abs=1e-15) and y[1] == 0.1234
    assert y is not q  # a new array even for an ideal sensor
    ideal = Encoder.create(2)
    out = ideal.read(q, None)
    np.testing.assert_array_equal(out, q)
    assert out is not q


def test_counts_per_rev_sets_resolution_two_pi_over_cpr():
    enc = Encoder.from_dict(2, {"counts_per_rev": [4096, 1000]})
    np.testing.assert_allclose(enc.resolution, [2 * np.pi / 4096, 2 * np.pi / 1000], rtol=1e-15)
    y = enc.read(np.array([1.0, 1.0]), None)
    np.testing.assert_allclose(y, [round(1.0 / (2 * np.pi / 4096)) * 2 * np.pi / 4096,
                                   round(1.0 / (2 * np.pi / 1000)) * 2 * np.pi / 1000], rtol=1e-14)
    with pytest.raises(ConfigError, match="only one"):
        Encoder.from_dict(1, {"counts_per_rev": 1000, "resolution": 1e-3})
    with pytest.raises(ConfigError, match="counts_per_rev"):
        Encoder.from_dict(1, {"counts_per_rev": 0})


def test_seeded_noise_is_reproducible_and_has_the_given_std():
    std = np.array([1e-3, 4e-3])
    enc = Encoder.create(2, noise_std=std)
    q = np.array([0.5, -0.2])
    n = 20000

    def draws(seed):
        g = np.random.default_rng(seed)
        return np.array([enc.read(q, g) for _ in range(n)])

    a, b = draws(7), draws(7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, draws(8))
    noise = a - q
    # sample std of n Gaussian draws: relative standard error 1 / sqrt(2 n) = 0.5 %
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.03)
    assert (np.abs(noise.mean(axis=0)) < 5 * std / np.sqrt(n)).all()
    assert abs(np.corrcoef(noise.T)[0, 1]) < 0.05  # joints draw independently
    with pytest.raises(ConfigError, match="seed"):
        enc.read(q, None)  # a noisy sensor needs a generator


def test_noise_is_added_before_rounding():
    enc = Encoder.create(1, resolution=1e-3, noise_std=5e-4)
    g = np.random.default_rng(1)
    ys = np.array([enc.read(np.array([0.0]), g)[0] for _ in range(2000)])
    np.testing.assert_allclose(ys / 1e-3, np.round(ys / 1e-3), rtol=0, atol=1e-9)
    assert set(np.round(ys / 1e-3).astype(int)) >= {-1, 0, 1}


class Recorder(Controller):
    """Zero command; keeps what the loop observed at each sample."""

    name = "recorder"

    def reset(self, period):
        super().reset(period)
        self.seen = []

    def update(self, obs):
        self.seen.append((obs.q.copy(), obs.qdot.copy(), obs.qddot_prev.copy()))
        return np.zeros_like(obs.q)


@pytest.mark.parametrize("d", [1, 3])
def test_delay_of_d_samples_shifts_readings_by_d(d):
    """An ideal encoder with delay d: at sample k the controller sees q(t_{k-d}); before
    the first d samples it sees q(t_0). The plant moves under a constant force only."""
    robot = force_driven_motor(coulomb=0.0)
    ref = DecayingSine.create(1, 0.0, 0.25)
    push = lambda t: np.array([6.0])  # noqa: E731
    seen = {}
    for delay in (0, d):
        ctl = Recorder(1)
        r = simulate(robot, ctl, ref, 0.05, encoder=Encoder.create(1, delay=delay), disturbance=push)
        seen[delay] = np.array([s[0] for s in ctl.seen])[:, 0]
    q_true = r.q[:, 0]
    assert q_true[-1] > 1e-3  # it really moves: 0.5 * 2 m/s^2 * (0.05 s)^2 = 2.5 mm
    np.testing.assert_array_equal(seen[0], q_true)
    np.testing.assert_array_equal(seen[d][d:], q_true[:-d])
    np.testing.assert_array_equal(seen[d][:d], np.full(d, q_true[0]))
    with pytest.raises(ConfigError, match="sensor.delay"):
        Encoder.create(1, delay=1.5)


# --------------------------------------------------------------------------- estimator
def test_second_difference_is_exact_for_a_quadratic():
    """q(t) = a t^2 + b t + c sampled at t_k = k L: qddot_{k-1} = 2 a and
    qdot_k = (q_k - q_{k-1}) / L = a L (2k - 1) + b, from the third sample on."""
    a, b, c, L = np.array([3.0, -0.5]), np.array([0.2, 1.0]), np.array([0.1, -2.0]), 1e-3
    est = DifferenceEstimator(L, c)
    for k in range(50):
        t = k * L
        qdot, qddot_prev = est.update(a * t * t + b * t + c)
        if k == 0:  # the history holds q_0: the loop starts at rest
            np.testing.assert_array_equal(qdot, [0.0, 0.0])
            np.testing.assert_array_equal(qddot_prev, [0.0, 0.0])
        if k >= 2:
            np.testing.assert_allclose(qddot_prev, 2 * a, rtol=1e-6)
            np.testing.assert_allclose(qdot, a * L * (2 * k - 1) + b, rtol=1e-9)


def test_sampled_quadratic_in_the_loop_gives_the_true_acceleration():
    """Through simulate: a frictionless 3 kg mover under a constant 6 N force accelerates at
    2 m/s^2, and the controller's qddot_prev (ideal sensor) is that, to rounding."""
    robot = force_driven_motor(coulomb=0.0)
    ctl = Recorder(1)
    simulate(robot, ctl, DecayingSine.create(1, 0.0, 0.25), 0.05, encoder=Encoder.create(1),
             disturbance=lambda t: np.array([6.0]))
    acc = np.array([s[2] for s in ctl.seen])[3:, 0]
    np.testing.assert_allclose(acc, 2.0, rtol=1e-6)


@pytest.mark.parametrize("wc", [30.0, 300.0, 3000.0])
def test_low_pass_is_first_order_with_alpha_one_minus_exp(wc):
    """y += alpha (x - y), alpha = 1 - exp(-w_c L): a one-sample position step of size h
    gives qdot = alpha h / L, then (1 - alpha) alpha h / L; a ramp's slope is kept (unit DC
    gain). The acceleration estimate has the same filter."""
    L, h = 1e-3, 2e-3
    alpha = 1 - np.exp(-wc * L)
    est = DifferenceEstimator(L, np.zeros(1), velocity_cutoff=wc, acceleration_cutoff=wc)
    raw = DifferenceEstimator(L, np.zeros(1))
    est.update(np.zeros(1))
    raw.update(np.zeros(1))
    v1, a1 = (x.copy() for x in est.update(np.array([h])))
    _, ar1 = raw.update(np.array([h]))
    assert v1[0] == pytest.approx(alpha * h / L, rel=1e-12)
    assert a1[0] == pytest.approx(alpha * ar1[0], rel=1e-12)
    v2, _ = est.update(np.array([h]))
    assert v2[0] == pytest.approx((1 - alpha) * alpha * h / L, rel=1e-12)
    ramp = DifferenceEstimator(L, np.zeros(1), velocity_cutoff=wc)
    for k in range(20000):
        v, _ = ramp.update(np.array([0.5 * k * L]))
    assert v[0] == pytest.approx(0.5, rel=1e-9)


def test_estimator_cutoff_must_be_positive():
    with pytest.raises(ConfigError, match="velocity_cutoff"):
        DifferenceEstimator(1e-3, np.zeros(1), velocity_cutoff=0.0)
    with pytest.raises(ConfigError, match="acceleration_cutoff"):
        DifferenceEstimator(1e-3, np.zeros(1), acceleration_cutoff=-1.0)
