"""tdcac_arm.controllers: the controller family in the sampled-data loop against known
answers (issue 3). The contract itself (base class, batch stacking) is test_controller_base.py."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tdcac_arm import Encoder
from tdcac_arm.controllers import TDC, TDCAC, TDCIVF, Observation, make_controller
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine, load_trajectory
from tdcac_arm.tuning import compensator_response

from helpers import A_TRUE, PAPER


@pytest.fixture(scope="module")
def ideal_motor(motor):
    """The bundled motor without friction and with an ideal sensor."""
    return motor.with_params(encoder=Encoder.create(1), friction={"coulomb": 0.0})


def test_ideal_tdc_tracks_eq28_within_a_micrometre(ideal_motor):
    """Exact M_bar, no friction, ideal sensor. What remains is the TDE error of a finite L:
    the one-sample change of the back-EMF term and of the command, O(L). Eq. 28 starts with
    an acceleration step (qddot_d(0+) = 2 A w^2), which sets the peak at t ~ 0.2 s:
    1.7 um at L = 1 ms, under 1 um at L = 0.5 ms."""
    traj = load_trajectory("paper_decaying_sine", 1)
    r = simulate(ideal_motor, TDC(1, mbar=A_TRUE, **PAPER), traj, 8.0)
    e = np.abs(r.error[:, 0])
    assert e.max() < 2e-6 and e[r.t > 1.0].max() < 1.2e-6
    half = simulate(ideal_motor, TDC(1, mbar=A_TRUE, **PAPER), traj, 8.0, period=5e-4)
    assert np.abs(half.error).max() < 1e-6


def _eq23_impulse_response(gamma, area, t_hit, t):
    """e(t) of eq. 23, e''' + (K_D+g) e'' + (K_P+g K_D) e' + g K_P e = area * delta'(t - t_hit),
    written as the state of the integral E = int e: E''' + ... = area delta(t - t_hit)."""
    kd, kp = PAPER["kd"], PAPER["kp"]
    def rhs(_, y):  # y = [E, e, edot]
        return [y[1], y[2], -(kd + gamma) * y[2] - (kp + gamma * kd) * y[1] - gamma * kp * y[0]]
    sol = solve_ivp(rhs, (t_hit, t[-1]), [0.0, 0.0, area], dense_output=True, rtol=1e-10,
                    atol=1e-14)
    return np.where(t >= t_hit, sol.sol(np.maximum(t, t_hit))[1], 0.0)


@pytest.mark.parametrize("gamma", [0.0, 10.0, 50.0])
def test_tdcac_error_dynamics_follow_eq23(ideal_motor, gamma):
    """A disturbance step w at t = 1 s makes the TDE error a one-sample pulse of area
    -w L / (gain M_bar); the error then follows eq. 23's impulse response."""
    w, L = 20.0, 1e-3
    gain = ideal_motor.actuator.gain[0]
    traj = DecayingSine.create(1, 0.0, 0.25)
    ctl = TDCAC(1, mbar=A_TRUE, gamma=gamma, **PAPER)
    r = simulate(ideal_motor, ctl, traj, 2.0, disturbance=lambda t: np.array([w if t >= 1.0 else 0.0]))
    area = -(-w / gain / A_TRUE) * L  # e'' + ... = eps = dH / M_bar, H = ... - w / gain
    ref = _eq23_impulse_response(gamma, -area, 1.0, r.t)
    e = r.error[:, 0]
    peak = np.abs(ref).max()
    assert peak > 1e-5
    assert np.abs(e - ref).max() < 0.05 * peak


