"""The command line: listings, version, errors as one line with exit 2 (did-you-mean for a
near-miss name), strict JSON from every subcommand, tables with units, the controller a
sweep runs."""

import json

import pytest

from tdcac_arm.outdir import MANIFEST

from tdcac_arm.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert "tdcac-arm 0.1.0" in capsys.readouterr().out


def test_list_robots(capsys):
    assert main(["list", "robots", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert "linear_motor" in d["bundled"] and "ur5" in d["bundled"]
    assert "ur5" not in d["example_robot_data"] and "kinova" in d["example_robot_data"]
    assert "talos" not in d["example_robot_data"]  # a humanoid: out of scope, not listed


@pytest.mark.parametrize("argv, needle", [
    (["compare", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
    (["tune", "no_such_robot"], "unknown robot 'no_such_robot'"),
    (["view", "/nonexistent/result.npz"], "does not exist"),
    (["sweep", "paper_linear_motor", "--param", "bogus.key=1,2"], "unknown top-level key"),
    (["compare", "paper_linear_motor", "--controllers", "tdc,nope"], "unknown controller"),
])
def test_user_errors_are_one_line_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_compare_json_shape(capsys):
    assert main(["compare", "paper_linear_motor", "--controllers", "tdc,tdcac", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["scenario"] == "paper_linear_motor" and d["joints"] == ["slider"]
    for name in ("tdc", "tdcac"):
        c = d["controllers"][name]
        assert len(c["max_abs_error"]) == 1 and len(c["rms_error"]) == 1 and c["diverged"] is False
    assert d["controllers"]["tdcac"]["max_abs_error"][0] * 5 < d["controllers"]["tdc"]["max_abs_error"][0]


# ------------------------------------------------------- checked before the long work
SHORT = ('name = "cli_short"\nrobot = "linear_motor"\ntrajectory = "paper_decaying_sine"\n'
         'duration = 0.05\n[controllers.tdc]\nmbar = 0.3\n[controllers.tdcac]\nmbar = 0.3\n'
         'gamma = 1333.0\n')


def strict(text):
    def refuse(c):
        raise ValueError(f"{c} in JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def spec(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(SHORT)
    return p


def one_line_error(capsys, argv, needle):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's errors
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("tdcac-arm: error:")


@pytest.mark.parametrize("extra, needle", [
    (["--controllers", "tdcac,nope"], "unknown controller"),
    (["--controllers", "tdc,tdc"], "given twice"),
    (["--controllers", ""], "none empty"),
    (["--live", "--json"], "--live"),
])
def test_run_refuses_before_simulating_and_leaves_nothing(capsys, spec, extra, needle):
    one_line_error(capsys, ["run", str(spec), "--out", str(spec.parent / "o"), *extra], needle)
    assert sorted(p.name for p in spec.parent.iterdir()) == ["short.toml"]


@pytest.mark.parametrize("executor", ["serial", "process", "batch", "dask"])
@pytest.mark.parametrize("values", ["100,abc", "1,nan", "100,-1"])
def test_a_bad_sweep_value_is_exit_2_with_every_executor(capsys, executor, values):
    one_line_error(capsys, ["sweep", "paper_linear_motor", "--controller", "tdc", "--param",
                            f"controllers.tdc.kp={values}", "--executor", executor,
                            *(["--scheduler", "tcp://127.0.0.1:9"] if executor == "dask" else [])],
                   "controllers.tdc")


@pytest.mark.parametrize("argv, needle", [
    (["--param", "controllers.tdc.kp=1,2", "--param", "controllers.tdc.kp=3"], "given twice"),
    (["--param", "controllers.tdc.kp=1,2", "--param", " controllers.tdc.kp =3"], "given twice"),
    (["--param", "controllers.tdcac.gamma=1"], "would change nothing"),
    (["--param", "controllers.tdc.nokey=1"], "nokey"),
    (["--param", "controllers.tdc.kp=1", "--workers", "100000"], "--workers"),
    (["--param", "controllers.tdc.kp=1", "--workers", "1e5"], "invalid int value"),
    ([], "at least one --param"),
])
def test_sweep_option_errors_are_one_line(capsys, argv, needle):
    one_line_error(capsys, ["sweep", "paper_linear_motor", "--controller", "tdc", *argv], needle)


@pytest.mark.parametrize("argv, needle", [
    (["--samples", "1e10"], "invalid int value"), (["--samples", "100000000"], "--samples"),
    (["--samples", "0"], "--samples"), (["--period", "5e-324"], "--period"),
    (["--period", "nan"], "--period"), (["--gamma", "inf"], "--gamma"),
    (["--gamma", "-1"], "--gamma"), (["--seed", "-1"], "--seed"),
])
def test_tune_refuses_absurd_values_up_front(capsys, argv, needle):
    one_line_error(capsys, ["tune", "linear_motor", *argv], needle)


def test_argparse_errors_are_one_line_exit_2(capsys):
    for argv in (["run"], ["nope"], ["list", "things"], ["run", "x", "--bogus"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("tdcac-arm: error:") and "usage" not in err


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a zip"],
                         ids=["empty", "truncated", "foreign"])
def test_view_of_a_broken_file_is_one_line(capsys, tmp_path, content):
    p = tmp_path / "r.npz"
    p.write_bytes(content)
    one_line_error(capsys, ["view", str(p)], "is not a tdcac_arm result")


def test_an_unreachable_dask_scheduler_is_one_line_in_bounded_time(capsys):
    import socket
    import time

    pytest.importorskip("dask.distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    one_line_error(capsys, ["sweep", "paper_linear_motor", "--param", "duration=0.05",
                            "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}",
                            "--scheduler-timeout", "1", "--quiet"], "no dask scheduler reachable")
    assert time.monotonic() - t0 < 15


def test_sigterm_is_handled_like_ctrl_c(capsys, monkeypatch):
    import os
    import signal

    import tdcac_arm.cli as cli

    def killed(args):
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM not raised")

    monkeypatch.setattr(cli, "cmd_list", killed)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["list", "robots"]) == 143
    assert capsys.readouterr().err == "tdcac-arm: terminated (SIGTERM)\n"
    assert signal.getsignal(signal.SIGTERM) is before  # restored for an in-process caller


# ----------------------------------------------------------- strict machine output
def test_compare_json_of_a_diverging_run_is_strict_with_time_joint_reason(capsys, tmp_path):
    argv = ["compare", "paper_linear_motor", "--controllers", "tdc", "--json", "--out",
            str(tmp_path / "c")]
    import tdcac_arm.scenario as scenario

    real = scenario.load_scenario

    def diverging(name, overrides=None):
        return real(name, {"duration": 0.5, "error_bound": 1e-4,
                           "robot": {"name": "linear_motor", "friction": {"coulomb": 20.0}}})

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(scenario, "load_scenario", diverging)
        assert main(argv) == 0
    d = strict(capsys.readouterr().out)
    row = d["controllers"]["tdc"]
    assert row["diverged"] is True and row["divergence_detail"]["joint"] == "slider"
    assert row["divergence_detail"]["t"] > 0 and "bound" in row["divergence_detail"]["reason"]
    assert strict((tmp_path / "c" / "compare.json").read_text()) == d


@pytest.fixture
def diverge_at_t0(monkeypatch):
    """Scenario.run of tdc gives a run whose first command is NaN: no sample at all."""
    from test_runner import NaNAtStart

    from tdcac_arm.scenario import Scenario
    from tdcac_arm.simulation import simulate

    real = Scenario.run

    def run(self, name=None, **kw):
        if name != "tdc":
            return real(self, name, **kw)
        r = simulate(self.robot, NaNAtStart(1, 1), self.trajectory, self.duration,
                     options=self.options, on_divergence="return")
        r.metadata.update(scenario=self.name, controller_key=name)
        return r

    monkeypatch.setattr(Scenario, "run", run)


def test_a_divergence_at_t0_is_reported_everywhere_as_strict_json(capsys, spec, diverge_at_t0):
    out = spec.parent / "o"
    assert main(["run", str(spec), "--out", str(out), "--no-animation", "--json"]) == 0
    d = strict(capsys.readouterr().out)
    tdc = d["controllers"]["tdc"]
    assert tdc["max_abs_error"] == [None] and "before its first sample" in tdc["null_reason"]
    assert tdc["divergence_detail"] == {"t": 0.0, "joint": "slider",
                                        "reason": "non-finite command or state"}
    assert strict((out / "metrics.json").read_text())["controllers"] == d["controllers"]
    assert main(["run", str(spec), "--out", str(out), "--no-animation"]) == 0
    text = capsys.readouterr().out
    assert "DIVERGED: diverged at t = 0 s on joint 'slider': non-finite command" in text
    assert main(["compare", str(spec), "--json"]) == 0
    assert strict(capsys.readouterr().out)["controllers"]["tdc"]["divergence_detail"]["t"] == 0.0
    one_line_error(capsys, ["view", str(out / "result_tdc.npz")], "holds no sample")
    assert main(["view", str(out), "--no-animation", "--json"]) == 0  # the folder: tdcac only
    view = strict(capsys.readouterr().out)
    assert view["controllers"] == ["tdcac"] and view["skipped"] == ["tdc"]


def test_sweep_json_and_sweep_json_file_are_strict(capsys, tmp_path):
    argv = ["sweep", "paper_linear_motor", "--controller", "tdc", "--param",
            "controllers.tdc.mbar=0.3,7.0", "--param", "duration=0.5", "--param",
            "robot.actuator.voltage_limit=inf", "--param", "error_bound=0.05",  # held by a stop
            "--executor", "serial", "--out", str(tmp_path),
            "--json", "--quiet"]
    assert main(argv) == 0
    d = strict(capsys.readouterr().out)
    assert strict((tmp_path / "sweep.json").read_text()) == d
    assert d["runs"][0]["params"]["robot.actuator.voltage_limit"] is None  # inf: null + reason
    assert d["null_reasons"]["runs[0].params.robot.actuator.voltage_limit"].endswith("(Infinity)")
    bad = d["runs"][1]
    assert bad["diverged"] is True and bad["divergence_detail"]["t"] > 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST) == ["sweep.json", "sweep.png"]


# ------------------------------------------------------------ finding things (issue 13)
@pytest.mark.parametrize("argv, suggestion", [
    (["compare", "ur5_reversal"], "did you mean 'ur5_reversals'"),
    (["tune", "ur55"], "did you mean 'ur5'"),
    (["compare", "paper_linear_motor", "--controllers", "tdcacc"], "did you mean 'tdcac'"),
    (["sweep", "ur5_reversals", "--param", "controllers.tdacc.gamma=1"], "did you mean 'tdcac'"),
])
def test_a_near_miss_name_gets_a_suggestion_not_a_dump(capsys, argv, suggestion):
    one_line_error(capsys, argv, suggestion)


def test_an_unknown_robot_is_not_a_72_name_dump(capsys):
    one_line_error(capsys, ["tune", "no_such_robot"], "unknown robot 'no_such_robot'")
    assert main(["tune", "no_such_robo"]) == 2
    err = capsys.readouterr().err
    assert "tdcac-arm list robots" in err and "alex_nub_hands" not in err and len(err) < 200


def test_tune_names_the_scenario_key_when_the_target_is_unreachable(capsys):
    one_line_error(capsys, ["tune", "panda"], "tuning_target")
    assert main(["tune", "panda", "--target", "0.95", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "panda_joint7" in out and "kg*m^2" in out and "rad/s" in out


# ----------------------------------------------------- machine output of every subcommand
def test_list_json_and_text(capsys):
    for what in ("robots", "scenarios", "controllers", "trajectories"):
        assert main(["list", what, "--json"]) == 0
        assert all(isinstance(v, list) for v in strict(capsys.readouterr().out).values())
    assert main(["list", "scenarios"]) == 0
    assert "ur5_reversals" in capsys.readouterr().out


def test_tune_json_holds_values_and_units(capsys):
    assert main(["tune", "linear_motor", "--json", "--samples", "10"]) == 0
    d = strict(capsys.readouterr().out)
    assert d["joints"] == ["slider"] and d["joint_types"] == ["prismatic"]
    assert d["mbar_units"] == ["V*s^2/m"] and d["gamma_unit"] == "rad/s" and d["period_unit"] == "s"
    assert d["hsia"]["norm"] <= 0.9 and len(d["mbar"]) == len(d["eq20_bound"]) == 1


def test_paper_json_is_strict_and_holds_the_headline(capsys, monkeypatch, tmp_path):
    """The reproduction itself is test_paper's; here only what cmd_paper prints."""
    import types

    import tdcac_arm.paper as paper

    fake = types.SimpleNamespace(tdc_max_error_mm=0.6, tdcac_max_error_mm=0.01,
                                 coulomb_friction_N=float("nan"), gamma_rad_s=1333.0,
                                 figures=("fig4.png",))
    monkeypatch.setattr(paper, "run_paper", lambda out, **kw: fake)
    assert main(["paper", "--out", str(tmp_path), "--json"]) == 0
    d = strict(capsys.readouterr().out)
    assert d["tdc_max_error_mm"] == 0.6 and d["coulomb_friction_N"] is None  # NaN: null
    assert d["files"] == ["report.md", "paper.json", "fig4.png"] and d["out"] == str(tmp_path)


def test_compare_prints_a_table_with_units_also_when_quiet(capsys, spec):
    assert main(["compare", str(spec), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "max |e| per joint" in out and "RMS e per joint" in out and "{" not in out
    assert next(line for line in out.splitlines() if "slider" in line).split()[1] == "mm"


# ------------------------------------------------------------- the controller swept
def test_the_readme_sweep_sweeps_the_controller_it_names(capsys):
    """The README's own sweep command, as printed there: tdcac is run, so rows differ."""
    from pathlib import Path

    readme = (Path(__file__).parent.parent / "README.md").read_text()
    line = next(x for x in readme.splitlines() if x.startswith("tdcac-arm sweep "))
    argv = line.split("[")[0].split()[1:]
    assert "--controller" not in argv and "ur5_reversals" in argv
    assert main([*argv, "--json"]) == 0
    d = strict(capsys.readouterr().out)
    assert d["controller"] == "tdcac" and len(d["joint_types"]) == 6
    worst = [max(r["max_abs_error"]) for r in d["runs"]]
    assert len(set(worst)) == 3 and worst[0] > worst[1]  # gamma 10 tracks worse than 100


@pytest.mark.parametrize("params, needle", [
    (["controllers.tdcac.gamma=1", "controllers.tdc.kp=1"], "a sweep runs one controller"),
    (["controllers.nope.gamma=1"], "runs no controller 'nope'"),
])
def test_a_sweep_of_two_or_of_a_missing_controller_is_refused(capsys, params, needle):
    argv = ["sweep", "paper_linear_motor"]
    for p in params:
        argv += ["--param", p]
    one_line_error(capsys, argv, needle)


def test_a_sweep_prints_the_swept_values_against_each_joint(capsys):
    assert main(["sweep", "paper_linear_motor", "--param", "controllers.tdcac.gamma=10,1000",
                 "--param", "duration=0.3", "--executor", "serial"]) == 0
    out = capsys.readouterr().out
    assert "sweep of controller tdcac" in out and "max |e| per joint (mm)" in out
    header = next(line for line in out.splitlines() if "controllers.tdcac.gamma" in line)
    assert header.split() == ["controllers.tdcac.gamma", "duration", "slider"]
    rows = [line.split() for line in out.splitlines() if line.strip().startswith(("10 ", "1000 "))]
    assert [r[0] for r in rows[:2]] == ["10", "1000"] and float(rows[1][2]) < float(rows[0][2])


def test_an_unknown_name_message_is_deduplicated_grouped_and_short():
    from tdcac_arm.errors import UnknownNameError

    many = [f"robot_{i}" for i in range(70)]
    e = UnknownNameError("robot", "ur55", ["ur5", "panda", "ur5", *many],
                         groups={"bundled": ["panda", "ur5"], "example-robot-data": ["ur5", *many]})
    assert e.suggestions[0] == "ur5" and e.valid.count("ur5") == 1
    assert str(e) == ("unknown robot 'ur55'; did you mean 'ur5'? (bundled: panda, ur5; 71 "
                      "example-robot-data names: tdcac-arm list robots)")
    assert str(UnknownNameError("joint", "j11", ["j1", "j2", "j1"])) == \
        "unknown joint 'j11'; did you mean 'j1'? (valid: j1, j2)"
    assert str(UnknownNameError("joint", "x", ["j1", "j2"])) == "unknown joint 'x'; valid: j1, j2"
