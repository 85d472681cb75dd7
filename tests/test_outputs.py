"""`tdcac-arm run` and `view`: every output file, and what they contain (issues 6, 13):
result_<name>.npz for every controller (no bare result.npz), figures that overlay all
controllers, in the formats asked for; console tables with joint names and units; no
progress bar in a log, and none on the line of an error."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from tdcac_arm import outdir as tout
from tdcac_arm.cli import main
from tdcac_arm.result import Result

FIGURES = {"tracking_error", "command_torque", "friction", "friction_velocity",
           "controllers_compared"}
SPEC = ('robot = "linear_motor"\ntrajectory = "paper_decaying_sine"\nduration = {d}\n'
        '[controllers.tdc]\nmbar = 0.3\n[controllers.tdcac]\nmbar = 0.3\ngamma = 1333.0\n')


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    spec = out / "short.toml"
    spec.write_text(SPEC.format(d=2.0))
    assert main(["run", str(spec), "--out", str(out / "o"), "--quiet"]) == 0
    return out / "o"


def test_run_writes_a_result_per_controller_and_every_output(run_dir):
    names = {p.name for p in run_dir.iterdir()}
    assert {"result_tdc.npz", "result_tdcac.npz", "metrics.json", "metrics.csv",
            "animation.html", *(f"{f}.png" for f in FIGURES)} <= names
    assert "result.npz" not in names  # one naming for every controller
    assert not [n for n in names if n.endswith(".tmp") or n.startswith(".") and n != tout.MANIFEST]
    for key in ("tdc", "tdcac"):
        assert Result.load(run_dir / f"result_{key}.npz").metadata["controller_key"] == key


def test_the_animation_lets_the_user_watch_each_controller(run_dir):
    page = (run_dir / "animation.html").read_text()
    assert "tdcac" in page and "tdc" in page.replace("tdcac", "")


def test_metrics_files_agree_with_the_results(run_dir):
    m = json.loads((run_dir / "metrics.json").read_text())
    for key in ("tdc", "tdcac"):
        r = Result.load(run_dir / f"result_{key}.npz")
        assert m["controllers"][key]["max_abs_error"][0] == pytest.approx(np.abs(r.error).max())
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert {row["controller"] for row in rows} == {"tdc", "tdcac"}
    tdcac = next(row for row in rows if row["controller"] == "tdcac")
    assert float(tdcac["max_abs_error"]) == m["controllers"]["tdcac"]["max_abs_error"][0]
    assert float(tdcac["max_abs_error"]) * 5 < m["controllers"]["tdc"]["max_abs_error"][0]


def test_view_of_a_run_folder_overlays_every_controller_in_the_formats_asked(run_dir, tmp_path,
                                                                              capsys):
    assert main(["view", str(run_dir), "--out", str(tmp_path), "--formats", "svg,pdf",
                 "--no-animation", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["controllers"] == ["tdc", "tdcac"] and d["animation"] is False
    assert sorted(d["files"]) == sorted(f"{f}.{x}" for f in FIGURES for x in ("svg", "pdf"))
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != tout.MANIFEST) == sorted(d["files"])
    svg = (tmp_path / "tracking_error.svg").read_text()
    assert "tdcac" in svg and "mm" in svg  # both controllers' legend, the prismatic unit
    assert (tmp_path / "friction_velocity.pdf").read_bytes().startswith(b"%PDF")


def test_view_of_one_result_reexports_its_plots_and_animation(run_dir, tmp_path, capsys):
    assert main(["view", str(run_dir / "result_tdcac.npz"), "--out", str(tmp_path)]) == 0
    assert "tdcac: 4 figure files (png) and animation.html" in capsys.readouterr().out
    assert (tmp_path / "tracking_error.png").stat().st_size > 5000
    assert (tmp_path / "friction_velocity.png").stat().st_size > 5000
    assert (tmp_path / "animation.html").stat().st_size > 5000
    assert not (tmp_path / "controllers_compared.png").exists()  # one controller


def test_run_formats_are_checked_first_and_written_for_every_figure(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(d=0.05))
    assert main(["run", str(spec), "--out", str(tmp_path / "bad"), "--formats", "png,gif"]) == 2
    assert "--formats" in capsys.readouterr().err and not (tmp_path / "bad").exists()
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--formats", "png,svg",
                 "--no-animation", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    figs = {f"{f}.{x}" for f in FIGURES for x in ("png", "svg")}
    assert figs <= set(d["files"]) and figs <= {p.name for p in (tmp_path / "o").iterdir()}
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--no-animation"]) == 0
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert not [n for n in names if n.endswith(".svg")]  # a rerun replaces its figures


def test_run_prints_tables_with_joint_names_and_units(run_dir, capsys):
    assert main(["run", str(run_dir.parent / "short.toml"), "--out", str(run_dir.parent / "o2"),
                 "--no-animation", "--quiet"]) == 0  # --quiet: progress only
    out = capsys.readouterr().out
    assert "max |e| per joint" in out and "RMS e per joint" in out and "{" not in out
    row = next(line for line in out.splitlines() if line.strip().startswith("slider"))
    assert row.split()[:2] == ["slider", "mm"] and len(row.split()) == 4  # tdc, tdcac
    header = next(line for line in out.splitlines() if line.strip().startswith("joint"))
    assert header.split() == ["joint", "unit", "tdc", "tdcac"]
    assert "result_tdc.npz" in out and "result_tdcac.npz" in out


def test_no_progress_bar_in_a_log(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(d=0.3))
    proc = subprocess.run([sys.executable, "-m", "tdcac_arm", "run", str(spec), "--out",
                           str(tmp_path / "o"), "--no-animation"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # stderr is not a terminal: no bar (and nothing else)
    assert "slider" in proc.stdout


class Terminal:
    """A stand-in for stderr that says it is a terminal and records what is written."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s
        return len(s)

    def flush(self):
        pass


def test_a_bar_in_a_terminal_is_cleared_before_an_error(tmp_path, monkeypatch):
    from tdcac_arm import ConfigError
    from tdcac_arm.scenario import Scenario

    def failing_run(self, name=None, progress=None, **kw):
        progress(0.5)
        raise ConfigError("test", 1, "fails half way")

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(d=0.3))
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    monkeypatch.setattr(Scenario, "run", failing_run)
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--no-animation"]) == 2
    assert "%|" in term.text  # a bar was drawn
    *before, last = term.text.split("\n")[-2].split("\r")
    assert last.startswith("tdcac-arm: error: test = 1 is invalid")  # starts its own line
    assert not before[-1].strip()  # and the bar that was there is blanked


def test_python_dash_m_entry_point():
    proc = subprocess.run([sys.executable, "-m", "tdcac_arm", "list", "controllers", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert set(json.loads(proc.stdout)["controllers"]) == {
        "tdc", "tdcac", "tdcsa", "tdc_ivf", "pid", "computed_torque"}


def test_cli_user_error_without_traceback():
    proc = subprocess.run([sys.executable, "-m", "tdcac_arm", "run", "nope"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "unknown scenario 'nope'" in proc.stderr
