"""tdcac_arm.trajectory: eq. 28's decaying sine and the quintic against closed forms and
finite differences; building them from dicts and TOML files; their highest frequency."""

import numpy as np
import pytest

from tdcac_arm import ConfigError, UnknownNameError
from tdcac_arm.trajectory import (DecayingSine, Quintic, check_below_nyquist, check_within_limits,
                                  load_trajectory, trajectory_from_dict)

H = 1e-5  # central-difference step, s


def assert_close_relative_to_peak(x, ref, rel=1e-6):
    """|x - ref| <= rel * max |ref| on every joint."""
    scale = np.abs(ref).max(axis=0)
    assert (scale > 0).all()
    assert (np.abs(x - ref) <= rel * scale).all(), (np.abs(x - ref).max(axis=0) / scale)


def central_differences(traj, t):
    """(q(t+h) - q(t-h)) / 2h and (qdot(t+h) - qdot(t-h)) / 2h, arrays (N, n)."""
    qp, vp, _ = traj.sample((t + H)[:, None])
    qm, vm, _ = traj.sample((t - H)[:, None])
    return (qp - qm) / (2 * H), (vp - vm) / (2 * H)


SINE = DecayingSine.create(3, [0.01, -0.3, 0.8], [0.25, 1.0, 0.1], [0.0, 0.5, -1.0])


def test_decaying_sine_is_eq28():
    t = np.linspace(0, 10, 101)
    q, _, _ = SINE.sample(t[:, None])
    w = 2 * np.pi * np.array([0.25, 1.0, 0.1])
    expected = np.array([0.0, 0.5, -1.0]) + np.array([0.01, -0.3, 0.8]) * \
        (1 - np.exp(-w * t[:, None])) * np.sin(w * t[:, None])
    np.testing.assert_allclose(q, expected, rtol=1e-14, atol=1e-15)
    assert q.shape == (101, 3)


def test_decaying_sine_derivatives_match_central_differences():
    t = np.linspace(0.01, 12.0, 400)
    _, qd, qdd = SINE.sample(t[:, None])
    fd_v, fd_a = central_differences(SINE, t)
    assert_close_relative_to_peak(qd, fd_v)
    assert_close_relative_to_peak(qdd, fd_a)


def test_decaying_sine_starts_at_rest_on_the_offset():
    """q(0) = offset, qdot(0) = 0; the acceleration steps to 2 A w^2 (the envelope and the
    sine both start linearly)."""
    q, qd, qdd = SINE.sample(0.0)
    np.testing.assert_array_equal(q, [0.0, 0.5, -1.0])
    np.testing.assert_array_equal(qd, [0.0, 0.0, 0.0])
    w = 2 * np.pi * np.array([0.25, 1.0, 0.1])
    np.testing.assert_allclose(qdd, 2 * np.array([0.01, -0.3, 0.8]) * w**2, rtol=1e-14)


def test_decaying_sine_stays_inside_its_bounds():
    lo, hi = SINE.bounds()
    q, _, _ = SINE.sample(np.linspace(0, 200, 20001)[:, None])
    assert (q >= lo).all() and (q <= hi).all()
    np.testing.assert_allclose(hi - lo, 2 * np.abs([0.01, -0.3, 0.8]), rtol=1e-3)


QUINTIC = Quintic.create(2, [0.1, -0.5], [0.4, -1.5], 2.0)


def test_quintic_boundary_conditions():
    q0, v0, a0 = QUINTIC.sample(0.0)
    q1, v1, a1 = QUINTIC.sample(2.0)
    np.testing.assert_array_equal(q0, [0.1, -0.5])
    np.testing.assert_allclose(q1, [0.4, -1.5], rtol=1e-15)
    for x in (v0, a0, v1, a1):
        np.testing.assert_array_equal(x, [0.0, 0.0])
    # just inside the ends, velocity and acceleration tend to zero as well (C2 at the ends)
    _, v, a = QUINTIC.sample(np.array([[1e-6], [2.0 - 1e-6]]))
    assert np.abs(v).max() < 1e-9 and np.abs(a).max() < 1e-3


