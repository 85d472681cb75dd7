"""Any arm a user brings (issue 14): continuous joints, floating roots, mimic joints,
unsupported joint types, physical validation, and which names are listed."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import ConfigError, Robot
from tdcac_arm.controllers import TDC, TDCAC
from tdcac_arm.robot_loading import bundled_robot_names, listed_robot_names
from tdcac_arm.robot_models import _erd_load
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine
from tdcac_arm.tuning import suggest_armature, suggest_mbar

LINK = ('<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{m}"/>'
        '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def urdf(tmp_path, joints, masses=(1.0, 0.5), name="a.urdf"):
    """A chain base -> l1 -> l2 whose two joints are ``joints`` (type, extra XML)."""
    links = "".join(LINK.format(name=f"l{i + 1}", m=m, i=0.01 * bool(m))  # massless: no inertia
                    for i, m in enumerate(masses))
    js = "".join(f'<joint name="j{i + 1}" type="{t}"><parent link="{"base" if i == 0 else f"l{i}"}"/>'
                 f'<child link="l{i + 1}"/><origin xyz="{0.2 * (i > 0)} 0 0"/><axis xyz="0 1 0"/>'
                 f'{extra}</joint>' for i, (t, extra) in enumerate(joints))
    p = tmp_path / name
    p.write_text(f'<robot name="r"><link name="base"/>{links}{js}</robot>')
    return p


LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="2"/>'


def test_continuous_joint_is_one_multi_turn_angle(tmp_path):
    arm = Robot.from_urdf(urdf(tmp_path, [("continuous", '<limit effort="10" velocity="2"/>'),
                                         ("revolute", LIMIT)]), home=[7.0, 0.5])
    assert arm.n == 2 and arm.model.nq == 3
    assert arm.joint_kinds == ("continuous", "revolute")
    np.testing.assert_array_equal(arm.lower, [-math.inf, -1.0])
    np.testing.assert_array_equal(arm.upper, [math.inf, 1.0])
    np.testing.assert_array_equal(arm.home, [7.0, 0.5])  # the angle as given, not wrapped
    np.testing.assert_allclose(arm.configuration(arm.home), [math.cos(7), math.sin(7), 0.5],
                               rtol=1e-15)
    np.testing.assert_allclose(arm.coordinates(arm.configuration(arm.home)),
                               [7.0 - 2 * math.pi, 0.5], rtol=1e-15)
    # M(q) is 2 pi periodic in the continuous angle and equals Pinocchio's on the (cos, sin) pair
    M = arm.mass_matrix(arm.home)
    np.testing.assert_allclose(M, arm.mass_matrix([7.0 - 2 * math.pi, 0.5]), rtol=1e-12)
    np.testing.assert_allclose(M, pin.crba(arm.model, arm.model.createData(),
                                           arm.configuration(arm.home)), rtol=1e-15)
    assert arm.describe()["joint_types"] == ["continuous", "revolute"]


def test_kinova_and_bravo7_load_with_continuous_joints():
    for name in ("kinova", "bravo7_no_ee"):
        arm = Robot.from_example_robot_data(name)
        kinds = arm.joint_kinds
        assert arm.n == 6 and kinds.count("continuous") == 3 and arm.model.nq == 9
        cont = np.array([k == "continuous" for k in kinds])
        assert np.isinf(arm.lower[cont]).all() and np.isfinite(arm.lower[~cont]).all()
        assert ((arm.lower <= arm.home) & (arm.home <= arm.upper)).all()
    # kinova's neutral 0 lies below joint 2's limit 0.82 rad: the default home is clipped there
    kinova = Robot.from_example_robot_data("kinova")
    assert kinova.home[1] == pytest.approx(0.820304748437, abs=1e-12)


@pytest.mark.parametrize("name", ["so100", "so101"])
def test_floating_root_is_fixed_to_the_world(name):
    """The file example-robot-data loads with a free-flyer: fixed at the identity, its
    dynamics equal those of the same URDF parsed without a root joint."""
    arm = Robot.from_example_robot_data(name)
    assert arm.n == 6 and "root_joint" not in arm.joint_names
    assert any("floating root joint root_joint fixed" in n for n in arm.source["notes"])
    fixed = pin.buildModelFromUrdf(_erd_load(name).urdf)
    q = np.random.default_rng(3).uniform(-1, 1, 6)
    np.testing.assert_allclose(arm.mass_matrix(q), pin.crba(fixed, fixed.createData(), q),
                               rtol=1e-12, atol=1e-15)
    v = np.random.default_rng(4).uniform(-1, 1, 6)
    np.testing.assert_allclose(pin.rnea(arm.model, arm.model.createData(), q, v, v),
                               pin.rnea(fixed, fixed.createData(), q, v, v), rtol=1e-12, atol=1e-12)
    assert arm.visual_model().ngeoms == _erd_load(name).visual_model.ngeoms


def test_floating_base_option_is_refused_clearly(tmp_path):
    with pytest.raises(ConfigError, match="floating_base = True .*floating bases are out of scope"):
        Robot.from_example_robot_data("so101", floating_base=True)
    with pytest.raises(ConfigError, match="floating_base = 'yes' .*true or false"):
        Robot.from_urdf(urdf(tmp_path, [("revolute", LIMIT)] * 2), floating_base="yes")
    toml = tmp_path / "r.toml"
    toml.write_text('example_robot_data = "so101"\nfloating_base = true\n')
    with pytest.raises(ConfigError, match="floating bases are out of scope"):
        Robot.load(str(toml))


@pytest.mark.parametrize("kind, shown, where", [
    ("floating", "free", "a free joint inside the chain"),
    ("planar", "planar", "a planar joint inside the chain"),
])
def test_multi_dof_joint_inside_the_chain_names_the_joint(tmp_path, kind, shown, where):
    path = urdf(tmp_path, [("revolute", LIMIT), (kind, "")])
    with pytest.raises(ConfigError, match=f"joint j2 = '{shown}' .*{where}"):
        Robot.from_urdf(path)
    # locked, it is frozen at its neutral placement and the rest is an arm
    arm = Robot.from_urdf(path, locked_joints=["j2"])
    assert arm.joint_names == ["j1"]


def test_a_robot_built_directly_is_checked_too():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    good = Robot.from_example_robot_data("double_pendulum")
    with pytest.raises(ConfigError, match="joint ball = 'spherical'"):
        Robot("x", model, good.friction, good.actuator, good.encoder, np.zeros(3))


def test_physical_validation_names_the_link_or_joint(tmp_path):
    with pytest.raises(ConfigError, match="link l2 .*mass = -0.5 .*>= 0 kg"):
        Robot.from_urdf(urdf(tmp_path, [("revolute", LIMIT)] * 2, masses=(1.0, -0.5)))
    crossed = '<limit lower="1" upper="-1" effort="10" velocity="2"/>'
    with pytest.raises(ConfigError, match=r"joint j2 limits = \[1.0, -1.0\] .*lower <= upper"):
        Robot.from_urdf(urdf(tmp_path, [("revolute", LIMIT), ("revolute", crossed)]))
    # a massless leaf link is fine while the joint still moves inertia (here: none, so named)
    with pytest.raises(ConfigError, match="joint j2 moved inertia .*give them mass or the joint "
                                          "an armature"):
        Robot.from_urdf(urdf(tmp_path, [("revolute", LIMIT)] * 2, masses=(1.0, 0.0)))
    arm = Robot.from_urdf(urdf(tmp_path, [("revolute", LIMIT)] * 2, masses=(1.0, 0.0)),
                          armature=[0.0, 0.01])
    assert np.linalg.eigvalsh(arm.mass_matrix(np.zeros(2))).min() > 0


def test_example_robot_data_panda_locks_its_mimic_finger():
    with pytest.warns(UserWarning, match="panda_finger_joint2: mimic joint locked"):
        arm = Robot.from_example_robot_data("panda")
    assert arm.n == 8 and "panda_finger_joint2" not in arm.joint_names
    assert "panda_finger_joint1" in arm.joint_names


def _reversal_run(arm):
    """TDC and TDCAC on a 0.6 s, 0.05 rad, 1 Hz reversal about home (armature as tuning
    asks; at 1 Hz the torque it takes stays below kinova's 20-80 N*m effort limits)."""
    arm = arm.with_params(armature=suggest_armature(arm, samples=50))
    mbar, margin = suggest_mbar(arm, samples=50)
    assert margin.norm <= 0.9 + 1e-9
    ref = DecayingSine.create(arm.n, 0.05, 1.0, np.clip(arm.home, arm.lower + 0.1, arm.upper - 0.1))
    return [simulate(arm, c, ref, 0.6) for c in (TDC(arm.n, mbar=0.5 * mbar),
                                                 TDCAC(arm.n, mbar=0.5 * mbar, gamma=300.0))]


@pytest.mark.parametrize("name", ["kinova", "so101"])
def test_kinova_and_so101_simulate_a_reversal(name):
    """Loaded as a user would, armature as tuning suggests: both controllers track a small
    reversal (no friction in these files: errors of a few mrad from the TDE lag at most)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to warn about on these two
        arm = Robot.from_example_robot_data(name)
    tdc, tdcac = _reversal_run(arm)
    for r in (tdc, tdcac):
        assert r.diverged is None and np.isfinite(r.q).all()
    # measured: TDC 2.1 / 3.8 mrad, TDCAC 0.23 / 0.33 mrad (kinova / so101)
    assert np.abs(tdc.error).max() < 0.01 and 3 * np.abs(tdcac.error).max() < np.abs(tdc.error).max()


def test_listed_names_are_unique_load_and_mark_bundled():
    listed = listed_robot_names()
    erd = listed["example_robot_data"]
    assert listed["bundled"] == bundled_robot_names()
    assert len(set(erd)) == len(erd) and not set(erd) & set(listed["bundled"])
    assert {"kinova", "so100", "so101", "bravo7_no_ee", "z1"} <= set(erd)
    assert not {"talos", "anymal", "hector", "allegro_left_hand"} & set(erd)


def test_viewer_places_a_continuous_arm_through_its_configuration():
    """The drawn geometry of a continuous joint at angle a and a + 2 pi is the same, and the
    trace point equals Pinocchio's forward kinematics of configuration(q)."""
    from tdcac_arm.viz.geometry import _Part

    arm = Robot.from_example_robot_data("double_pendulum_continuous")
    part = _Part(None, arm, arm.visual_model(), "robot", mode="copy")
    q = np.array([0.4, -1.1])
    a, b = part.placements(q), part.placements(q + [2 * math.pi, -2 * math.pi])
    assert len(a) > 0
    for Ta, Tb in zip(a, b):
        np.testing.assert_allclose(Ta, Tb, atol=1e-12)
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.array([math.cos(0.4), math.sin(0.4),
                                                    math.cos(-1.1), math.sin(-1.1)]))
    g = arm.visual_model().geometryObjects[-1]
    expected = (data.oMi[g.parentJoint] * g.placement).homogeneous
    np.testing.assert_allclose(a[-1], expected, atol=1e-12)
