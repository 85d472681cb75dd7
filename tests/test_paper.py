"""`tdcac-arm paper`: numbers within stated tolerances, figures, report tables (issue 4);
the frozen result, the report built from it alone, the calibrated robot file (issue 11)."""

import dataclasses
import json
import re
import shutil

import pytest

from tdcac_arm import paper
from tdcac_arm.cli import main
from tdcac_arm.paper_report import render_report

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """(output dir, PaperResult) of one `tdcac-arm paper` run; the result is caught on its
    way back to the CLI."""
    out = tmp_path_factory.mktemp("paper")
    caught = []
    real = paper.run_paper

    def spy(*args, **kwargs):
        caught.append(real(*args, **kwargs))
        return caught[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paper, "run_paper", spy)
        assert main(["paper", "--out", str(out), "--quiet"]) == 0
    return out, caught[0]


@pytest.fixture(scope="module")
def paper_out(paper_run):
    return paper_run[0]


def test_paper_json_numbers(paper_out):
    d = json.loads((paper_out / "paper.json").read_text())
    for key in ("tdc_max_error_mm", "tdcac_max_error_mm", "coulomb_friction_N", "gamma_rad_s",
                "gamma_sweep", "table2_paper"):
        assert key in d
    assert d["table2_paper"] == {"tdc_mm": 0.60, "tdcac_mm": 0.048}
    assert d["tdc_max_error_mm"] == pytest.approx(0.60, rel=2e-3)  # calibrated to 0.1 %
    assert 1.0 < d["coulomb_friction_N"] < 6.0
    assert d["gamma_rad_s"] == pytest.approx(1333.0)
    # prediction: an order-of-magnitude improvement, within 5x of the paper's 0.048 mm
    assert 0.048 / 5 < d["tdcac_max_error_mm"] < 0.048 * 5
    # the literal reading (1.333 rad/s) is almost TDC
    assert d["gamma_literal"]["max_error_mm"] > 0.8 * d["tdc_max_error_mm"]
    assert d["reading_that_reproduces_table2"].startswith("per sample")
    sweep = d["gamma_sweep"]
    assert len(sweep) >= 10 and all({"gamma_rad_s", "max_error_mm", "stable"} <= set(p) for p in sweep)
    errs = [p["max_error_mm"] for p in sweep if p["stable"]]
    assert errs[0] > 5 * min(errs)  # larger gamma helps, as eq. 22 predicts


def test_bundled_motor_is_the_calibrated_one(paper_out):
    from tdcac_arm import Robot

    d = json.loads((paper_out / "paper.json").read_text())
    assert Robot.load("linear_motor").friction.coulomb[0] == pytest.approx(
        d["coulomb_friction_N"], rel=1e-3)


def test_figures_exist(paper_out):
    names = ["fig10_tracking_error.png", "fig4_compensator_magnitude.png",
             "fig7_power_spectra.png", "fig8_error_dynamics.png", "fig7_power_spectra_link.png"]
    for n in names:
        data = (paper_out / n).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_report_renders_tables(paper_out):
    text = (paper_out / "report.md").read_text()
    assert "## Table 2, by prediction" in text and "| paper (experiment) | 0.60 mm | 0.048 mm |" in text
    assert text.count("\n| ") >= 20  # gains, table 2, gamma readings, sweep rows
    assert "F_c =" in text and "Hsia" in text and "Eq. 20" in text


def _markdown_tables(text):
    """Each Markdown table of ``text`` as a list of rows, each row its list of cells (a
    cell ends at an unescaped ``|``, as in GitHub-flavoured Markdown)."""
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = re.split(r"(?<!\\)\|", line.strip())
            current.append([c.strip() for c in cells[1:-1]])
        elif current:
            tables.append(current)
            current = []
    return tables


def test_report_tables_have_the_header_s_number_of_cells(paper_run):
    """A `|` inside a cell (e.g. a header `max |error|`) splits it: every row of every
    table must have as many cells as its header, and the second row is the delimiter."""
    tables = _markdown_tables((paper_run[0] / "report.md").read_text())
    assert len(tables) == 4  # gains, Table 2, gamma readings, sweep
    for rows in tables:
        assert all(set(c) <= set("-:") and c for c in rows[1]), rows[1]
        assert all(len(row) == len(rows[0]) for row in rows), rows
    assert "max abs. error" in tables[2][0][2] and "max abs. error" in tables[3][0][1]
    assert _markdown_tables("| a | b \\| c |\n|---|---|") == [[["a", "b \\| c"], ["---", "---"]]]
    broken = _markdown_tables("| max |error| |\n|---|")[0]  # what the old header did
    assert len(broken[0]) == 3 != len(broken[1])


def test_result_is_frozen_and_is_paper_json(paper_run):
    out, r = paper_run
    assert isinstance(r, paper.PaperResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.coulomb_friction_N = 1.0
    assert json.loads(json.dumps(r.to_dict())) == json.loads((out / "paper.json").read_text())
    assert r.figures == ("fig10_tracking_error.png", "fig4_compensator_magnitude.png",
                         "fig7_power_spectra.png", "fig8_error_dynamics.png",
                         "fig7_power_spectra_link.png")
    assert render_report(r) == (out / "report.md").read_text()


def test_report_follows_the_setup(paper_run):
    """Gains, substeps, the encoder, the search bracket and Table 2 come from the result."""
    r = paper_run[1]
    s = dataclasses.replace(r.setup, kd=30.0, kp=225.0, period=2e-3, substeps=20,
                            bracket=(1.0, 10.0), tol=2e-3, table2_tdc_mm=0.70,
                            table2_tdcac_mm=0.05, impulse_gammas=(5.0, 25.0))
    text = render_report(dataclasses.replace(r, setup=s, encoder_resolution_m=5e-6))
    for piece in ("L = 2 ms with ZOH, 20 plant\nsubsteps per sample, a 5 um encoder",
                  "| K_D | 30 | 30 1/s |",
                  "| K_P | 225 | 225 1/s^2 (critically damped, omega_n = 15 rad/s) |",
                  "| L | 0.002 s | 2 ms |", "[1, 10] N", "to 0.2 %", "Table 2's 0.70 mm",
                  "| paper (experiment) | 0.70 mm | 0.050 mm |", "gamma = 5, 25, from"):
        assert piece in text, piece
    assert "0.048" not in text and "0.60 mm" not in text


def test_write_calibrated_robot_keeps_comments(tmp_path):
    from tdcac_arm._data import data_dir

    src = data_dir("robots") / "linear_motor.toml"
    before = src.read_text()
    copy = tmp_path / "linear_motor.toml"
    shutil.copy(src, copy)
    assert paper.write_calibrated_robot(2.71234567, path=copy) == copy
    after = copy.read_text()
    with copy.open("rb") as fh:
        data = tomllib.load(fh)
    assert data["friction"]["coulomb"] == 2.7123
    with src.open("rb") as fh:
        original = tomllib.load(fh)
    original["friction"]["coulomb"] = 2.7123
    assert data == original  # nothing else changed
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(before.splitlines()) == len(after.splitlines()) and len(changed) == 1
    assert changed[0][1].startswith("coulomb = 2.7123 ")
    assert changed[0][1].endswith("# N, calibrated by `tdcac-arm paper` (TDC max error = 0.60 mm)")
    assert src.read_text() == before  # the bundled file is untouched
    assert not [p for p in tmp_path.iterdir() if p.name != copy.name]  # no temp file left