def test_quintic_holds_outside_and_peaks_at_half_time():
    q, v, a = QUINTIC.sample(np.array([[-1.0], [2.5], [100.0]]))
    np.testing.assert_allclose(q, [[0.1, -0.5], [0.4, -1.5], [0.4, -1.5]], rtol=1e-15)
    assert not v.any() and not a.any()
    qm, vm, am = QUINTIC.sample(1.0)
    d = np.array([0.3, -1.0])
    np.testing.assert_allclose(qm, [0.25, -1.0], rtol=1e-14)  # half way at half time
    np.testing.assert_allclose(vm, 1.875 * d / 2.0, rtol=1e-14)  # peak speed 15/8 d/T
    np.testing.assert_allclose(am, [0.0, 0.0], atol=1e-14)
    lo, hi = QUINTIC.bounds()
    np.testing.assert_array_equal(lo, [0.1, -1.5])
    np.testing.assert_array_equal(hi, [0.4, -0.5])


def test_quintic_derivatives_match_central_differences():
    t = np.linspace(0.01, 1.99, 199)
    _, qd, qdd = QUINTIC.sample(t[:, None])
    fd_v, fd_a = central_differences(QUINTIC, t)
    assert_close_relative_to_peak(qd, fd_v)
    assert_close_relative_to_peak(qdd, fd_a)


def test_bundled_paper_trajectory_and_dict_round_trip(tmp_path):
    ref = load_trajectory("paper_decaying_sine", 1)
    assert isinstance(ref, DecayingSine)
    assert (ref.amplitude[0], ref.frequency_hz[0], ref.offset[0]) == (0.010, 0.25, 0.0)
    for traj in (SINE, QUINTIC, ref):
        again = trajectory_from_dict(traj.to_dict(), traj.n)
        assert again.to_dict() == traj.to_dict()
    path = tmp_path / "q.toml"
    path.write_text('type = "quintic"\ndescription = "x"\nstart = 0.0\ngoal = [1.0, 2.0]\n'
                    'duration = 0.5\n')
    q = load_trajectory(str(path), 2)
    assert q.to_dict() == {"type": "quintic", "start": [0.0, 0.0], "goal": [1.0, 2.0],
                           "duration": 0.5}
    with pytest.raises(ConfigError, match="duration"):
        trajectory_from_dict({"type": "quintic", "start": 0, "goal": 1, "duration": 0.0}, 1)


def test_check_within_limits_names_the_joint():
    check_within_limits(SINE, np.array([-1, 0, -2]), np.array([1, 1, 0]), ["a", "b", "c"])
    with pytest.raises(ConfigError, match="joint b"):
        check_within_limits(SINE, np.array([-1, 0.3, -2]), np.array([1, 1, 0]), ["a", "b", "c"])


def test_max_frequency_and_the_nyquist_check():
    """max_frequency_hz: the largest f of eq. 28; 1 / duration for a quintic. Below the
    Nyquist frequency 1/(2 L) or a ConfigError naming the key that sets it."""
    sine = DecayingSine.create(2, 0.1, [0.25, 3.0])
    assert sine.max_frequency_hz == 3.0
    assert QUINTIC.max_frequency_hz == 0.5
    check_below_nyquist(sine, 0.1)  # 3 Hz < 5 Hz
    with pytest.raises(ConfigError, match=r"trajectory.frequency_hz .*2.5 Hz"):
        check_below_nyquist(sine, 0.2)  # 3 Hz > 2.5 Hz
    with pytest.raises(ConfigError, match=r"trajectory.duration"):
        check_below_nyquist(QUINTIC, 1.0)  # 0.5 Hz at Nyquist 0.5 Hz
    check_below_nyquist(object(), 1.0)  # a trajectory without max_frequency_hz is not checked


def test_trajectory_dicts_are_checked_against_the_schema():
    with pytest.raises(ConfigError, match="trajectory.amplitude"):
        trajectory_from_dict({"type": "decaying_sine", "amplitude": True, "frequency_hz": 1.0}, 1)
    with pytest.raises(ConfigError, match="trajectory.phase = 1.0 is invalid: unknown trajectory key"):
        trajectory_from_dict({"type": "decaying_sine", "amplitude": 0.1, "frequency_hz": 1.0,
                              "phase": 1.0}, 1)
    with pytest.raises(UnknownNameError, match=r"trajectory.type.*'spiral'"):
        trajectory_from_dict({"type": "spiral"}, 1)
