"""Hostile inputs to results, metrics, loading, saving and plots (T4, H1, M8, M12, S11, S12,
T8)."""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import replace

import numpy as np
import pytest

from tdcac_arm.errors import ConfigError, DivergenceError, FormatError
from tdcac_arm.exports import export_plots
from tdcac_arm.result import Result


def make(n: int = 2, N: int = 50, diverged: DivergenceError | None = None, **kw) -> Result:
    t = np.arange(N) * 0.002
    z = np.zeros((N, n))
    q_ref = np.sin(10 * t)[:, None] * np.ones(n)
    arrays = dict(t=t, q=q_ref - 1e-3 * np.arange(1, n + 1), qdot=z, q_ref=q_ref,
                  qdot_ref=10 * np.cos(10 * t)[:, None] * np.ones(n), command=z,
                  applied_command=z, applied_torque=z, friction_torque=z)
    arrays.update(kw)
    return Result(**arrays, joint_names=[f"j{i}" for i in range(n)],
                  metadata={"duration": N * 0.002}, diverged=diverged)


def test_plots_survive_huge_and_non_finite_data(tmp_path):
    N = 50
    huge = np.full((N, 2), 1e308)
    huge[::3] = -1e308
    huge[5] = np.inf
    huge[6] = np.nan
    r = make(friction_torque=huge, applied_command=huge, applied_torque=-huge)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # no figure may be skipped
        paths = export_plots({"a": r, "b": make()}, tmp_path)
    assert {p.name for p in paths} == {"tracking_error.png", "command_torque.png", "friction.png",
                                       "friction_velocity.png", "controllers_compared.png"}


def test_a_failing_figure_is_one_warning_and_the_others_are_written(tmp_path, monkeypatch):
    from tdcac_arm.viz import plots

    def boom(*a, **k):
        raise ValueError("arange: cannot compute length\nsecond line")

    monkeypatch.setattr(plots, "plot_friction", boom)
    with pytest.warns(UserWarning) as rec:
        paths = export_plots({"a": make()}, tmp_path)
    msgs = [str(w.message) for w in rec]
    assert len(msgs) == 1 and "\n" not in msgs[0]
    assert "figure friction not written" in msgs[0] and "arange" in msgs[0]
    assert {p.name for p in paths} == {"tracking_error.png", "command_torque.png",
                                       "friction_velocity.png"}


def test_many_joints_are_capped_and_fast(tmp_path):
    from tdcac_arm.viz.comparison import plot_comparison
    from tdcac_arm.viz.plots import MAX_PANELS, plot_tracking_error

    r = make(n=120, N=100)
    start = time.perf_counter()
    fig = plot_tracking_error(r)
    visible = [a for a in fig.axes if a.get_visible()]
    assert len(visible) == MAX_PANELS
    assert f"worst {MAX_PANELS} of 120 joints" in fig._suptitle.get_text()
    # the worst joints by max |e| are j96..j119 (error grows with the index)
    assert {a.get_title() for a in visible} == {f"j{i}" for i in range(96, 120)}
    comp = plot_comparison({"a": r, "b": r})
    assert len(comp.axes[0].get_xticklabels()) == MAX_PANELS
    export_plots({"a": r, "b": r}, tmp_path)
    assert time.perf_counter() - start < 30


def test_metrics_of_a_diverged_run_say_what_they_cover():
    early = DivergenceError(0.01, "j0", "|error| 2.47e-08 > bound 5e-324")
    m = make(N=5, diverged=early).metrics()
    assert m.diverged and "diverged at t = 0.01 s" in m.coverage
    assert "5 logged samples" in m.coverage and m.to_dict()["coverage"] == m.coverage
    late = make(N=5, diverged=early).metrics(settle=0.0095)  # no sample after settle
    # as documented for every run: no sample after settle -> every logged sample, said so
    assert late.max_abs_error == m.max_abs_error and "every logged sample counts" in late.coverage
    assert "coverage" not in make().metrics().to_dict()  # a run that did not diverge


def test_no_reversal_gives_null_reversal_error_with_a_reason():
    N = 20
    r = make(N=N, qdot_ref=np.ones((N, 2)))
    m = r.metrics()
    assert m.reversal_max_error == [None, None] and "no reference velocity reversal" in m.null_reason
    assert r.summary(extra=("reversal_max_error",))["null_reason"] == m.null_reason


@pytest.mark.parametrize("settle", [5.0, 1e300, 0.1])
def test_settle_beyond_the_duration_is_refused(settle):
    with pytest.raises(ConfigError, match="settle = .* below the result's duration"):
        make().metrics(settle=settle)  # duration 0.1 s
    assert make().metrics(settle=0.05).settle == 0.05


def test_loading_a_non_npz_file_says_so_without_pickle_advice(tmp_path):
    hello = tmp_path / "x.npz"
    hello.write_text("hello\n")
    toml = tmp_path / "s.npz"
    toml.write_text('name = "x"\n[robot]\nname = "linear_motor"\n')
    for p in (hello, toml):
        with pytest.raises(FormatError) as info:
            Result.load(p)
        msg = str(info.value)
        assert "not an .npz archive" in msg and "pickle" not in msg and "\n" not in msg
    with pytest.raises(FormatError, match="not a regular file"):
        Result.load("/dev/zero")
    fifo = tmp_path / "f.npz"
    os.mkfifo(fifo)
    with pytest.raises(FormatError, match="not a regular file"):
        Result.load(fifo)  # would block forever if opened


def test_loading_a_result_with_non_finite_positions_is_refused(tmp_path):
    r = make()
    for k in ("q", "q_ref", "t"):
        bad = getattr(r, k).copy()
        bad[-1] = np.nan
        path = replace(r, **{k: bad}).save(tmp_path / f"{k}.npz")
        with pytest.raises(FormatError, match=f"{k} is not finite at sample 49"):
            Result.load(path)
    # a diverged run logs only its finite samples: it loads
    div = replace(r, diverged=DivergenceError(0.1, "j0", "non-finite"))
    assert Result.load(div.save(tmp_path / "d.npz")).diverged is not None


def test_a_large_meta_record_is_refused(tmp_path, monkeypatch):
    import tdcac_arm.result as result

    path = make().save(tmp_path / "r.npz")
    monkeypatch.setattr(result, "_META_MAX", 10)
    with pytest.raises(FormatError, match="__meta__ record is larger"):
        Result.load(path)


def test_saving_to_an_impossible_path_is_a_config_error_before_writing(tmp_path):
    r = make()
    with pytest.raises(ConfigError, match="NUL"):
        r.save(str(tmp_path / "x\x00y.npz"))
    with pytest.raises(ConfigError, match="is a folder"):
        r.save(tmp_path)
    assert list(tmp_path.iterdir()) == []  # no temp file left anywhere
