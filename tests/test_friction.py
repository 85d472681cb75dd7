"""tdcac_arm.friction: the exact dry-friction family (validation, Stribeck bound, asymmetric
Coulomb, as applied by the plant) and the LuGre alternative, against closed forms."""

import numpy as np
import pytest

from tdcac_arm import Friction, Plant
from tdcac_arm.friction import gaz_sigmoid_friction

from helpers import force_driven_motor


def test_friction_parameters_are_validated():
    from tdcac_arm import ConfigError, ShapeError

    with pytest.raises(ConfigError, match="static"):
        Friction.create(2, coulomb=5.0, static=3.0)
    with pytest.raises(ConfigError, match="coulomb"):
        Friction.create(2, coulomb=-1.0)
    with pytest.raises(ConfigError, match="stribeck_velocity"):
        Friction.create(2, coulomb=1.0, static=2.0, stribeck_velocity=0.0)
    with pytest.raises(ShapeError, match="2 values"):
        Friction.create(2, coulomb=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="finite"):
        Friction.create(1, viscous=float("nan"))


def test_stribeck_curve_is_the_applied_sliding_friction():
    """Drive at a force that balances the Stribeck curve at v: the recorded friction equals
    F_c + (F_s - F_c) exp(-|v/v_s|^delta) + b v at the sliding velocity."""
    fc, fs, vs, b = 10.0, 14.0, 0.02, 3.0
    robot = force_driven_motor(coulomb=fc, static=fs, viscous=b, stribeck_velocity=vs,
                               stribeck_exponent=2.0)
    plant = Plant(robot, 1e-4)
    for v in (0.005, 0.02, 0.05, 0.2):
        plant.reset(v=np.array([v]))
        plant.step(np.zeros(1))
        expected = fc + (fs - fc) * np.exp(-((v / vs) ** 2)) + b * plant.state.v[0]
        assert plant.friction_torque[0] == pytest.approx(expected, rel=1e-12)


def test_asymmetric_coulomb():
    plant = Plant(force_driven_motor(coulomb=4.0, coulomb_negative=7.0), 1e-4)
    plant.reset(v=np.array([0.1]))
    plant.step(np.zeros(1))
    assert plant.friction_torque[0] == pytest.approx(4.0)
    plant.reset(v=np.array([-0.1]))
    plant.step(np.zeros(1))
    assert plant.friction_torque[0] == pytest.approx(-7.0)


def test_lugre_is_the_smooth_alternative():
    """LuGre: at steady sliding its force is g(v) + sigma2 v (closed form); under a constant
    force below breakaway it creeps, which the exact law does not."""
    from tdcac_arm import LuGre

    fc, fs, vs = 10.0, 12.0, 0.01
    lugre = LuGre.create(1, sigma0=1e5, sigma1=300.0, sigma2=2.0, coulomb=fc, static=fs,
                         stribeck_velocity=vs)
    v = 0.05
    z_force = 0.0
    for _ in range(20000):  # bristles at constant velocity reach their steady state
        z_force = lugre.step(np.array([v]), 1e-5)[0]
    g = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
    assert z_force == pytest.approx(g, rel=1e-6)

    robot = force_driven_motor(coulomb=fc, static=fs)
    plant = Plant(robot, 1e-4, lugre=LuGre.create(1, sigma0=1e5, sigma1=300.0, coulomb=fc,
                                                  static=fs, stribeck_velocity=vs))
    plant.run(np.array([0.9 * fs]), 50000)  # 5 s at 90 % of breakaway
    creep = plant.state.q[0]
    exact = Plant(robot, 1e-4)
    exact.run(np.array([0.9 * fs]), 50000)
    assert creep > 1e-6 and exact.state.q[0] == 0.0


# ----------------------------------------------------------------- the law itself, closed form
def test_bound_is_the_stribeck_curve_of_the_direction_of_motion():
    """mu(v) = F_c + (F_s - F_c) exp(-|v / v_s|^delta), with the Coulomb level of the
    direction of motion; F_s at rest in both directions."""
    f = Friction.create(2, coulomb=[2.0, 3.0], coulomb_negative=[4.0, 1.0], static=[5.0, 3.5],
                        stribeck_velocity=[0.1, 0.2], stribeck_exponent=[2.0, 1.0])
    lo, hi = f.bounds(np.zeros(2))
    np.testing.assert_array_equal(hi, [5.0, 3.5])
    np.testing.assert_array_equal(lo, [-5.0, -3.5])
    for v in (np.array([0.05, 0.3]), np.array([-0.05, -0.3])):
        e = np.exp(-np.abs(v / [0.1, 0.2]) ** np.array([2.0, 1.0]))
        lo, hi = f.bounds(v)
        np.testing.assert_allclose(hi, np.array([2.0, 3.0]) + (np.array([5.0, 3.5]) - [2.0, 3.0]) * e,
                                   rtol=1e-14)
        np.testing.assert_allclose(lo, -(np.array([4.0, 1.0]) + (np.array([5.0, 3.5]) - [4.0, 1.0]) * e),
                                   rtol=1e-14)


