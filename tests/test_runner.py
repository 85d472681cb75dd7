"""tdcac_arm.runner: run_outputs writes the documented files with the metrics of the saved
results, metrics.csv is metrics.json row by row, compare reports divergence, parse_param
parses ``KEY=V1,V2`` lists; sweeps and runs check everything before the first run, with
one rule for every executor; a run diverging at t = 0 reports null metrics with a reason."""

import csv
import io
import json

import numpy as np
import pytest

from tdcac_arm.outdir import MANIFEST

from tdcac_arm import ConfigError, runner, sweeps
from tdcac_arm.controllers.base import Controller
from tdcac_arm.result import Result
from tdcac_arm.runner import metrics_csv, parse_param, run_outputs
from tdcac_arm.scenario import load_scenario

SHORT = """name = "short_motor"
robot = "linear_motor"
trajectory = "paper_decaying_sine"
duration = 0.3
settle = 0.1
[controllers.tdc]
mbar = 0.3
kp = 100.0
kd = 20.0
[controllers.tdcac]
mbar = 0.3
kp = 100.0
kd = 20.0
gamma = 1333.0
"""
TINY = SHORT.replace("duration = 0.3", "duration = 0.05").replace("settle = 0.1", "settle = 0.02")
CSV_COLUMNS = ["max_abs_error", "rms_error", "reversal_max_error", "effort_rms",
               "command_total_variation"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("runner")
    spec = d / "short.toml"
    spec.write_text(SHORT)
    sc = load_scenario(spec)
    out = d / "out" / "nested"  # created by run_outputs
    metrics = run_outputs(sc, out, plots=False, animation=False)
    return sc, out, metrics


def test_run_outputs_writes_the_documented_files(short_run):
    _, out, metrics = short_run
    assert sorted(p.name for p in out.iterdir() if p.name != MANIFEST) == [
        "metrics.csv", "metrics.json", "result_tdc.npz", "result_tdcac.npz"]  # no plots, no html
    assert list(metrics) == ["tdc", "tdcac"]


def test_result_files_hold_each_controller_under_its_key(short_run):
    sc, out, _ = short_run
    first, other = Result.load(out / "result_tdc.npz"), Result.load(out / "result_tdcac.npz")
    assert first.metadata["controller_key"] == "tdc" and other.metadata["controller_key"] == "tdcac"
    assert first.metadata["scenario"] == "short_motor" and first.metadata["duration"] == 0.3
    assert len(first.t) == 300 and first.diverged is None
    assert first.metadata["controller"]["name"] == "tdc" and "gamma" not in first.metadata["controller"]
    assert other.metadata["controller"]["gamma"] == [1333.0]


def test_metrics_json_is_the_metrics_of_the_saved_results(short_run):
    sc, out, metrics = short_run
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "short_motor" and doc["controllers"] == metrics
    for name, file in (("tdc", "result_tdc.npz"), ("tdcac", "result_tdcac.npz")):
        expected = Result.load(out / file).metrics(settle=sc.settle, window=sc.window).to_dict()
        assert doc["controllers"][name] == expected
        assert doc["controllers"][name]["settle"] == 0.1 and doc["controllers"][name]["joints"] == [
            "slider"]
    # the calibrated Coulomb friction: the compensator helps even in 0.3 s
    assert doc["controllers"]["tdcac"]["max_abs_error"][0] < doc["controllers"]["tdc"]["max_abs_error"][0]


def test_metrics_csv_has_the_values_of_metrics_json(short_run):
    _, out, _ = short_run
    doc = json.loads((out / "metrics.json").read_text())["controllers"]
    with (out / "metrics.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["controller", "joint", *CSV_COLUMNS, "diverged"]
    assert [(r["controller"], r["joint"]) for r in rows] == [("tdc", "slider"), ("tdcac", "slider")]
    for r in rows:
        m = doc[r["controller"]]
        for c in CSV_COLUMNS:
            # repr(float) round-trips exactly; a null metric (e.g. no reversal) is an empty cell
            assert (r[c] == "") if m[c][0] is None else (float(r[c]) == m[c][0]), c
        assert r["diverged"] == str(m["diverged"])


def test_metrics_csv_has_one_row_per_controller_and_joint():
    def m(base, diverged=False):
        return {"joints": ["j1", "j2"], **{c: [base + i, base + i + 0.5] for i, c in
                                          enumerate(CSV_COLUMNS)}, "diverged": diverged}

    text = metrics_csv({"a": m(1.0), "b": m(10.0, diverged=True)})
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["controller", "joint", *CSV_COLUMNS, "diverged"]
    assert rows[1:] == [
        ["a", "j1", "1.0", "2.0", "3.0", "4.0", "5.0", "False"],
        ["a", "j2", "1.5", "2.5", "3.5", "4.5", "5.5", "False"],
        ["b", "j1", "10.0", "11.0", "12.0", "13.0", "14.0", "True"],
        ["b", "j2", "10.5", "11.5", "12.5", "13.5", "14.5", "True"]]
    odd = metrics_csv({"c": {**m(0.0), "max_abs_error": [0.1 + 0.2, 1 / 3]}})
    assert [float(r[2]) for r in list(csv.reader(io.StringIO(odd)))[1:]] == [0.1 + 0.2, 1 / 3]


def test_run_outputs_with_a_chosen_controller_writes_its_result_under_its_key(tmp_path):
    spec = tmp_path / "short.toml"
    spec.write_text(TINY)
    metrics = run_outputs(load_scenario(spec), tmp_path / "o", ["tdcac"], plots=False,
                          animation=False)
    assert list(metrics) == ["tdcac"]
    assert sorted(p.name for p in (tmp_path / "o").iterdir() if p.name != MANIFEST) == [
        "metrics.csv", "metrics.json", "result_tdcac.npz"]
    assert Result.load(tmp_path / "o" / "result_tdcac.npz").metadata["controller_key"] == "tdcac"


def test_divergence_is_typed_and_reported_in_compare():
    from tdcac_arm import DivergenceError
    from tdcac_arm.runner import compare

    sc = load_scenario("paper_linear_motor", {"duration": 1.0, "error_bound": 1e-4,
                                              "robot": {"name": "linear_motor",
                                                        "friction": {"coulomb": 20.0}}})
    with pytest.raises(DivergenceError) as info:
        sc.run("tdc", on_divergence="raise")
    assert info.value.joint == "slider" and info.value.t > 0 and info.value.last_good_q is not None
    d = compare(sc, ["tdc", "tdcac"])
    assert d["controllers"]["tdc"]["diverged"] is True


def test_compare_is_the_summary_of_each_run(short_run):
    from tdcac_arm.runner import compare

    sc, _, metrics = short_run
    d = compare(sc, ["tdcac"])
    assert d["scenario"] == "short_motor" and d["joints"] == ["slider"]
    assert d["joint_types"] == ["prismatic"] and d["settle"] == 0.1
    row = d["controllers"]["tdcac"]
    assert set(row) - {"null_reason"} == {"max_abs_error", "rms_error", "reversal_max_error",
                                          "diverged"}
    for k in ("max_abs_error", "rms_error", "reversal_max_error"):
        assert row[k] == metrics["tdcac"][k]
    assert row["diverged"] is False


# -------------------------------------------------------------------------- parse_param
@pytest.mark.parametrize("text, key, values", [
    ("controllers.tdcac.gamma=10,100", "controllers.tdcac.gamma", [10, 100]),
    ("controllers.tdc.kp=1.5,2e3,-0.25", "controllers.tdc.kp", [1.5, 2000.0, -0.25]),
    ("seed=+3,-4,0", "seed", [3, -4, 0]),
    ("robot.name=linear_motor,ur5", "robot.name", ["linear_motor", "ur5"]),
    ("  duration = 1 , 2.5 , x ", "duration", [1, 2.5, "x"]),
    ("trajectory=paper_decaying_sine", "trajectory", ["paper_decaying_sine"])])
def test_parse_param_parses_ints_floats_and_strings(text, key, values):
    k, v = parse_param(text)
    assert k == key and v == values
    assert [type(x) for x in v] == [type(x) for x in values]  # 10 stays an int, 1.5 a float


@pytest.mark.parametrize("text", ["controllers.tdc.kp=1,,2", "controllers.tdc.kp=",
                                  "controllers.tdc.kp=1, "])
def test_parse_param_rejects_an_empty_value(text):
    with pytest.raises(ConfigError, match="empty value") as info:
        parse_param(text)
    assert info.value.field == "--param controllers.tdc.kp"


def test_parse_param_needs_an_equals_sign():
    with pytest.raises(ConfigError, match="KEY=V1,V2") as info:
        parse_param("controllers.tdc.kp")
    assert info.value.field == "--param" and info.value.value == "controllers.tdc.kp"


@pytest.mark.parametrize("text, values", [
    ("friction=true,false", [True, False]), ("friction=TRUE,False", [True, False]),
    ("robot.actuator.voltage_limit=inf,-inf", [float("inf"), float("-inf")])])
def test_parse_param_parses_booleans_and_infinities(text, values):
    key, v = parse_param(text)
    assert v == values and [type(x) for x in v] == [type(x) for x in values]


@pytest.mark.parametrize("text", ["controllers.tdc.kp=1,nan", "controllers.tdc.kp=NaN",
                                  "=1,2", " =1"])
def test_parse_param_refuses_nan_and_an_empty_key(text):
    with pytest.raises(ConfigError):
        parse_param(text)


# --------------------------------------------------- sweeps: everything checked first
@pytest.fixture
def no_runs(monkeypatch):
    """Fail the test if any sweep run starts (validation must come first)."""
    def started(*a, **k):
        raise AssertionError("a run started before the sweep was validated")

    for name in ("_job", "_batch_job", "_process_pool", "_dask"):
        monkeypatch.setattr(sweeps, name, started)


@pytest.mark.parametrize("executor", ["serial", "process", "batch", "dask"])
@pytest.mark.parametrize("values", [[100.0, "abc"], [100.0, -5.0], [100.0, True]])
def test_a_bad_sweep_value_fails_before_any_run_with_every_executor(no_runs, executor, values):
    with pytest.raises(ConfigError) as info:
        runner.sweep("paper_linear_motor", {"controllers.tdc.kp": values}, "tdc",
                     executor=executor, scheduler="tcp://127.0.0.1:9")
    assert "controllers.tdc" in info.value.field and "sweep combination" in str(info.value)


@pytest.mark.parametrize("params, needle", [
    ({"controllers.tdc.bogus": [1.0]}, "bogus"),
    ({"bogus.key": [1.0]}, "unknown top-level key"),
    ({"controllers.tdcac.gamma": [1.0]}, "would change nothing"),
    ({"controllers.tdcac": [1.0]}, "would change nothing"),
    ({"controllers.tdc.kp": []}, "non-empty list"),
    ({"controllers.tdc.kp": list(range(101)), "controllers.tdc.kd": list(range(100))},
     "at most 10000 runs"),
])
def test_an_unknown_useless_or_huge_sweep_fails_before_any_run(no_runs, params, needle):
    with pytest.raises(ConfigError, match=needle):
        runner.sweep("paper_linear_motor", params, "tdc", executor="serial")


# ------------------------------------- the controller a sweep runs is the one it names
@pytest.fixture(scope="module")
def motor_scenario():
    return load_scenario("paper_linear_motor")


@pytest.mark.parametrize("keys, given, swept", [
    (["controllers.tdcac.gamma"], None, "tdcac"),
    (["controllers.tdcac.gamma", "controllers.tdcac.kp", "duration"], None, "tdcac"),
    (["controllers.tdcac.gamma"], "tdcac", "tdcac"),
    (["duration"], None, "tdc"),  # no controller named: the first
    (["duration"], "tdcac", "tdcac"),
])
def test_the_swept_controller_is_the_one_named(motor_scenario, keys, given, swept):
    assert runner.swept_controller(motor_scenario, keys, given) == swept


@pytest.mark.parametrize("keys, given, needle", [
    (["controllers.tdcac.gamma", "controllers.tdc.kp"], None, "a sweep runs one controller"),
    (["controllers.tdcac.gamma"], "tdc", "would change nothing"),
    (["controllers.tdcacc.gamma"], None, "did you mean 'tdcac'"),
    (["controllers.pid.kp"], None, "runs no controller 'pid'"),
])
def test_a_parameter_of_another_or_a_missing_controller_is_refused(motor_scenario, keys, given,
                                                                  needle):
    with pytest.raises(ConfigError, match=needle):
        runner.swept_controller(motor_scenario, keys, given)


def test_a_sweep_without_controller_runs_the_named_one(no_runs, monkeypatch):
    seen = []
    monkeypatch.setattr(sweeps, "_job", lambda job: seen.append(job[2]) or {"params": job[1]})
    d = runner.sweep("paper_linear_motor", {"controllers.tdcac.gamma": [10.0, 100.0]},
                     executor="serial")
    assert d["controller"] == "tdcac" and seen == ["tdcac", "tdcac"]
    assert d["joint_types"] == ["prismatic"] and d["joints"] == ["slider"]


@pytest.mark.parametrize("workers", [0, -1, 100000, 2.0, True, "2"])
def test_workers_out_of_range_are_refused(no_runs, workers):
    with pytest.raises(ConfigError, match="--workers") as info:
        runner.sweep("paper_linear_motor", {"controllers.tdc.kp": [1.0]}, workers=workers)
    assert "capped at the CPU count" in str(info.value)


def test_workers_are_capped_at_the_cpu_count_and_the_runs():
    import os

    cpus = os.cpu_count() or 1
    assert runner.check_workers(256) == cpus
    assert runner.check_workers(256, 1) == 1 and runner.check_workers(1, 50) == 1


def test_an_unreachable_dask_scheduler_fails_within_the_timeout():
    import socket
    import time

    pytest.importorskip("dask.distributed")
    with socket.socket() as s:  # a local port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="no dask scheduler reachable") as info:
        runner.sweep("paper_linear_motor", {"controllers.tdc.kp": [1.0], "duration": [0.05]},
                     "tdc", executor="dask", scheduler=f"tcp://127.0.0.1:{port}",
                     scheduler_timeout=1.0)
    assert time.monotonic() - t0 < 15 and info.value.field == "--scheduler"
    with pytest.raises(ConfigError, match="--scheduler"):  # malformed: at once
        runner.sweep("paper_linear_motor", {"duration": [0.05]}, "tdc", executor="dask",
                     scheduler="not an address")


# ------------------------------------------------ controllers checked before running
@pytest.mark.parametrize("names, needle", [(["tdcac", "nope"], "unknown controller"),
                                           (["tdc", "tdc"], "given twice"),
                                           ([""], "none empty"), ([], "at least one")])
def test_run_outputs_checks_the_controllers_before_simulating(tmp_path, monkeypatch, names,
                                                             needle):
    from tdcac_arm import TdcacError
    from tdcac_arm.scenario import Scenario

    spec = tmp_path / "short.toml"
    spec.write_text(SHORT)
    sc = load_scenario(spec)
    monkeypatch.setattr(Scenario, "run", lambda *a, **k: pytest.fail("simulated"))
    with pytest.raises(TdcacError, match=needle):
        run_outputs(sc, tmp_path / "o", names, plots=False, animation=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]  # nothing left


def test_a_rerun_replaces_the_folder_and_honours_csv_false(tmp_path):
    spec = tmp_path / "short.toml"
    spec.write_text(TINY)
    out = tmp_path / "o"
    run_outputs(load_scenario(spec), out, plots=False, animation=False)
    assert sorted(p.name for p in out.iterdir() if p.name != MANIFEST) == ["metrics.csv", "metrics.json",
                                                    "result_tdc.npz", "result_tdcac.npz"]
    spec.write_text(TINY.replace(
        'name = "short_motor"', 'name = "short_motor"\noutputs = { csv = false }'))
    run_outputs(load_scenario(spec), out, ["tdcac"], plots=False, animation=False)
    assert sorted(p.name for p in out.iterdir() if p.name != MANIFEST) == ["metrics.json", "result_tdcac.npz"]


# ---------------------------------------------------- a run that diverges at t = 0
class NaNAtStart(Controller):
    """A controller whose every command is NaN where ``bad`` > 0 (diverges at t = 0)."""

    name = "nan_at_start"
    gain_names = ("bad",)

    def __init__(self, n, bad):
        super().__init__(n)
        self.bad = np.full(n, float(bad))

    def update(self, obs):
        return np.where(self.bad > 0, np.nan, 0.0) + 0.0 * obs.q


def nan_controller(bad):
    return NaNAtStart(1, bad)


def test_divergence_at_t0_is_null_with_a_reason_in_serial_and_batch(motor):
    from tdcac_arm.batch import simulate_batch
    from tdcac_arm.simulation import simulate
    from tdcac_arm.trajectory import load_trajectory

    ref = load_trajectory("paper_decaying_sine", 1)
    rows = simulate_batch(motor, [nan_controller(0), nan_controller(1)], ref, 0.05, settle=0.02)
    serial = [simulate(motor, nan_controller(b), ref, 0.05, on_divergence="return").summary(0.02)
              for b in (0, 1)]
    assert rows[0]["diverged"] is False and rows[0]["max_abs_error"] == serial[0]["max_abs_error"]
    assert rows[1] == serial[1]
    assert rows[1]["max_abs_error"] == [None] and rows[1]["divergence_detail"]["t"] == 0.0
    assert "before its first sample" in rows[1]["null_reason"]


def test_ctrl_c_during_a_run_keeps_the_old_set(tmp_path):
    spec = tmp_path / "short.toml"
    spec.write_text(TINY)
    out = tmp_path / "o"
    run_outputs(load_scenario(spec), out, plots=False, animation=False)
    old = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupt(name, f):
        if name == "tdcac" and f > 0.5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_outputs(load_scenario(spec), out, ["tdc", "tdcac"], plots=False, animation=False,
                    progress=interrupt)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == [".o.lock", "o", "short.toml"]


def test_cli_run_ur5_circle_writes_results_and_the_task_space_block(tmp_path):
    """`tdcac-arm run ur5_circle --out DIR`: result_<controller>.npz (q and q_ref) and
    metrics.json with task_space per controller; the text output prints the tool errors."""
    import subprocess
    import sys

    out = tmp_path / "circle"
    proc = subprocess.run([sys.executable, "-m", "tdcac_arm", "run", "ur5_circle", "--out",
                           str(out), "--no-animation"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "at the tool (frame tool0" in proc.stdout and "max |e_p|" in proc.stdout
    assert "settle = 0.5 s (default: 5 time constants" in proc.stdout
    doc = json.loads((out / "metrics.json").read_text())
    for name in ("tdc", "tdcac"):
        ts = doc["controllers"][name]["task_space"]
        assert set(ts) >= {"frame", "max_position_error_mm", "rms_position_error_mm",
                           "max_orientation_error_mrad"}
        r = Result.load(out / f"result_{name}.npz")
        assert r.q.shape == r.q_ref.shape == (4000, 6)
        assert r.metadata["trajectory"]["ik"]["max_position_residual_m"] < 1e-9
    tdc, tdcac = (doc["controllers"][k]["task_space"]["max_position_error_mm"]
                  for k in ("tdc", "tdcac"))
    assert tdcac < 0.3 * tdc < 1.0  # measured 0.091 mm and 0.749 mm
    assert (out / "controllers_compared.png").exists()
