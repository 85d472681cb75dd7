"""Hostile inputs to friction identification (one regression test per finding of the
hostile-input review): malformed logs are refused with a typed one-line error, legal
variants (separators, comments) give the same data bit for bit, and `auto` does not pick
a determined model that fits worse than a simpler one."""

import dataclasses

import numpy as np
import pytest

from tdcac_arm.cli import main
from tdcac_arm.errors import ConfigError, FormatError, UnknownNameError
from tdcac_arm.identify import IdentificationError, identify
from tdcac_arm.identify_data import arm_friction, read_arm_log, read_friction_log

HEADER = ("time_s", "q_rad", "dq_rad_s", "tau_friction_Nm")


def _rows(n=1000, seed=0):
    """Coulomb-viscous friction (2 / 1.5 N m, 5 N m s/rad) along a sine, 0.02 N m noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2e-3
    q = 0.5 * np.sin(2 * np.pi * t)
    v = np.gradient(q, t)
    tau = np.where(v > 0, 2.0, np.where(v < 0, -1.5, 0.0)) + 5.0 * v + rng.normal(0, 0.02, n)
    return np.column_stack([t, q, v, tau])


def _write(path, rows, header=HEADER, sep=",", pre=""):
    path.write_text(pre + sep.join(header) + "\n" + "\n".join(
        sep.join(repr(float(x)) for x in r) for r in rows) + "\n")
    return path


def _same(a, b):
    for f in ("t", "q", "v", "tau"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_huge_values_are_refused_not_an_overflow(tmp_path):
    rows = _rows()
    rows[100, 3] = 1e308  # used to reach scipy and raise OverflowError
    with pytest.raises(FormatError, match=r"row 102, column .tau_friction_Nm.: 1e\+308 exceeds"):
        read_friction_log(_write(tmp_path / "h.csv", rows))


def test_a_file_without_line_breaks_is_a_format_error(tmp_path):
    p = tmp_path / "sparse.csv"
    p.write_bytes(b"time_s,q_rad,dq_rad_s,tau\n" + b"\0" * 300_000)  # used to be a csv.Error
    with pytest.raises(FormatError, match="cannot read it as CSV"):
        read_friction_log(p)


@pytest.mark.parametrize("sep", [";", "\t"])
def test_semicolon_and_tab_separators_read_as_comma(tmp_path, sep):
    rows = _rows(50)
    _same(read_friction_log(_write(tmp_path / "c.csv", rows)),
          read_friction_log(_write(tmp_path / "s.csv", rows, sep=sep)))


def test_comment_lines_before_the_header(tmp_path):
    rows = _rows(50)
    _same(read_friction_log(_write(tmp_path / "c.csv", rows)),
          read_friction_log(_write(tmp_path / "k.csv", rows, pre="# logged 2026\n#\n")))


def test_numeric_first_line_says_the_header_is_missing(tmp_path):
    p = tmp_path / "n.csv"
    p.write_text("\n".join(",".join(repr(float(x)) for x in r) for r in _rows(20)) + "\n")
    with pytest.raises(FormatError, match="not a header"):
        read_friction_log(p)


def test_a_column_name_twice_is_refused(tmp_path):
    with pytest.raises(FormatError, match=r"twice.*'tau'"):
        read_friction_log(_write(tmp_path / "d.csv", _rows(20)[:, [0, 1, 3, 3]],
                                 header=("t", "q", "tau", "tau")))


def test_one_column_for_two_roles_is_refused(tmp_path):
    p = _write(tmp_path / "c.csv", _rows(20))
    with pytest.raises(ConfigError, match="two roles"):  # both named
        read_friction_log(p, "time=time_s,position=time_s,torque=tau_friction_Nm")
    with pytest.raises(ConfigError, match="the torque column"):  # named vs recognised
        read_friction_log(p, "torque=q_rad")


def test_time_error_shows_plain_numbers(tmp_path):
    rows = _rows(20)
    rows[5, 0] = rows[4, 0]
    with pytest.raises(FormatError) as e:
        read_friction_log(_write(tmp_path / "t.csv", rows))
    assert "np.float64" not in str(e.value) and "row 7: 0.008 after 0.008" in str(e.value)


def _ur5_log(tmp_path, keep=("q_", "dq_", "ddq_", "tau_")):
    """A UR5 log whose torque is RNEA (velocity, acceleration = numpy.gradient, as the
    reader differentiates) plus a known friction on every joint."""
    import pinocchio as pin

    from tdcac_arm.robot import Robot

    robot = Robot.load("ur5")
    t = np.arange(200) * 2e-3
    q = np.asarray(robot.home)[None, :] + 0.3 * np.sin(2 * np.pi * t[:, None] + np.arange(6))
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    fr = 3.0 * np.sign(dq) + 7.0 * dq
    data = robot.model.createData()
    cfg = robot.configuration(q)
    tau = np.array([pin.rnea(robot.model, data, cfg[k], dq[k], ddq[k]) for k in range(len(t))])
    blocks = {"q_": q, "dq_": dq, "ddq_": ddq, "tau_": tau + fr}
    cols = [t] + [blocks[p][:, i] for p in keep for i in range(6)]
    header = ["time_s"] + [p + j for p in keep for j in robot.joint_names]
    return robot, fr, _write(tmp_path / "arm.csv", np.column_stack(cols), header=header)


def test_arm_log_without_velocity_or_acceleration_columns_is_differentiated(tmp_path):
    # dq_/ddq_ are optional (documented); they used to be required
    robot, fr, p = _ur5_log(tmp_path, keep=("q_", "tau_"))
    d = arm_friction(read_arm_log(p, robot), robot, "elbow_joint")
    assert d.velocity_source == "differentiated"
    np.testing.assert_allclose(d.tau, fr[:, 2], atol=1e-8)


def test_arm_log_with_velocity_for_some_joints_only_is_refused(tmp_path):
    robot, _, p = _ur5_log(tmp_path, keep=("q_", "tau_"))
    text = p.read_text().splitlines()
    text = [text[0] + ",dq_elbow_joint"] + [r + ",0.0" for r in text[1:]]
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(UnknownNameError, match="dq_shoulder_pan_joint"):
        read_arm_log(p, robot)


def test_models_without_support_in_the_data_are_refused(tmp_path):
    # Coulomb-viscous data: LuGre came back with sigma0 = 5e5 +- 4e7 and 6x the RMS of
    # coulomb_viscous, Stribeck with exponent 9 +- 18; auto used to take LuGre
    d = read_friction_log(_write(tmp_path / "cv.csv", _rows()))
    with pytest.raises(IdentificationError, match="cannot identify sigma0: standard error"):
        identify(d, "lugre")
    with pytest.raises(IdentificationError, match="cannot identify stribeck_exponent"):
        identify(d, "stribeck")
    r = identify(d, "auto")
    assert r.model == "coulomb_viscous"
    assert r.params["coulomb"] == pytest.approx(2.0, rel=0.01)
    assert r.params["coulomb_negative"] == pytest.approx(1.5, rel=0.01)
    assert [n.split(":")[0] for n in r.notes] == ["lugre", "stribeck"]


def test_a_fitted_file_as_validation_is_refused(tmp_path, capsys):
    p = str(_write(tmp_path / "cv.csv", _rows(300)))
    d = read_friction_log(p)
    with pytest.raises(ConfigError, match="not fitted"):
        identify(d, "coulomb_viscous", validate=[d])
    for argv in ([p, "--validate", p], [p, str(tmp_path / "." / "cv.csv")]):
        assert main(["identify", *argv, "--model", "coulomb_viscous"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "each log once" in err


def test_offset_of_coulomb_viscous_is_not_shown_with_a_zero_error(tmp_path, capsys):
    p = str(_write(tmp_path / "cv.csv", _rows(300)))
    assert main(["identify", p, "--model", "coulomb_viscous"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("offset"))
    assert "+-" not in line and "not fitted" in line


def test_fit_on_scaled_copy_is_consistent(tmp_path):
    # the magnitude limit leaves ordinary scales alone: torque x 1e6 -> levels x 1e6
    d = read_friction_log(_write(tmp_path / "cv.csv", _rows(500)))
    big = dataclasses.replace(d, tau=d.tau * 1e6)
    a, b = identify(d, "coulomb_viscous"), identify(big, "coulomb_viscous")
    assert b.params["coulomb"] == pytest.approx(1e6 * a.params["coulomb"], rel=1e-6)


def test_two_recognised_columns_for_one_role_are_not_guessed(tmp_path):
    rows = _rows(20)
    p = _write(tmp_path / "a.csv", np.column_stack([rows, rows[:, 3] + 1.0]),
               header=(*HEADER, "tau"))  # used to take tau_friction_Nm silently
    with pytest.raises(ConfigError, match=r"columns.torque = \['tau_friction_Nm', 'tau'\]"):
        read_friction_log(p)
    np.testing.assert_array_equal(read_friction_log(p, "torque=tau").tau, rows[:, 3] + 1.0)


def test_arm_log_prefix_shared_by_two_roles_is_refused(tmp_path):
    # torque=q_ read the positions as torques and fitted nonsense without a word
    robot, _, p = _ur5_log(tmp_path)
    with pytest.raises(ConfigError, match="q_.*other than the torque prefix"):
        read_arm_log(p, robot, "torque=q_")


@pytest.mark.parametrize("name", ['q"uo\\te.csv', "new\nline.csv", "d\x7fel.csv"])
def test_toml_block_stays_valid_for_any_file_name_and_joint_label(tmp_path, name):
    # a quote or backslash broke the source string, a newline in the file name or the
    # joint label ended a comment and injected a key (`--joint $'j\nstatic = 99'`)
    import tomllib

    from tdcac_arm.identify_toml import friction_toml

    d = read_friction_log(_write(tmp_path / name, _rows(300)))
    r = identify(d, "coulomb_viscous", joint="j\nstatic = 99\r")
    block = tomllib.loads(friction_toml(r))["friction"]
    assert sorted(block) == ["coulomb", "coulomb_negative", "source", "viscous"]
    assert block["source"].endswith(name)