def test_without_stribeck_velocity_the_bound_jumps_from_static_to_coulomb():
    f = Friction.create(1, coulomb=2.0, static=5.0)  # stribeck_velocity=None: plain jump
    assert f.bounds(np.zeros(1))[1][0] == 5.0
    for v in (1e-9, 1.0, 100.0):
        lo, hi = f.bounds(np.array([v]))
        assert hi[0] == 2.0 and lo[0] == -2.0
        lo, hi = f.bounds(np.array([-v]))
        assert hi[0] == 2.0 and lo[0] == -2.0


def test_kinetic_friction_is_sign_times_bound_plus_viscous():
    f = Friction.create(2, coulomb=[2.0, 3.0], coulomb_negative=[4.0, 1.0], static=[5.0, 3.0],
                        viscous=[0.5, 0.25], stribeck_velocity=[0.1, 0.2])
    np.testing.assert_array_equal(f.kinetic(np.zeros(2)), [0.0, 0.0])
    v = np.array([0.1, -0.2])
    lo, hi = f.bounds(v)
    np.testing.assert_allclose(f.kinetic(v), [hi[0] + 0.5 * 0.1, lo[1] - 0.25 * 0.2], rtol=1e-14)
    e = np.exp(-1.0)  # |v / v_s| = 1 on both joints
    assert f.kinetic(v)[0] == pytest.approx(2.0 + 3.0 * e + 0.05, rel=1e-14)
    assert f.kinetic(v)[1] == pytest.approx(-(1.0 + 2.0 * e) - 0.05, rel=1e-14)


def test_defaults_symmetric_coulomb_and_static_at_the_coulomb_level():
    f = Friction.create(3, coulomb=[1.0, 2.0, 0.0], coulomb_negative=[1.0, 3.0, 0.0])
    np.testing.assert_array_equal(f.static, [1.0, 3.0, 0.0])  # the larger Coulomb level
    g = Friction.create(2, coulomb=1.5)
    np.testing.assert_array_equal(g.coulomb_negative, [1.5, 1.5])
    np.testing.assert_array_equal(g.static, [1.5, 1.5])
    np.testing.assert_array_equal(g.viscous, [0.0, 0.0])
    assert g.n == 2 and g.has_dry and not g.has_stribeck
    assert Friction.create(1, coulomb=1.0, static=2.0).has_stribeck
    none = Friction.none(4)
    assert none.n == 4 and not none.has_dry
    np.testing.assert_array_equal(none.kinetic(np.array([1.0, -1.0, 0.0, 3.0])), np.zeros(4))


def test_replace_keeps_derived_defaults_in_step():
    """A symmetric law stays symmetric and a default F_s follows the new Coulomb level;
    explicitly different values are kept."""
    sym = Friction.create(1, coulomb=2.0).replace(coulomb=4.0)
    assert (sym.coulomb[0], sym.coulomb_negative[0], sym.static[0]) == (4.0, 4.0, 4.0)
    asym = Friction.create(1, coulomb=2.0, coulomb_negative=3.0).replace(coulomb=4.0)
    assert (asym.coulomb[0], asym.coulomb_negative[0], asym.static[0]) == (4.0, 3.0, 4.0)
    stat = Friction.create(1, coulomb=2.0, static=6.0).replace(coulomb=4.0)
    assert (stat.coulomb[0], stat.static[0]) == (4.0, 6.0)
    strib = Friction.create(1, coulomb=1.0, static=2.0, stribeck_velocity=0.1).replace(viscous=0.3)
    assert strib.stribeck_velocity[0] == 0.1 and strib.viscous[0] == 0.3
    assert strib.to_dict() == {"coulomb": [1.0], "coulomb_negative": [1.0], "static": [2.0],
                               "stribeck_velocity": [0.1], "stribeck_exponent": [2.0],
                               "viscous": [0.3]}


def test_gaz_sigmoid_is_zero_at_rest_and_saturates():
    phi1, phi2, phi3 = np.array([0.5]), np.array([40.0]), np.array([0.04])
    assert gaz_sigmoid_friction(np.zeros(1), phi1, phi2, phi3)[0] == pytest.approx(0.0, abs=1e-15)
    big = gaz_sigmoid_friction(np.array([10.0]), phi1, phi2, phi3)[0]
    assert big == pytest.approx(0.5 - 0.5 / (1 + np.exp(-40.0 * 0.04)), rel=1e-12)
    v = np.linspace(-1, 1, 201)
    f = gaz_sigmoid_friction(v, phi1, phi2, phi3)
    assert (np.diff(f) >= 0).all()  # non-decreasing, with the sign of v
    np.testing.assert_array_equal(np.sign(f[np.abs(v) > 1e-9]), np.sign(v[np.abs(v) > 1e-9]))
