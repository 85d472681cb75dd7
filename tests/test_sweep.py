"""Sweeps: dotted-key grids, divergence reported, identical results whatever the executor."""

import json

import pytest

from tdcac_arm.cli import main
from tdcac_arm.runner import sweep

PARAMS = {"controllers.tdcac.gamma": [10.0, 1000.0], "duration": [0.5]}


@pytest.fixture(scope="module")
def serial():
    return sweep("paper_linear_motor", PARAMS, "tdcac", executor="serial")


def test_sweep_grid_and_values(serial):
    assert [r["params"]["controllers.tdcac.gamma"] for r in serial["runs"]] == [10.0, 1000.0]
    lo, hi = (r["max_abs_error"][0] for r in serial["runs"])
    assert hi < lo  # a larger gamma tracks better, as eq. 22 predicts


def test_process_executor_is_bit_identical(serial):
    proc = sweep("paper_linear_motor", PARAMS, "tdcac", executor="process", workers=2)
    assert proc["runs"] == serial["runs"]


def test_dask_local_cluster_is_bit_identical(serial):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        d = sweep("paper_linear_motor", PARAMS, "tdcac", executor="dask",
                  scheduler=cluster.scheduler_address)
    assert d["runs"] == serial["runs"]


def test_sweep_reports_divergence(capsys):
    rc = main(["sweep", "paper_linear_motor", "--param", "controllers.tdc.mbar=0.3,7.0",
               "--param", "duration=0.5", "--param", "robot.actuator.voltage_limit=inf", "--controller", "tdc",
               "--param", "error_bound=0.05",  # the unstable run is held by the rail's stop
               "--executor", "serial",
               "--json", "--quiet"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["diverged"] for r in d["runs"]] == [False, True]


def test_sweep_out_writes_the_json_and_the_sweep_plot_in_every_format(tmp_path, capsys):
    rc = main(["sweep", "paper_linear_motor", "--param", "controllers.tdcac.gamma=10,1000",
               "--param", "duration=0.3", "--executor", "serial", "--out", str(tmp_path),
               "--formats", "png,svg"])
    assert rc == 0
    assert "sweep.json, sweep.png, sweep.svg" in capsys.readouterr().out
    d = json.loads((tmp_path / "sweep.json").read_text())
    assert d["controller"] == "tdcac" and d["joint_types"] == ["prismatic"]
    svg = (tmp_path / "sweep.svg").read_text()
    assert "gamma" in svg and "mm" in svg  # the swept value's label, the error unit
