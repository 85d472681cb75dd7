"""Hostile inputs to the drive-train sensitivity study and the paper command
(tdcac_arm.paper_sensitivity, tdcac_arm.paper, `tdcac-arm paper`), and known drive-train
gaps in files owned elsewhere (xfail). No test here runs the 8 s experiment."""

import numpy as np
import pytest

from tdcac_arm import ConfigError, TdcacError
from tdcac_arm.paper_result import GammaPoint, PaperResult, PaperSetup, SensitivityPoint, Stability
from tdcac_arm.paper_sensitivity import (COGGING_PITCH, check_grid, effect_variant,
                                         sensitivity_findings)

SETUP = PaperSetup()


@pytest.mark.parametrize("effect, value, match", [
    ("stribeck", 0.5, ">= 1"),            # F_s below F_c: failed inside a worker before
    ("current_loop", 0.0, "> 0 Hz"),       # a zero bandwidth: the same
    ("sensor_delay", 1.5, "whole number"),  # was truncated to 1 and reported as 1.5
    ("inductance", True, ">= 0"),          # a boolean is not a number
    ("inductance", float("nan"), ">= 0"),
    ("cogging", float("inf"), ">= 0"),
])
def test_effect_values_outside_their_meaning_are_refused(effect, value, match):
    with pytest.raises(ConfigError, match=match):
        effect_variant(effect, value)


@pytest.mark.parametrize("grid, match", [
    ({"dead_time": (0.15,)}, "whole number of plant steps"),  # 1.5 plant steps
    ({"dead_time": (2.0,)}, "at most one period"),           # longer than L = 1 ms
    ({"inductance": "0.1"}, "a list of values"),
    ({"inductance": 0.1}, "a list of values"),
    ([("inductance", (0.1,))], "a dict"),
])
def test_bad_grids_fail_before_any_run(grid, match):
    with pytest.raises(ConfigError, match=match):
        check_grid(SETUP, grid)
    assert check_grid(SETUP, {"dead_time": (0.1, 1.0), "sensor_delay": np.array([2.0])})


def test_compute_paper_checks_the_grid_and_workers_before_calibrating(monkeypatch):
    import tdcac_arm.paper as paper

    def never(*a, **k):
        raise AssertionError("calibration started before the input was checked")

    monkeypatch.setattr(paper, "calibrate_friction", never)
    with pytest.raises(ConfigError, match="stribeck"):
        paper.compute_paper(SETUP, workers=1, sensitivity={"stribeck": (0.9,)})
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match="workers"):
            paper.compute_paper(SETUP, workers=bad)


def test_calibration_that_does_not_converge_is_an_error(monkeypatch):
    """A TDC error that jumps over the target (here a step in F_c) never meets tol: the
    calibration used to return the last F_c as if calibrated."""
    import tdcac_arm.paper as paper

    target = SETUP.table2_tdc_mm / 1e3
    monkeypatch.setattr(paper, "tdc_max_error",
                        lambda setup, c, variant=None: target * (1.1 if c > 3.0 else 0.9))
    with pytest.raises(TdcacError, match="not reached"):
        paper.calibrate_friction(SETUP)


def _pts(effect, pairs, unit="u"):
    return [SensitivityPoint(effect, float(v), unit, 0.6, e, None if e == "nocal" else 2.7)
            for v, e in pairs]


def test_a_whole_sample_effect_is_not_interpolated():
    """sensor_delay 0 -> 0.012 mm, 1 -> 0.171 mm: the crossing is at 1 sample, not 0.227."""
    base = SensitivityPoint("none", 0.0, "", 0.6, 0.012, 2.69)
    f = sensitivity_findings(_pts("sensor_delay", [(1, 0.171)], "samples"), 0.048, base)[0]
    assert f["reaches_target_at"] == 1.0 and f["between"] == [0.0, 1.0]
    assert f["interpolated"] is False
    g = sensitivity_findings(_pts("dead_time", [(0.1, 0.0117), (0.5, 0.1258)], "ms"),
                             0.048, base)[0]
    assert g["interpolated"] is True
    assert g["reaches_target_at"] == pytest.approx(0.1 + 0.4 * (0.048 - 0.0117) / (0.1258 - 0.0117))


def test_an_unsorted_grid_interpolates_between_neighbours():
    """Values 5, 0.1, 1 with errors 0.4, 0.01, 0.16: 0.048 mm lies between 0.1 and 1."""
    f = sensitivity_findings(_pts("inductance", [(5, 0.4), (0.1, 0.01), (1, 0.16)]), 0.048)[0]
    assert f["between"] == [0.1, 1.0]
    assert f["reaches_target_at"] == pytest.approx(0.1 + 0.9 * 0.038 / 0.15)