@pytest.mark.parametrize("ratio", [0.1, 1.0, 10.0])
def test_adaptive_compensator_is_the_eq22_high_pass(ideal_motor, ratio):
    """Sinusoidal TDE error from a sinusoidal disturbance; |eps_tilde/eps| vs eq. 22."""
    gamma = 10.0
    omega = ratio * gamma
    gain = ideal_motor.actuator.gain[0]
    T = 2 * np.pi / omega
    dur = round(1.0 + 3 * T, 3)  # the loop's transients die out within ~1 s; whole periods
    traj = DecayingSine.create(1, 0.0, 0.25)
    ctl = TDCAC(1, mbar=A_TRUE, gamma=gamma, **PAPER)
    wamp = 30.0
    r = simulate(ideal_motor, ctl, traj, dur, disturbance=lambda t: np.array([wamp * np.sin(omega * t)]))
    # ideal TDE: H = K_E xdot - w / gain, eps_k = (H_k - H_{k-1}) / M_bar
    ke = 16.0
    H = ke * r.qdot[:, 0] - wamp * np.sin(omega * r.t) / gain
    eps = np.diff(H) / A_TRUE
    eps_hat = r.eps_hat[1:, 0]
    tt = r.t[1:]
    keep = tt > dur - 2 * T
    basis = np.column_stack([np.sin(omega * tt[keep]), np.cos(omega * tt[keep])])
    amp = lambda x: np.linalg.norm(np.linalg.lstsq(basis, x[keep], rcond=None)[0])  # noqa: E731
    measured = amp(eps_hat - eps) / amp(eps)
    expected = abs(compensator_response(gamma, omega))
    assert measured == pytest.approx(expected, rel=0.02)


def test_tdcac_beats_tdc_fivefold_under_coulomb_friction(motor):
    traj = load_trajectory("paper_decaying_sine", 1)
    tdc = simulate(motor, TDC(1, mbar=0.3, **PAPER), traj, 8.0).metrics()
    ac = simulate(motor, TDCAC(1, mbar=0.3, gamma=300.0, **PAPER), traj, 8.0).metrics()
    assert ac.max_abs_error[0] * 5 <= tdc.max_abs_error[0]
    assert tdc.max_abs_error[0] > 1e-4  # friction really hurts TDC


@pytest.mark.parametrize("name", ["tdc", "tdcac", "tdcsa", "tdc_ivf", "pid"])
def test_decentralised_command_ignores_other_joints(name, rng):
    gains = {"pid": dict(kp=50.0, ki=5.0, kd=2.0)}.get(name, dict(mbar=[0.5, 0.7, 0.9]))
    ctl = make_controller(name, 3, **gains)
    ctl.reset(1e-3)
    other = make_controller(name, 3, **gains)
    other.reset(1e-3)
    for k in range(50):
        args = [rng.standard_normal(3) for _ in range(7)]
        u1 = ctl.update(Observation(k * 1e-3, *args))
        args[0] = args[0] + np.array([0.0, 0.3, -2.0])  # joints 1 and 2 measured differently
        args[1] = args[1] + np.array([0.0, 1.0, 1.0])
        u2 = other.update(Observation(k * 1e-3, *args))
        assert u1[0] == u2[0]
        assert u1[1] != u2[1]


def test_tdcac_equals_ivf_from_rest(motor):
    """eps_hat = gamma (edot + K_D e + K_P int e) when e(0) = edot(0) = 0: TDCAC == TDC-IVF."""
    traj = load_trajectory("paper_decaying_sine", 1)
    a = simulate(motor, TDCAC(1, mbar=0.3, gamma=100.0, **PAPER), traj, 2.0)
    b = simulate(motor, TDCIVF(1, mbar=0.3, Gamma=100.0, **PAPER), traj, 2.0)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_saturated_command_feeds_the_tde(motor):
    """A voltage limit just above the friction voltage (F_c R / K_T = 9.5 V): TDC saturates
    at the reversals; as the TDE uses the applied voltage, the request stays near the limit."""
    lim = 10.5
    motor = motor.with_params(friction={"coulomb": 10.0})
    low = motor.with_params(actuator={"voltage_limit": lim})
    traj = load_trajectory("paper_decaying_sine", 1)
    r = simulate(low, TDC(1, mbar=0.3, **PAPER), traj, 8.0)
    free = simulate(motor, TDC(1, mbar=0.3, **PAPER), traj, 8.0)
    assert np.abs(r.applied_command).max() <= lim
    assert (np.abs(r.command) > lim).sum() >= 5  # it did saturate
    assert np.abs(r.command).max() < lim + 1.0  # no windup
    assert np.abs(r.error).max() < 1.1 * np.abs(free.error).max()
    # H_hat_k = u_{k-1} (applied) - M_bar qddot_{k-1}: check the recorded TDE core
    ctl = TDC(1, mbar=0.3)
    ctl.reset(1e-3)
    obs = Observation(0.0, *[np.array([x]) for x in (0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 4.0)])
    ctl.update(obs)
    assert ctl.signals["H_hat"][0] == pytest.approx(4.0 - 0.3 * 2.0)
