"""tdcac_arm.tuning: the Hsia margin, eq. 20, the M_bar suggestion and eq. 22 against closed
forms on the 1-DOF motor (M_u = M R / K_T, constant), and the margin's prediction on the UR5."""

import numpy as np
import pytest

from tdcac_arm import Actuator, ConfigError
from tdcac_arm.controllers import TDC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine
from tdcac_arm.tuning import (command_inertia, compensator_response, eq20_bound, hsia_margin,
                              sample_configurations, suggest_mbar)

from helpers import A_TRUE, force_driven_motor


def test_command_inertia_is_the_mass_over_the_drive_gain(motor):
    """Voltage drive (gain K_T / R): M_u = M R / K_T = 2.85 V s^2/m; a force drive: M_u = M."""
    np.testing.assert_allclose(command_inertia(motor, motor.home), [[A_TRUE]], rtol=1e-14)
    direct = force_driven_motor()
    np.testing.assert_allclose(command_inertia(direct, direct.home), [[3.0]], rtol=1e-14)


@pytest.mark.parametrize("mbar", [0.3, A_TRUE, 4.0, 2 * A_TRUE - 0.01, 2 * A_TRUE + 0.01, 8.0])
def test_hsia_margin_on_the_motor_is_one_minus_mbar_over_m(motor, mbar):
    """1 DOF: A = 1 - M_bar / M_u, so norm = spectral radius = |1 - M_bar / M_u| at every q
    and TDC is stable exactly for 0 < M_bar < 2 M_u."""
    m = hsia_margin(motor, mbar, samples=25)
    expected = abs(1 - mbar / A_TRUE)
    assert m.norm == pytest.approx(expected, abs=1e-12)
    assert m.spectral_radius == pytest.approx(expected, abs=1e-12)
    assert m.stable == (mbar < 2 * A_TRUE)
    assert m.samples == 25 and len(m.worst_q) == 1
    assert motor.lower[0] <= m.worst_q[0] <= motor.upper[0]
    assert m.to_dict()["stable"] == m.stable and m.to_dict()["norm"] == m.norm


def test_eq20_bound_on_the_motor(motor):
    """(2 + L gamma) / (1 + L gamma) M_u: Hsia's 2 M_u at gamma = 0, -> M_u as gamma grows."""
    L = 1e-3
    np.testing.assert_allclose(eq20_bound(motor, L, 0.0, samples=10), [2 * A_TRUE], rtol=1e-12)
    np.testing.assert_allclose(eq20_bound(motor, L, 1000.0, samples=10), [1.5 * A_TRUE], rtol=1e-12)
    np.testing.assert_allclose(eq20_bound(motor, L, 1e9, samples=10), [A_TRUE], rtol=1e-5)


@pytest.mark.parametrize("target", [0.9, 0.5])
def test_suggest_mbar_is_the_largest_mbar_within_the_target(motor, target):
    """|1 - c M_u / M_u| <= target: the largest c is 1 + target (D = M_u by default), so
    M_bar = (1 + target) M_u; with diagonal = 1 the same M_bar comes back."""
    mbar, margin = suggest_mbar(motor, target=target, samples=20)
    assert mbar[0] == pytest.approx((1 + target) * A_TRUE, rel=1e-8)
    assert margin.norm <= target and margin.norm == pytest.approx(target, abs=1e-8)
    same, _ = suggest_mbar(motor, target=target, diagonal=1.0, samples=20)
    assert same[0] == pytest.approx((1 + target) * A_TRUE, rel=1e-8)


def test_compensator_response_is_the_eq22_high_pass():
    """G(jw) = -(jw/gamma) / (1 + jw/gamma): -(1 + j) / 2 at the corner, 0 at DC, -1 far above."""
    gamma = 10.0
    g = compensator_response(gamma, np.array([gamma, 0.0, 1e6 * gamma]))
    assert g[0] == pytest.approx(-0.5 - 0.5j, abs=1e-15)
    assert g[1] == 0
    assert g[2] == pytest.approx(-1.0, abs=1e-5)
    w = np.geomspace(0.01, 100, 9) * gamma
    np.testing.assert_allclose(np.abs(compensator_response(gamma, w)),
                               (w / gamma) / np.sqrt(1 + (w / gamma) ** 2), rtol=1e-14)
    with pytest.raises(ConfigError, match="gamma"):
        compensator_response(0.0, w)


def test_sample_configurations_start_at_home_inside_the_limits(motor, bare_ur5):
    qs = sample_configurations(motor, 50, seed=3)
    assert qs.shape == (50, 1) and qs[0, 0] == motor.home[0]
    assert (qs >= motor.lower).all() and (qs <= motor.upper).all()
    np.testing.assert_array_equal(qs, sample_configurations(motor, 50, seed=3))
    assert not np.array_equal(qs, sample_configurations(motor, 50, seed=4))
    arm = sample_configurations(bare_ur5, 200)  # UR5 limits are +-2 pi (+-pi on the elbow)
    assert arm.shape == (200, 6) and np.abs(arm).max() <= np.pi


def test_tuning_rejects_a_target_outside_0_1(motor):
    for target in (0.0, 1.0, 1.5):
        with pytest.raises(ConfigError, match="target"):
            suggest_mbar(motor, target=target)


def test_tuning_margin_predicts_divergence(bare_ur5):
    # UR5 with armature, no friction and no saturation (nothing to hide an unstable TDE)
    arm = bare_ur5.with_params(armature=[1.0, 1.0, 1.0, 0.3, 0.3, 0.3], actuator=Actuator.torque(6))
    mbar, margin = suggest_mbar(arm, target=0.9, samples=100)
    assert margin.norm <= 0.9 + 1e-9
    results = {}
    for scale in (1.0, 1.5):
        m = hsia_margin(arm, scale * mbar, samples=100)
        traj = DecayingSine.create(6, 0.2, 0.25, np.array(m.worst_q))
        r = simulate(arm, TDC(6, mbar=scale * mbar), traj, 1.0, on_divergence="return")
        results[scale] = (m.stable, r.diverged is None)
    assert results[1.0] == (True, True)
    assert results[1.5] == (False, False)


def test_suggest_armature_is_the_smallest_that_reaches_the_target():
    """so101 (no armature in its file): no Hsia target below 1 is reachable; the suggestion
    reaches 0.9, and 0.9 times it (the same fraction of each joint's inertia, 0.9 of the
    scale) does not; an arm that already reaches the target keeps its own armature."""
    import warnings

    from tdcac_arm import Robot
    from tdcac_arm.tuning import suggest_armature

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        arm = Robot.from_example_robot_data("so101")
    with pytest.raises(ConfigError, match=r"no target below 1 is reachable: add armature.*"
                                          r"armature = \[.*\] reaches 0.9"):
        suggest_mbar(arm, samples=40)
    a = suggest_armature(arm, samples=40)
    assert (a > 0).all()
    assert suggest_mbar(arm.with_params(armature=a), samples=40)[1].norm <= 0.9
    with pytest.raises(ConfigError):
        suggest_mbar(arm.with_params(armature=0.9 * a), samples=40)
    ur5 = Robot.load("ur5")
    np.testing.assert_array_equal(suggest_armature(ur5, samples=40), ur5.armature)
