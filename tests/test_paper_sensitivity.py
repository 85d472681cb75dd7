"""tdcac_arm.paper_sensitivity on a shortened experiment (2 s of eq. 28): an effect at its
neutral value reproduces the plain calibration bit for bit, a real effect recalibrates TDC
onto Table 2's 0.60 mm, the findings interpolate correctly, and the report and paper.json
carry the study only when asked."""

from dataclasses import replace

import numpy as np
import pytest

from tdcac_arm import ConfigError
from tdcac_arm.paper import _run, calibrate_friction
from tdcac_arm.paper_result import PaperSetup, SensitivityPoint
from tdcac_arm.paper_sensitivity import (compute_sensitivity, effect_variant,
                                         sensitivity_findings, sensitivity_point)

SHORT = replace(PaperSetup(), duration=2.0)


@pytest.fixture(scope="module")
def plain():
    fc, err, _ = calibrate_friction(SHORT)
    r = _run(SHORT, fc, SHORT.gamma_per_sample)
    return fc, err, float(np.abs(r.error).max())


def test_neutral_values_reproduce_the_plain_calibration_exactly(plain):
    """The bundled encoder is 1 um, and 0 extra delay / 0 cogging are no change."""
    fc, err, tdcac = plain
    points = compute_sensitivity(SHORT, {"encoder_resolution": (1.0,), "sensor_delay": (0.0,),
                                         "cogging": (0.0,)}, workers=1)
    for p in points:
        assert p.coulomb_N == fc and p.tdc_mm == err * 1e3 and p.tdcac_mm == tdcac * 1e3


def test_an_effect_recalibrates_tdc_onto_the_target(plain):
    fc, _, _ = plain
    p = sensitivity_point(SHORT, "inductance", 2.0)
    assert p.tdc_mm == pytest.approx(SHORT.table2_tdc_mm, rel=SHORT.tol)
    assert p.coulomb_N is not None and p.coulomb_N != fc and p.tdcac_mm is not None
    assert p.to_dict() == {"effect": "inductance", "value": 2.0, "unit": "ms (L/R)",
                           "tdc_mm": p.tdc_mm, "tdcac_mm": p.tdcac_mm, "coulomb_N": p.coulomb_N}


def test_findings_interpolate_the_crossing():
    pts = [SensitivityPoint("a", v, "u", 0.6, e, 1.0) for v, e in ((1, 0.02), (3, 0.06))] + \
        [SensitivityPoint("b", v, "u", 0.6, e, 1.0) for v, e in ((1, 0.02), (2, 0.03))] + \
        [SensitivityPoint("c", 1.0, "u", 0.9, None, None)]
    f = {x["effect"]: x for x in sensitivity_findings(pts, 0.048)}
    assert f["a"]["reaches_target_at"] == pytest.approx(1 + 2 * 0.028 / 0.04, rel=1e-12)
    assert f["a"]["between"] == [1, 3]
    base = SensitivityPoint("none", 0.0, "", 0.6, 0.012, 1.0)  # inductance 0: the motor
    g = sensitivity_findings([SensitivityPoint("inductance", 1.0, "ms", 0.6, 0.084, 1.0)],
                             0.048, base)[0]
    assert g["between"] == [0.0, 1.0] and g["reaches_target_at"] == pytest.approx(0.5)
    assert f["b"]["reaches_target_at"] is None and f["b"]["max_tdcac_mm"] == 0.03
    assert f["c"]["uncalibrated_values"] == [1.0] and f["c"]["max_tdcac_mm"] is None


def test_bad_effects_are_config_errors():
    with pytest.raises(ConfigError, match="allowed"):
        effect_variant("backlash", 1.0)
    with pytest.raises(ConfigError, match=">= 0"):
        compute_sensitivity(SHORT, {"inductance": (-1.0,)})


def test_report_and_json_carry_the_study_only_when_asked(plain):
    from tdcac_arm.paper import compute_paper
    from tdcac_arm.paper_report import render_report
    from tdcac_arm.viz.paper_figures import paper_figures

    tiny = replace(SHORT, sweep_points=2, impulse_gammas=(10.0,))
    r = compute_paper(tiny, workers=1, sensitivity={"sensor_delay": (1.0,)})
    d = r.to_dict()
    assert [p["effect"] for p in d["sensitivity"]] == ["sensor_delay"]
    assert "## Sensitivity" in render_report(r) and "sensitivity.png" in paper_figures(r)
    bare = replace(r, sensitivity=(), sensitivity_findings=())
    assert "sensitivity" not in bare.to_dict() and "Sensitivity" not in render_report(bare)


def test_the_cli_flag_asks_for_the_study(monkeypatch, tmp_path, capsys):
    """`paper --sensitivity` passes sensitivity=True; plain `paper` does not ask for it."""
    import types

    import tdcac_arm.paper as paper
    from tdcac_arm.cli import main

    seen = []
    fake = types.SimpleNamespace(tdc_max_error_mm=0.6, tdcac_max_error_mm=0.01,
                                 coulomb_friction_N=2.7, gamma_rad_s=1333.0, figures=(),
                                 setup=PaperSetup())
    monkeypatch.setattr(paper, "run_paper", lambda out, **kw: seen.append(kw) or fake)
    assert main(["paper", "--out", str(tmp_path), "--sensitivity", "--quiet"]) == 0
    assert main(["paper", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen[0]["sensitivity"] is True and "sensitivity" not in seen[1]