def test_unstable_tdcac_points_are_reported_not_dropped():
    pts = _pts("inductance", [(0.1, 0.01), (0.2, 0.02)]) + \
        [SensitivityPoint("inductance", 9.0, "u", 0.6, None, 2.5)]
    f = sensitivity_findings(pts, 0.048)[0]
    assert f["unstable_values"] == [9.0] and f["uncalibrated_values"] == []
    assert f["max_tdcac_mm"] == 0.02


def _result(**kw):
    """A PaperResult with placeholder runs: enough for to_dict and the report's text."""
    gp = GammaPoint(1333.0, 0.0119, True)
    base = dict(setup=SETUP, coulomb_friction_N=2.69, tdc_max_error_mm=0.6,
                calibration_evaluations=6, gamma_literal=GammaPoint(1.333, 0.56, True),
                gamma_per_sample=gp, gamma_sweep=(gp,),
                stability=Stability(2.85, 0.9, True, 5.7, 4.07, 1333.0, 0.3),
                encoder_resolution_m=1e-6, reference_amplitude_m=0.01,
                reference_frequency_hz=0.25, reversals=4, tdc_run=None, tdcac_run=None,
                tde_errors=(np.zeros(1), np.zeros(1)), impulse_responses=())
    base.update(kw)
    return PaperResult(**base)


def test_paper_json_records_the_study_assumptions_and_the_report_says_whole_samples():
    import json

    from tdcac_arm.io import strict_json
    from tdcac_arm.paper_report import _sensitivity_section

    base = SensitivityPoint("none", 0.0, "", 0.6, 0.0119, 2.69)
    pts = tuple(_pts("sensor_delay", [(1, 0.171)], "samples"))
    r = _result(sensitivity=pts, sensitivity_findings=tuple(sensitivity_findings(pts, 0.048, base)))
    d = json.loads(strict_json(r.to_dict()), parse_constant=lambda c: pytest.fail(c))
    a = d["sensitivity_assumptions"]
    assert a["cogging_period_m"] == COGGING_PITCH
    assert a["current_loop_period_s"] == pytest.approx(SETUP.period / SETUP.substeps)
    assert set(d["sensitivity"][0]) >= {"effect", "value", "unit", "tdc_mm", "tdcac_mm"}
    text = _sensitivity_section(r)
    assert "reaches 0.048 mm at 1 samples" in text and "interpolation" not in text
    assert "sensitivity_assumptions" not in _result().to_dict()  # plain paper.json unchanged


def test_cli_prints_an_unstable_tdcac_and_the_study_summary(monkeypatch, tmp_path, capsys):
    import types

    import tdcac_arm.paper as paper
    from tdcac_arm.cli import main

    findings = [{"effect": "dead_time", "unit": "ms", "reaches_target_at": 0.303},
                {"effect": "cogging", "unit": "N", "reaches_target_at": None}]
    fake = types.SimpleNamespace(tdc_max_error_mm=0.6, tdcac_max_error_mm=None,
                                 coulomb_friction_N=2.7, gamma_rad_s=1333.0, figures=(),
                                 setup=PaperSetup(), sensitivity_findings=findings)
    monkeypatch.setattr(paper, "run_paper", lambda out, **kw: fake)
    assert main(["paper", "--out", str(tmp_path), "--sensitivity", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "TDCAC unstable at gamma" in out
    assert "with dead_time (at 0.303 ms); not with cogging." in out


# --- drive-train gaps in tdcac_arm/drive.py / robot_loading.py (owned elsewhere) ---

def _motor(**actuator):
    from tdcac_arm import Robot

    return Robot.load("linear_motor").with_params(actuator=actuator)


def _short_run(robot, duration=0.05):
    from tdcac_arm.controllers import TDC
    from tdcac_arm.simulation import simulate
    from tdcac_arm.trajectory import load_trajectory

    return simulate(robot, TDC(1, mbar=0.3, kp=100.0, kd=20.0),
                    load_trajectory("paper_decaying_sine", 1), duration, period=1e-3,
                    substeps=10, on_divergence="return")


def test_an_unstable_current_loop_is_refused():
    """A sampled PI with w_c T > 1 (3e4 rad/s at T = 0.1 ms) once overflowed silently."""
    robot = _motor(inductance=1e-3, voltage_limit=np.inf, current_loop_bandwidth=3e4)
    with pytest.raises(ConfigError, match="current_loop_bandwidth"):
        _short_run(robot)


def test_a_current_loop_slower_than_the_controller_is_refused():
    """A 2 ms current loop under a 1 ms controller was accepted (w_c T = 0.6: stable)."""
    robot = _motor(inductance=1e-3, current_loop_bandwidth=300.0, current_loop_period=2e-3)
    with pytest.raises(ConfigError, match="current_loop_period"):
        _short_run(robot)


def test_a_loop_period_without_bandwidth_names_the_period():
    with pytest.raises(ConfigError) as e:
        _motor(inductance=1e-3, current_loop_period=1e-4)
    assert e.value.field.endswith("current_loop_period")
