"""Hostile arm files (URDF, MJCF, robot TOML) found by trying to "bring any arm": each was
accepted silently, read wrongly, hung or ran out of memory before. Known answers: MuJoCo's
own compiler (mass matrix and gravity torque at random configurations, joint ranges), and
the values written in the files."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import ConfigError, FormatError, Robot
from tdcac_arm.errors import ShapeError
from tdcac_arm.mjcf_frames import quat_mul, quat_rotate

mujoco = pytest.importorskip("mujoco")


# ------------------------------------------------------------------------------ builders
def urdf(joints: str, links: int = 2) -> str:
    """A URDF with links l0..l{links-1} of 1 kg below a massless base, and ``joints``."""
    body = "".join(f'<link name="l{i}"><inertial><origin xyz="0.1 0 0.1"/><mass value="1"/>'
                   '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
                   "</inertial></link>" for i in range(links))
    return f'<robot name="r"><link name="base"/>{body}{joints}</robot>'


def rev(name: str, parent: str, child: str, extra: str = "", lim: str = "-1 1") -> str:
    lo, hi = lim.split()
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="{lo}" upper="{hi}" '
            f'effort="10" velocity="1"/>{extra}</joint>')


CHAIN2 = rev("j0", "base", "l0") + rev("j1", "l0", "l1")


def arm3(rot0: str = "", rot1: str = "", j1: str = "", compiler: str = "", extra: str = "",
         around: tuple[str, str] = ("", "")) -> str:
    """A 3-joint MJCF arm (hinge, hinge, slide) with off-axis inertias, so M(q) and g(q)
    depend on every rotation in the file."""
    return (f'<mujoco model="t">{compiler}<worldbody><body name="l0" pos="0 0 0.1" {rot0}>'
            '<joint name="j0" axis="0 1 0" range="-90 90"/>'
            '<inertial pos="0.05 0.02 0.1" mass="1" diaginertia="0.02 0.01 0.015"/>'
            f'{around[0]}<body name="l1" pos="0.1 0 0.2" {rot1}>'
            f'<joint name="j1" axis="1 0 0" range="-45 45" {j1}/>'
            '<inertial pos="0 0.03 0.1" mass="0.7" fullinertia="0.01 0.012 0.008 0.001 0 0.0005"/>'
            '<body name="l2" pos="0 0 0.2"><joint name="j2" type="slide" axis="0 0 1" '
            'range="-0.1 0.1"/><geom type="box" size="0.02 0.03 0.05" density="2000"/>'
            f'</body></body>{around[1]}</body></worldbody>{extra}</mujoco>')


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def load(p: Path, **kw) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # mimic joints' warnings
        return Robot.load(str(p), **kw) if not kw else Robot.from_mjcf(p, **kw)


def mujoco_agrees(r: Robot, path: Path, samples: int = 4) -> tuple[float, float]:
    """Largest |M(q) - M_mujoco(q)| and |g(q) - qfrc_bias_mujoco(q)| at rest, random q."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    names = [m.joint(i).name for i in range(m.njnt)]
    idx = [names.index(n) for n in r.joint_names]
    dof, qa = [m.jnt_dofadr[i] for i in idx], [m.jnt_qposadr[i] for i in idx]
    data = r.model.createData()
    rng = np.random.default_rng(3)
    dm = dg = 0.0
    for _ in range(samples):
        q = rng.uniform(-0.5, 0.5, r.n)
        d.qpos[:] = m.qpos0
        d.qpos[qa] = q
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        dm = max(dm, float(np.abs(r.mass_matrix(q) - M[np.ix_(dof, dof)]).max()))
        g = pin.computeGeneralizedGravity(r.model, data, r.configuration(q))
        dg = max(dg, float(np.abs(g - d.qfrc_bias[dof]).max()))
    return dm, dg


