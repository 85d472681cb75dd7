"""MJCF models (issue 14): Pinocchio's parser plus tdcac_arm.mjcf's corrections, checked
against known values written in the files and against MuJoCo's own compiler and integrator."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from tdcac_arm import ConfigError, FormatError, Robot
from tdcac_arm.plant import Plant

from pathlib import Path

DATA = Path(__file__).parent / "data"
DEGREES = DATA / "mjcf_arm_degrees.xml"
RADIANS = DATA / "mjcf_arm_radians.xml"
UR5E = DATA / "menagerie_ur5e" / "ur5e.xml"  # MuJoCo Menagerie's, meshes removed (LICENSE there)
D2R = math.pi / 180


def load_radians(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the mimic joint's warning
        return Robot.from_mjcf(RADIANS, **kw)


def test_degrees_file_gives_friction_damping_armature_and_limits():
    r = Robot.load(str(DEGREES))
    assert r.joint_names == ["shoulder", "elbow", "slide", "wrist"]
    assert r.joint_kinds == ("revolute", "revolute", "prismatic", "revolute")
    np.testing.assert_allclose(r.lower, [-170 * D2R, -45 * D2R, -0.05, -math.inf], rtol=1e-15)
    np.testing.assert_allclose(r.upper, [170 * D2R, 120 * D2R, 0.1, math.inf], rtol=1e-15)
    np.testing.assert_array_equal(r.friction.coulomb, [0.2, 0.05, 0.0, 0.0])
    np.testing.assert_array_equal(r.friction.viscous, [0.3, 0.1, 2.0, 0.0])
    np.testing.assert_array_equal(r.armature, [0.05, 0.01, 0.2, 0.0])
    # the Pinocchio model no longer holds them: the Friction object is their one home
    assert not np.any(r.model.damping) and not np.any(r.model.friction)
    assert r.source["mjcf"] == str(DEGREES.resolve())
    # M[2,2] (slide) = moved mass + armature: links 3 and 4 (0.3 + 0.2 kg) + 0.2 kg
    assert r.mass_matrix(np.zeros(4))[2, 2] == pytest.approx(0.7, rel=1e-12)


def test_radians_file_defaults_free_root_unlimited_slide_and_coupling():
    with pytest.warns(UserWarning, match="j4: mimic joint locked"):
        r = Robot.from_mjcf(RADIANS)
    assert r.joint_names == ["j1", "j2", "j3"]  # float fixed, j4 (follows j1) locked
    np.testing.assert_array_equal(r.lower, [-1.0, -math.inf, -math.inf])  # limited="false"
    np.testing.assert_array_equal(r.upper, [1.0, math.inf, math.inf])
    # class "main" for j1, childclass "wrist" for j2 and its descendants
    np.testing.assert_array_equal(r.friction.coulomb, [0.0, 0.11, 0.11])
    np.testing.assert_array_equal(r.friction.viscous, [0.7, 0.2, 0.2])
    np.testing.assert_array_equal(r.armature, [0.02, 0.02, 0.02])
    notes = " ".join(r.source["notes"])
    assert "j4 mimics j1" in notes and "floating root joint float fixed" in notes


def test_ranges_and_joint_parameters_equal_mujocos_compiler():
    mujoco = pytest.importorskip("mujoco")
    for path, robot in ((DEGREES, Robot.from_mjcf(DEGREES)), (RADIANS, load_radians()),
                        (UR5E, Robot.from_mjcf(UR5E))):
        m = mujoco.MjModel.from_xml_path(str(path))
        for i, name in enumerate(robot.joint_names):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            dof = m.jnt_dofadr[j]
            lim = m.jnt_range[j] if m.jnt_limited[j] else [-math.inf, math.inf]
            np.testing.assert_allclose([robot.lower[i], robot.upper[i]], lim, rtol=1e-15)
            assert robot.armature[i] == m.dof_armature[dof]
            assert robot.friction.viscous[i] == m.dof_damping[dof]
            assert robot.friction.coulomb[i] == m.dof_frictionloss[dof]


def _mujoco_run(mujoco, path, q0, dt, steps, damping):
    """MuJoCo's Euler (semi-implicit, damping implicit) with only rigid-body dynamics:
    no contacts, limits, frictionloss or actuators (Menagerie's position servos); joint
    damping kept or zeroed."""
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.timestep = dt
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
                           | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
                           | mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    if not damping:
        m.dof_damping[:] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return d.qpos.copy(), d.qvel.copy()


@pytest.mark.parametrize("path, q0, damping", [
    (DEGREES, [0.3, 0.9, 0.02, -0.4], False),
    (DEGREES, [0.3, 0.9, 0.02, -0.4], True),
    (UR5E, [-1.5708, -1.2, 1.5708, -1.5708, -1.5708, 0.3], True),
], ids=["test_arm", "test_arm_damped", "menagerie_ur5e_damped"])
def test_plant_equals_mujoco_euler_over_one_second(path, q0, damping):
    """Zero torque under gravity from a tilted pose, 1 s at dt = 1 ms: the frictionless plant
    (damping: only the viscous part of the file's friction) and MuJoCo's Euler integrator take
    the same semi-implicit step, so they agree to round-off (1e-9 rad is the bound asked)."""
    mujoco = pytest.importorskip("mujoco")
    dt, steps = 1e-3, 1000
    robot = Robot.from_mjcf(path)
    if damping:
        plant = Plant(robot.with_params(friction={"coulomb": 0.0}), dt, joint_limits=False)
    else:
        plant = Plant(robot, dt, friction=False, joint_limits=False)
    q0 = np.array(q0)
    plant.reset(q0)
    for _ in range(steps):
        plant.step(np.zeros(robot.n))
    q_mj, v_mj = _mujoco_run(mujoco, path, q0, dt, steps, damping)
    assert np.abs(q_mj - q0).max() > 0.05  # it fell: the comparison is not of two resting arms
    np.testing.assert_allclose(plant.state.q, q_mj, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plant.state.v, v_mj, rtol=0, atol=1e-8)


def test_robot_toml_names_an_mjcf_file(tmp_path):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "arm.xml").write_text(DEGREES.read_text())
    toml = tmp_path / "arm.toml"
    toml.write_text('mjcf = "arms/arm.xml"\nhome = [0.1, 0.2, 0.0, 0.0]\n'
                    "[friction]\ncoulomb = [1.0, 1.0, 0.5, 0.0]\n")
    r = Robot.load(str(toml))
    assert r.name == "arm" and r.source["robot_file"] == str(toml.resolve())
    np.testing.assert_array_equal(r.home, [0.1, 0.2, 0.0, 0.0])
    # the file's table updates the MJCF friction: coulomb replaced, viscous (damping) kept
    np.testing.assert_array_equal(r.friction.coulomb, [1.0, 1.0, 0.5, 0.0])
    np.testing.assert_array_equal(r.friction.viscous, [0.3, 0.1, 2.0, 0.0])
    toml.write_text('mjcf = "arms/arm.xml"\nurdf = "x.urdf"\n')
    with pytest.raises(ConfigError, match="exactly one of 'urdf' or 'mjcf'"):
        Robot.load(str(toml))
    toml.write_text('mjcf = "arms/arm.xml"\nfloating_base = true\n')
    with pytest.raises(ConfigError, match="floating_base = True .*floating bases are out of scope"):
        Robot.load(str(toml))


def _write(tmp_path, body, equality=""):
    p = tmp_path / "x.xml"
    p.write_text(f'<mujoco><worldbody>{body}</worldbody>{equality}</mujoco>')
    return p


LINK = '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'


@pytest.mark.parametrize("body, equality, error, match", [
    (f'<body name="a"><joint name="ball" type="ball"/>{LINK}</body>', "", ConfigError,
     "joint ball = 'spherical' .*a spherical joint inside the chain"),
    (f'<body name="a"><joint name="j" type="hinge"/>{LINK}<body name="b"><freejoint name="ff"/>'
     f'{LINK}</body></body>', "", ConfigError, "joint ff = 'free' .*a free joint inside the chain"),
    (f'<body name="a"><joint name="j" type="hinge"/>{LINK}</body>',
     '<equality><weld body1="a"/></equality>', ConfigError, r"<equality><weld> = 'a'.*closes a kinematic loop"),
    ('<body name="a"><joint name="j" type="hinge"/><inertial pos="0 0 0" mass="-1" '
     'diaginertia="0.01 0.01 0.01"/></body>', "", ConfigError, "body a mass = '-1' "),
    ('<body name="a"><joint name="j" type="hinge"/><inertial pos="0 0 0" mass="1" '
     'diaginertia="0.01 0.01 0.05"/></body>', "", ConfigError, "link a .*triangle inequality"),
    ("<body", "", FormatError, "not valid XML"),
])
def test_bad_mjcf_files_name_what_is_wrong(tmp_path, body, equality, error, match):
    with pytest.raises(error, match=match):
        Robot.from_mjcf(_write(tmp_path, body, equality))


def test_missing_and_non_mjcf_files(tmp_path):
    with pytest.raises(FormatError, match="does not exist"):
        Robot.load(str(tmp_path / "none.xml"))
    (tmp_path / "r.xml").write_text("<robot/>")
    with pytest.raises(FormatError, match="root element is <robot>"):
        Robot.from_mjcf(tmp_path / "r.xml")


def test_visual_geometry_of_an_mjcf_arm():
    geom = Robot.from_mjcf(DEGREES).visual_model()
    assert geom.ngeoms == 3  # floor + two capsules
