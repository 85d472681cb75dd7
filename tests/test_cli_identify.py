"""`tdcac-arm identify`: the JSON object on stdout (exactly its keys), the output folder
(identify.json, friction.toml, the two figures), column mapping, validation files and
one-line user errors with exit status 2."""

import json
import tomllib

import numpy as np
import pytest

from tdcac_arm.cli import main
from tdcac_arm.outdir import MANIFEST

TRUE = dict(coulomb=2.0, coulomb_negative=1.5, static=3.0, stribeck_velocity=0.02,
            stribeck_exponent=2.0, viscous=5.0)


def _log(path, header=("time_s", "q_rad", "dq_rad_s", "tau_friction_Nm"), seed=0, steps=4000):
    """A chirp of the 1-DOF slider on the exact-stick plant, written as CSV."""
    from tdcac_arm import Robot
    from tdcac_arm.plant import Plant

    robot = Robot.load("linear_motor", actuator={"type": "torque"}, friction=TRUE)
    plant = Plant(robot, 1e-3)
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(steps):
        t = k * 1e-3
        s = plant.step(np.array([5.0 * np.sin(2 * np.pi * (1.0 * t + 0.3 * t ** 2))]))
        rows.append((t, s.q[0], s.v[0], plant.friction_torque[0] + rng.normal(0, 0.02)))
    path.write_text(",".join(header) + "\n" + "\n".join(
        ",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    return path


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("identify")
    return _log(d / "fit.csv"), _log(d / "val.csv", seed=1)


def test_json_is_exactly_the_object(capsys, logs):
    fit, val = logs
    assert main(["identify", str(fit), "--model", "stribeck", "--validate", str(val),
                 "--json"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out)
    assert list(d) == ["model", "params", "stderr", "fit", "validation", "toml"]
    assert d["model"] == "stribeck" and set(d["params"]) == set(d["stderr"])
    assert d["params"]["static"] == pytest.approx(3.0, rel=0.05)
    assert d["fit"] == [{"file": "fit.csv", "samples": 4000, "rms_Nm": d["fit"][0]["rms_Nm"]}]
    # the same process with other noise: the validation RMS (every row, stick rows
    # included, where a static model says nothing) is close to the fit's
    assert d["validation"][0]["file"] == "val.csv"
    assert d["validation"][0]["rms_Nm"] == pytest.approx(d["fit"][0]["rms_Nm"], rel=0.2)
    block = tomllib.loads(d["toml"])["friction"]
    assert block["static"] == d["params"]["static"] and "offset" not in block
    assert "offset =" in d["toml"]  # as a comment


def test_out_folder_and_column_mapping(capsys, tmp_path, logs):
    renamed = _log(tmp_path / "renamed.csv", header=("t", "pos", "qd", "tau_measured"))
    out = tmp_path / "out"
    assert main(["identify", str(renamed), "--model", "coulomb_viscous", "--columns",
                 "time=t,position=pos,velocity=qd,torque=tau_measured", "--out", str(out),
                 "--formats", "png,svg"]) == 0
    text = capsys.readouterr().out
    assert "coulomb_negative" in text and "[friction]" in text and "outputs in" in text
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([MANIFEST, "identify.json", "friction.toml", "friction_velocity.png",
                            "friction_velocity.svg", "friction_time.png", "friction_time.svg"])
    detail = json.loads((out / "identify.json").read_text())
    assert detail["files"][0]["stick_samples"] == detail["excluded_stick_samples"] > 0
    block = tomllib.loads((out / "friction.toml").read_text())["friction"]
    assert set(block) == {"coulomb", "coulomb_negative", "viscous", "source"}
    assert block["coulomb"] == detail["params"]["coulomb"]  # written with full precision


@pytest.mark.parametrize("extra, needle", [
    (["--model", "stribek"], "unknown friction model 'stribek'; did you mean 'stribeck'?"),
    (["--model", "lugre", "--columns", "speed=v"], "unknown column role 'speed'"),
    (["--model", "lugre", "--columns", "torque=nope"], "unknown torque column 'nope'"),
    (["--model", "lugre", "--robot", "ur5"], "--joint = None is invalid"),
    (["--model", "lugre", "--fourier", "99"], "at most 20 position terms"),
    (["--model", "lugre", "--stick-velocity", "-1"], "stick_velocity"),
])
def test_user_errors_are_one_line(capsys, logs, extra, needle):
    assert main(["identify", str(logs[0]), *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_undetermined_parameter_is_one_line(capsys, tmp_path):
    path = tmp_path / "one_way.csv"
    t = np.arange(500) * 1e-3
    path.write_text("time_s,q_rad,dq_rad_s,tau_friction_Nm\n" + "\n".join(
        f"{a!r},{0.1 * a!r},0.1,2.0" for a in t.tolist()) + "\n")
    assert main(["identify", str(path), "--model", "coulomb_viscous"]) == 2
    err = capsys.readouterr().err
    assert "cannot identify coulomb_negative: only 0 sliding samples with v <" in err
    assert err.count("\n") == 1
    assert main(["identify", str(tmp_path / "missing.csv"), "--model", "lugre"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_model_based_mode_recovers_the_plants_friction(capsys, tmp_path):
    """--robot: an arm log (q, dq, ddq, joint torque) of the 1-DOF slider on the exact-stick
    plant; torque - RNEA is the friction, whose Coulomb-viscous law comes back within 3 %.
    The robot's own friction (Coulomb 2.6893 N, symmetric) is the truth; its drive is
    replaced by a torque drive so the logged torque is the joint torque."""
    from tdcac_arm import Robot
    from tdcac_arm.plant import Plant

    robot = Robot.load("linear_motor", actuator={"type": "torque"},
                       friction={"coulomb": 2.6893, "viscous": 4.0})
    plant = Plant(robot, 1e-3)
    rows = []
    for k in range(4000):
        tau = 6.0 * np.sin(2 * np.pi * (1.0 * k * 1e-3 + 0.3 * (k * 1e-3) ** 2))
        q0, v0 = plant.state.q[0], plant.state.v[0]
        s = plant.step(np.array([tau]))
        rows.append((k * 1e-3, q0, v0, (s.v[0] - v0) / 1e-3, tau))
    path = tmp_path / "slider_log.csv"
    path.write_text("time,q_slider,dq_slider,ddq_slider,tau_slider\n" + "\n".join(
        ",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    # the bundled file's robot is a DC-motor drive; the log is of joint torque, so the
    # friction is torque - RNEA whatever the drive
    assert main(["identify", str(path), "--robot", "linear_motor", "--model",
                 "coulomb_viscous", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["params"]["coulomb"] == pytest.approx(2.6893, rel=0.03)
    assert d["params"]["coulomb_negative"] == pytest.approx(2.6893, rel=0.03)
    assert d["params"]["viscous"] == pytest.approx(4.0, rel=0.03)
    assert "slider_log.csv:slider" == d["fit"][0]["file"]