# ------------------------------------------------------------------ MJCF kinematics/values
@pytest.mark.parametrize("kw", [
    dict(rot1='axisangle="1 1 0 30"'),                       # axis not of unit length
    dict(rot1='axisangle="1 1 0 0.5"', compiler='<compiler angle="radian"/>'),
    dict(rot1='euler="10 20 30"', compiler='<compiler eulerseq="XYZ"/>'),  # fixed axes
    dict(rot0='euler="10 20 30"', rot1='euler="5 -40 70"', compiler='<compiler eulerseq="zYx"/>'),
    dict(around=('<frame pos="0.05 0 0.1" euler="0 0 45">', "</frame>")),  # <frame>
    dict(around=('<frame quat="0.9 0.1 0.3 0.2"><frame pos="0 0.1 0" axisangle="1 0 0 20">',
                 "</frame></frame>")),
    dict(extra='<option gravity="0 1 -3"/>'),
    dict(extra='<option><flag gravity="disable"/></option>'),
    dict(compiler='<compiler inertiafromgeom="true"/>'),      # geoms replace the inertial
    dict(j1='ref="20"'),
])
def test_mjcf_mass_matrix_and_gravity_equal_mujocos(tmp_path, kw):
    p = write(tmp_path, "arm.xml", arm3(**kw))
    r = load(p)
    dm, dg = mujoco_agrees(r, p)
    assert dm < 1e-12 and dg < 1e-11


def test_mjcf_limits_follow_mujoco_ref_and_autolimits(tmp_path):
    # Pinocchio 4.1 shifted a range by the joint's ref (its coordinate is MuJoCo's qpos)
    r = load(write(tmp_path, "ref.xml", arm3(j1='ref="20"')))
    np.testing.assert_allclose([r.lower[1], r.upper[1]], np.radians([-45, 45]), rtol=1e-15)
    # the default home is MuJoCo's initial configuration qpos0 = ref (0 elsewhere)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "ref.xml"))
    np.testing.assert_allclose(r.home, m.qpos0, rtol=1e-15)
    assert r.home[1] == pytest.approx(np.radians(20), rel=1e-15)
    assert any("qpos0" in n for n in r.source["notes"])
    assert load(tmp_path / "ref.xml", home=[0.1, 0.0, 0.0]).home.tolist() == [0.1, 0.0, 0.0]
    # MuJoCo refuses a range without `limited` under autolimits="false"; so do we
    with pytest.raises(FormatError, match="autolimits"):
        load(write(tmp_path, "al.xml", arm3(compiler='<compiler autolimits="false"/>')))


@pytest.mark.parametrize("attr, value", [("frictionloss", "nan"), ("armature", "-0.01"),
                                         ("damping", "-1"), ("frictionloss", "-0.5")])
def test_mjcf_joint_values_must_be_finite_and_non_negative(tmp_path, attr, value):
    # NaN frictionloss was read as 0 N m, a negative armature kept (an indefinite M)
    p = write(tmp_path, "v.xml", arm3(j1=f'{attr}="{value}"'))
    with pytest.raises(ConfigError, match=f"joint j1 {attr}"):
        load(p)


def test_mjcf_spring_refused_unless_locked(tmp_path):
    p = write(tmp_path, "s.xml", arm3(j1='stiffness="10" springref="20"'))
    with pytest.raises(ConfigError, match="j1 stiffness"):
        load(p)
    assert load(p, locked_joints=["j1"]).joint_names == ["j0", "j2"]


def test_mjcf_tendons_refused_when_they_act_noted_when_not(tmp_path):
    fixed = '<fixed name="t" {}><joint joint="j0" coef="1"/><joint joint="j1" coef="-1"/></fixed>'
    for attrs in ('stiffness="5"', 'damping="1"', 'range="-1 1"', 'limited="true" range="0 1"'):
        p = write(tmp_path, "t.xml", arm3(extra=f"<tendon>{fixed.format(attrs)}</tendon>"))
        with pytest.raises(ConfigError, match="tendon t"):
            load(p)
    r = load(write(tmp_path, "t.xml", arm3(extra=f"<tendon>{fixed.format('')}</tendon>")))
    assert any("tendon t ignored" in n for n in r.source["notes"])


def test_mjcf_mass_rescaling_refused_and_includes_of_whole_files(tmp_path):
    with pytest.raises(ConfigError, match="boundmass"):
        load(write(tmp_path, "b.xml", arm3(compiler='<compiler boundmass="0.5"/>')))
    # an included file with a <mujoco> root holding the worldbody (MuJoCo's include rule)
    write(tmp_path, "part.xml", arm3())
    p = write(tmp_path, "main.xml", '<mujoco model="m"><include file="part.xml"/></mujoco>')
    r = load(p)
    assert r.joint_names == ["j0", "j1", "j2"]
    assert max(mujoco_agrees(r, p)) < 1e-11


def test_two_joints_in_one_body_a_free_joint_below_the_root_and_no_bodies(tmp_path):
    p = write(tmp_path, "c.xml", arm3(j1='/><joint name="jx" axis="0 0 1"'))
    with pytest.raises(ConfigError, match="one joint per body"):
        load(p)
    p = write(tmp_path, "f.xml", arm3(j1='/><freejoint name="fj"'))
    with pytest.raises(ConfigError, match="joint fj = 'free'.*inside the chain"):
        load(p)
    with pytest.raises(FormatError, match="no <body>"):  # was C++ stack text
        load(write(tmp_path, "e.xml", "<mujoco/>"))


def test_quaternion_helpers_match_rotation_matrices():
    q = np.array([0.9, 0.1, 0.3, 0.2])
    q /= np.linalg.norm(q)
    p = np.array([0.2, -0.4, 0.7])
    R = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
    np.testing.assert_allclose(quat_rotate(q, p), R @ p, atol=1e-15)
    np.testing.assert_allclose(quat_mul(q, q * [1, -1, -1, -1]), [1, 0, 0, 0], atol=1e-15)


# --------------------------------------------------------------------- URDF and the loader
@pytest.mark.parametrize("mimic", ['joint="nope" multiplier="1"', 'joint="j1" multiplier="1"'])
def test_mimic_of_a_missing_joint_or_of_itself_refused(tmp_path, mimic):
    p = write(tmp_path, "m.urdf", urdf(rev("j0", "base", "l0")
                                       + rev("j1", "l0", "l1", f"<mimic {mimic}/>")))
    with pytest.raises(ConfigError, match="j1 mimic joint"):
        load(p)


def test_locked_and_mimic_joint_home_must_lie_inside_their_limits(tmp_path):
    p = write(tmp_path, "m.urdf", urdf(rev("j0", "base", "l0")
                                       + rev("j1", "l0", "l1", '<mimic joint="j0"/>')))
    with pytest.raises(ConfigError, match="home on locked joint j1"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            Robot.from_urdf(p, home=[0.2, 5.0])
    q = write(tmp_path, "c.urdf", urdf(CHAIN2))
    with pytest.raises(ConfigError, match="home on locked joint j1"):
        Robot.from_urdf(q, home=[0.2, -1.5], locked_joints=["j1"])
    assert Robot.from_urdf(q, home=[0.2, -1.0], locked_joints=["j1"]).home.tolist() == [0.2]


def test_too_many_joints_refused_before_any_allocation(tmp_path):
    # 1000 joints used to be killed by the OOM killer (Pinocchio's Data: nv^3 tensors)
    joints = "".join(rev(f"j{i}", "base" if i == 0 else f"l{i - 1}", f"l{i}") for i in range(201))
    p = write(tmp_path, "big.urdf", urdf(joints, links=201))
    t = time.perf_counter()
    with pytest.raises(ConfigError, match="at most 200"):
        load(p)
    assert time.perf_counter() - t < 5.0


def test_huge_file_refused_and_large_token_parsed_in_linear_time(tmp_path):
    text = urdf(CHAIN2)
    p = write(tmp_path, "c.urdf", text.replace('<robot name="r">',
                                               '<robot name="r"><!--' + "x" * 20_000_000 + "-->"))
    t = time.perf_counter()
    assert load(p).n == 2  # was 6 s (quadratic in expat's 64 KB feeding), 200 MB: minutes
    assert time.perf_counter() - t < 3.0
    big = tmp_path / "big.urdf"
    with open(big, "w") as f:
        f.write("<robot>")
        f.seek(65 * 2**20)
        f.write("</robot>")
    with pytest.raises(FormatError, match="at most 64 MB"):
        load(big)


def test_unreadable_paths_say_why(tmp_path):
    (tmp_path / "a.urdf").symlink_to(tmp_path / "b.urdf")
    (tmp_path / "b.urdf").symlink_to(tmp_path / "a.urdf")
    with pytest.raises(FormatError, match="symbolic link that does not resolve"):
        Robot.load(str(tmp_path / "a.urdf"))
    with pytest.raises(FormatError, match="not a regular file"):
        Robot.from_urdf("/dev/null")
    with pytest.raises(ConfigError, match="a robot name or path"):
        Robot.load(None)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="only fixed ones"):
        load(write(tmp_path, "f.urdf", '<robot name="r"><link name="a"/></robot>'))


def test_continuous_home_bounded_and_configuration_checks_its_length(tmp_path):
    cont = ('<joint name="j0" type="continuous"><parent link="base"/><child link="l0"/>'
            '<axis xyz="0 1 0"/></joint>')
    p = write(tmp_path, "c.urdf", urdf(cont, links=1))
    with pytest.raises(ConfigError, match="continuous joint's angle"):
        Robot.from_urdf(p, home=[1e300])
    r = Robot.from_urdf(p, home=[1e6])
    np.testing.assert_allclose(r.configuration(np.array([1e6])), [np.cos(1e6), np.sin(1e6)])
    with pytest.raises(ShapeError, match="q shape"):
        Robot.from_urdf(write(tmp_path, "d.urdf", urdf(CHAIN2))).configuration(np.zeros(5))


def test_rewritten_mjcf_still_finds_meshes_relative_to_the_original_file(tmp_path):
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "tet.obj").write_text(
        "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    p = write(tmp_path, "m.xml", '<mujoco><compiler meshdir="assets"/><asset><mesh name="t" '
              'file="tet.obj"/></asset><worldbody><body name="l0"><joint name="j0" axis="0 1 0" '
              'range="-30 30"/><inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>'
              '<geom type="mesh" mesh="t" contype="0" conaffinity="0"/></body></worldbody>'
              "</mujoco>")
    geom = load(p).visual_model()
    assert [Path(o.meshPath) for o in geom.geometryObjects] == [tmp_path / "assets" / "tet.obj"]


def test_frames_with_childclass_and_every_orientation_form_equal_mujocos(tmp_path):
    body = ('<frame pos="0.1 0.2 0" zaxis="1 1 1" childclass="c"><body name="l0" pos="0 0 0.1" '
            'xyaxes="0 1 0 -1 0 1"><joint name="j0"/><inertial pos="0.05 0.02 0.1" mass="1" '
            'diaginertia="0.02 0.01 0.015"/><frame euler="30 0 10"><body name="l1" '
            'pos="0.1 0 0.2" zaxis="0 -1 1"><joint name="j1" axis="1 0 0"/><geom type="capsule" '
            'fromto="0 0 0 0.2 0.1 0" size="0.02"/></body><geom type="box" pos="0.1 0 0" '
            'size="0.05 0.02 0.01" euler="10 10 10"/></frame></body></frame>')
    p = write(tmp_path, "f.xml", '<mujoco><default><default class="c"><joint axis="0 1 0" '
              'range="-60 60" armature="0.05"/></default></default>'
              f"<worldbody>{body}</worldbody></mujoco>")
    r = load(p)
    assert max(mujoco_agrees(r, p)) < 1e-12
    np.testing.assert_allclose(r.upper, np.radians([60, 60]), rtol=1e-15)  # class via frame
    np.testing.assert_array_equal(r.armature, [0.05, 0.05])


@pytest.mark.parametrize("text, match", [
    ('<body name="l0" euler="1 2">', "expected 3 finite numbers"),
    ('<body name="l0" euler="1 2 3" quat="1 0 0 0">', "more than one orientation"),
    ('<body name="l0" quat="0 0 0 0">', "a zero vector"),
])
def test_bad_orientations_name_the_element(tmp_path, text, match):
    p = write(tmp_path, "o.xml", f'<mujoco><worldbody>{text}<joint name="j0" axis="0 1 0"/>'
              '<inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/></body></worldbody>'
              "</mujoco>")
    with pytest.raises(FormatError, match=match):
        load(p)


def test_many_fixed_links_checked_in_linear_time_and_still_named(tmp_path):
    def fixed(i: int, izz: float = 1e-5) -> str:
        return (f'<link name="f{i}"><inertial><mass value="0.01"/><inertia ixx="1e-5" iyy="1e-5" '
                f'izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="fj{i}" '
                f'type="fixed"><parent link="{"l0" if i == 1 else f"f{i - 1}"}"/>'
                f'<child link="f{i}"/><origin xyz="0 0 0.001"/></joint>')
    chain = rev("j0", "base", "l0") + "".join(fixed(i) for i in range(1, 3000))
    t = time.perf_counter()
    r = load(write(tmp_path, "f.urdf", urdf(chain, links=1)))  # was 3.1 s: per-joint searches
    assert time.perf_counter() - t < 2.0
    assert r.model.inertias[1].mass == pytest.approx(1 + 2999 * 0.01, rel=1e-12)
    bad = rev("j0", "base", "l0") + "".join(fixed(i) for i in range(1, 50)) + fixed(50, izz=1.0)
    with pytest.raises(ConfigError, match="link f50 .*triangle"):
        load(write(tmp_path, "g.urdf", urdf(bad, links=1)))
