"""tdcac_arm.result: metrics computed by hand on a tiny synthetic Result, and the .npz file
(round trip bit for bit, reproducible bytes, typed errors)."""

import numpy as np
import pytest

from tdcac_arm import DivergenceError, FormatError, errors
from tdcac_arm.controllers import TDCAC
from tdcac_arm.result import FORMAT_VERSION, Result, summary_row
from tdcac_arm.scenario import load_scenario
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory

from helpers import PAPER

T = np.arange(11) / 10  # 0, 0.1, ..., 1.0 s
# joint 0: the reference velocity reverses once, at t = 0.5 s; joint 1: never
QDOT_REF = np.column_stack([[1.0] * 5 + [-1.0] * 6, [1.0] * 11])
E = np.column_stack([[5.0, -4.0, 3.0, 0.2, 0.5, -0.7, 0.2, 0.1, -0.3, 1.5, 0.4],
                     [-9.0, 0.0, 0.0, 1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]])
U = np.column_stack([[0.0, 1.0, 0.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.0], np.zeros(11)])
TAU = np.column_stack([np.full(11, 3.0), np.arange(11.0)])


def synthetic(diverged=None, signals=None) -> Result:
    q_ref = np.column_stack([np.sin(T), np.cos(T)])
    return Result(t=T, q=q_ref - E, qdot=np.zeros((11, 2)), q_ref=q_ref, qdot_ref=QDOT_REF,
                  command=2 * U, applied_command=U, applied_torque=TAU,
                  friction_torque=np.full((11, 2), -1.0), signals=signals or {},
                  joint_names=["a", "b"], metadata={"note": "synthetic", "n": [1, 2]},
                  diverged=diverged)


def test_stop_torque_defaults_to_zeros_and_older_files_read_as_zeros(tmp_path):
    """A file written before the hard stops (no stop_torque member) loads with zeros."""
    import zipfile

    r = synthetic()
    assert r.stop_torque.shape == (11, 2) and not r.stop_torque.any()
    new = r.save(tmp_path / "new.npz")
    old = tmp_path / "old.npz"
    with zipfile.ZipFile(new) as src, zipfile.ZipFile(old, "w") as dst:
        for name in src.namelist():
            if name != "stop_torque.npy":
                dst.writestr(name, src.read(name))
    back = Result.load(old)
    assert back.stop_torque.shape == (11, 2) and not back.stop_torque.any()
    assert back.friction_torque.tobytes() == r.friction_torque.tobytes()


def test_error_and_reversal_times():
    r = synthetic()
    np.testing.assert_allclose(r.error, E, atol=1e-15)
    rev = r.reversal_times()
    assert [list(x) for x in rev] == [[0.5], []]


def test_metrics_by_hand_after_settle():
    """settle = 0.25 s keeps samples 3..10 (t = 0.3 ... 1.0); the reversal window of 0.1 s
    around t = 0.5 holds samples 4, 5, 6."""
    m = synthetic().metrics(settle=0.25, window=0.1)
    assert m.joints == ["a", "b"] and m.settle == 0.25 and m.window == 0.1 and not m.diverged
    kept = E[3:]
    assert m.max_abs_error == pytest.approx([1.5, 2.0], abs=1e-12)  # the 5.0 and -9.0 came before
    assert m.rms_error == pytest.approx(np.sqrt((kept**2).mean(axis=0)), rel=1e-12)
    assert m.rms_error[1] == pytest.approx(np.sqrt((1 + 4 + 4) / 8), rel=1e-12)
    assert m.reversal_max_error[0] == pytest.approx(0.7, abs=1e-12)
    assert m.reversal_max_error[1] is None and "joint 'b'" in m.null_reason  # no reversal
    assert m.effort_rms == pytest.approx([3.0, np.sqrt((np.arange(3.0, 11.0) ** 2).mean())], rel=1e-12)
    # total variation of the applied command counts every sample, settled or not
    assert m.command_total_variation == pytest.approx([1 + 1 + 2 + 1 + 1, 0.0], abs=1e-12)


def test_metrics_without_settle_and_with_a_wider_window():
    m = synthetic().metrics()
    assert m.max_abs_error == pytest.approx([5.0, 9.0], abs=1e-12)
    assert m.rms_error[0] == pytest.approx(np.sqrt((E[:, 0] ** 2).mean()), rel=1e-12)
    wide = synthetic().metrics(window=0.25)  # samples 3..7 around t = 0.5
    assert wide.reversal_max_error[0] == pytest.approx(0.7, abs=1e-12)
    wider = synthetic().metrics(window=0.35)  # samples 2..8
    assert wider.reversal_max_error[0] == pytest.approx(3.0, abs=1e-12)
    late = synthetic().metrics(settle=0.55)  # the reversal window lies before the settle time
    assert late.reversal_max_error[0] == pytest.approx(0.2, abs=1e-12)  # sample 6 only
    everything = synthetic().metrics(settle=1.05)  # nothing after settle: every sample counts
    assert everything.max_abs_error == m.max_abs_error
    for settle in (1.1, 5.0, 1e300):  # at or beyond the duration (1.1 s): refused
        with pytest.raises(errors.ConfigError, match="settle .*below the result's duration"):
            synthetic().metrics(settle=settle)


def test_summary_rows():
    r = synthetic()
    row = r.summary(settle=0.25, extra=("reversal_max_error",))
    assert set(row) == {"max_abs_error", "rms_error", "reversal_max_error", "diverged",
                        "null_reason"}  # joint b has no reversal: null, with the reason
    assert row["reversal_max_error"][1] is None and "joint 'b'" in row["null_reason"]
    assert set(r.summary(settle=0.25)) == {"max_abs_error", "rms_error", "diverged"}
    assert row["diverged"] is False and row["max_abs_error"] == pytest.approx([1.5, 2.0])
    err = DivergenceError(0.7, "b", "|error| 2 > bound 1")
    bad = summary_row([1.0], [0.5], err)
    assert bad == {"max_abs_error": [1.0], "rms_error": [0.5], "diverged": True,
                   "divergence": str(err),
                   "divergence_detail": {"t": 0.7, "joint": "b", "reason": "|error| 2 > bound 1"}}
    assert "diverged at t = 0.7 s on joint 'b'" in bad["divergence"]
    assert synthetic(diverged=err).metrics().diverged


def test_save_load_round_trip_is_bit_identical(tmp_path, rng):
    signals = {"H_hat": rng.standard_normal((11, 2)), "eps_hat": rng.standard_normal((11, 2))}
    r = synthetic(diverged=DivergenceError(0.9, "a", "non-finite command or state"),
                  signals=signals)
    r = Result(**{**r.__dict__, "q": r.q + rng.standard_normal((11, 2)) * 1e-7,
                  "qdot": np.array([[np.nan, np.inf]] * 11),
                  "stop_torque": rng.standard_normal((11, 2))})
    back = Result.load(r.save(tmp_path / "r.npz"))
    for k in ("t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command",
              "applied_torque", "friction_torque", "stop_torque"):
        a, b = getattr(r, k), getattr(back, k)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), k
    assert sorted(back.signals) == ["H_hat", "eps_hat"]
    for k, v in signals.items():
        assert back.signals[k].tobytes() == v.tobytes()
    assert back.joint_names == ["a", "b"] and back.metadata == r.metadata
    d = back.diverged
    assert (d.t, d.joint, d.reason) == (0.9, "a", "non-finite command or state")
    assert Result.load(synthetic().save(tmp_path / "ok.npz")).diverged is None


def test_same_result_gives_the_same_file_bytes(tmp_path):
    a = synthetic().save(tmp_path / "a.npz").read_bytes()
    b = synthetic().save(tmp_path / "b.npz").read_bytes()
    assert a == b and FORMAT_VERSION >= 1


def test_load_errors_are_format_errors(tmp_path):
    with pytest.raises(FormatError, match="does not exist"):
        Result.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(FormatError, match="not a tdcac_arm result"):
        Result.load(tmp_path / "other.npz")


def test_result_roundtrip_and_metrics(tmp_path, motor):
    from tdcac_arm.result import Result

    traj = load_trajectory("paper_decaying_sine", 1)
    r = simulate(motor, TDCAC(1, mbar=0.3, gamma=300.0, **PAPER), traj, 2.0, seed=3)
    path = r.save(tmp_path / "r.npz")
    back = Result.load(path)
    np.testing.assert_array_equal(back.q, r.q)
    np.testing.assert_array_equal(back.eps_hat, r.eps_hat)
    assert back.metadata["options"]["seed"] == 3
    m = r.metrics()
    assert m.max_abs_error[0] == pytest.approx(np.abs(r.error).max())
    assert len(r.reversal_times()[0]) >= 1
    assert m.reversal_max_error[0] <= m.max_abs_error[0]


def test_same_seed_gives_bit_identical_result_file(tmp_path):
    import hashlib

    sc = load_scenario("paper_linear_motor", {"duration": 0.5, "sensor": {"noise_std": 1e-6}})
    digests = []
    for i in range(2):
        p = sc.run("tdcac").save(tmp_path / f"r{i}.npz")
        digests.append(hashlib.sha256(p.read_bytes()).hexdigest())
    assert digests[0] == digests[1]
    other = load_scenario("paper_linear_motor", {"duration": 0.5, "seed": 1,
                                                 "sensor": {"noise_std": 1e-6}})
    p = other.run("tdcac").save(tmp_path / "r2.npz")
    assert hashlib.sha256(p.read_bytes()).hexdigest() != digests[0]


# ------------------------------------------------- files that are not results: one line
def _bad_files(tmp_path):
    good = synthetic().save(tmp_path / "good.npz").read_bytes()
    import io
    import json
    import zipfile

    def with_meta(meta):
        buf = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(good)) as src, zipfile.ZipFile(buf, "w") as dst:
            for name in src.namelist():
                if name != "__meta__.npy":
                    dst.writestr(name, src.read(name))
            arr = io.BytesIO()
            np.lib.format.write_array(arr, np.array(json.dumps(meta)))
            dst.writestr("__meta__.npy", arr.getvalue())
        return buf.getvalue()

    meta = {"format_version": 1, "joint_names": ["a", "b"], "metadata": {}, "signals": []}
    short_q = io.BytesIO()
    np.savez(short_q, **{k: np.zeros((3, 2)) for k in ("q", "qdot", "q_ref", "qdot_ref",
                                                       "command", "applied_command",
                                                       "applied_torque", "friction_torque")},
             t=np.zeros(4), __meta__=np.array(json.dumps(meta)))
    npy = io.BytesIO()
    np.save(npy, np.zeros(3))
    return {"empty": b"", "truncated": good[: len(good) // 2], "garbage": b"PK\x03\x04" + b"x" * 50,
            "npy": npy.getvalue(), "meta_list": with_meta([1, 2]),
            "meta_no_joints": with_meta({"format_version": 1}),
            "meta_bad_divergence": with_meta({**meta, "diverged": {"t": "soon"}}),
            "meta_bad_signals": with_meta({**meta, "signals": "H_hat"}),
            "shapes": short_q.getvalue(), "text": b"hello"}


@pytest.mark.parametrize("case", ["empty", "truncated", "garbage", "npy", "meta_list",
                                  "meta_no_joints", "meta_bad_divergence", "meta_bad_signals",
                                  "shapes", "text"])
def test_load_of_a_broken_or_foreign_file_is_one_format_error(tmp_path, case):
    p = tmp_path / "r.npz"
    p.write_bytes(_bad_files(tmp_path)[case])
    with pytest.raises(FormatError) as info:
        Result.load(p)
    msg = str(info.value)
    assert msg.startswith(f"result file {str(p)!r}") and "\n" not in msg
    with pytest.raises(FormatError, match="is a folder"):
        Result.load(tmp_path)


# ------------------------------------------------------------- metrics arguments
@pytest.mark.parametrize("kw", [dict(settle=float("nan")), dict(settle=-1.0),
                                dict(settle=float("inf")), dict(settle=True),
                                dict(settle="1"), dict(window=0.0), dict(window=float("nan"))])
def test_metrics_arguments_are_checked(kw):
    from tdcac_arm import ConfigError

    with pytest.raises(ConfigError) as info:
        synthetic().metrics(**kw)
    assert info.value.field == next(iter(kw))


def test_a_run_diverged_at_t0_has_null_metrics_with_a_reason():
    """Before the first sample there is nothing to measure: None per joint, never NaN."""
    empty = Result(**{k: getattr(synthetic(), k)[:0] for k in (
        "t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
        "friction_torque")}, joint_names=["a", "b"],
        diverged=DivergenceError(0.0, "a", "non-finite command or state"))
    m = empty.metrics(settle=0.5)
    assert m.max_abs_error == [None, None] and m.command_total_variation == [None, None]
    assert m.diverged and "diverged at t = 0 s" in m.null_reason
    assert m.to_dict()["null_reason"] == m.null_reason
    assert synthetic().metrics().to_dict()["null_reason"].startswith(  # b never reverses
        "reversal_max_error is null for joint 'b'")
    row = empty.summary()
    assert row["max_abs_error"] == [None, None] and row["null_reason"] == m.null_reason
    assert row["divergence_detail"] == {"t": 0.0, "joint": "a",
                                        "reason": "non-finite command or state"}


# ------------------------------------------------------------------ Jupyter display
def _cells(page: str) -> list[list[str]]:
    """The table's rows (header first) as lists of cell texts, parsed like a browser."""
    from html.parser import HTMLParser

    rows: list[list[str]] = []
    inside = [False]

    class P(HTMLParser):
        def handle_starttag(self, tag, attrs):
            if tag == "tr":
                rows.append([])
            elif tag in ("td", "th"):
                rows[-1].append("")
                inside[0] = True

        def handle_endtag(self, tag):
            if tag in ("td", "th"):
                inside[0] = False

        def handle_data(self, d):
            if inside[0]:
                rows[-1][-1] += d

    P().feed(page)
    return rows


def test_result_html_table_units_by_joint_kind():
    r = synthetic()
    r.metadata.update(controller={"name": "tdcac"}, duration=1.0, scenario="s",
                      robot={"name": "two", "joint_types": ["revolute", "prismatic"]})
    page = r._repr_html_()
    assert "controller <b>tdcac</b>" in page and "robot <b>two</b>" in page
    assert "scenario <b>s</b>" in page and "duration <b>1 s</b>" in page
    assert "samples <b>11</b>" in page and "diverged" not in page
    # joint a: max |e| 5 rad = 5000 mrad; RMS over all 11 samples; joint b in mm
    rms = np.sqrt((E**2).mean(axis=0)) * 1e3
    assert _cells(page) == [["joint", "kind", "max |e|", "RMS e"],
                            ["a", "revolute", "5000 mrad", f"{rms[0]:.4g} mrad"],
                            ["b", "prismatic", "9000 mm", f"{rms[1]:.4g} mm"]]


def test_result_html_defaults_escaping_and_divergence():
    r = synthetic(diverged=DivergenceError(0.9, "a<b>", "|error| 2 > bound 1 & \"x\""))
    r.metadata["controller"] = {"name": "<script>alert('x')</script>"}
    page = r._repr_html_()
    assert "<script>" not in page and "&lt;script&gt;alert(&#x27;x&#x27;)" in page
    assert "robot <b>?</b>" in page and "duration <b>1 s</b>" in page  # from t
    assert "diverged at t = 0.9 s, joint a&lt;b&gt;: |error| 2 &gt; bound 1 &amp; &quot;x&quot;" \
        in page
    assert [row[1:2] for row in _cells(page)[1:]] == [["revolute"], ["revolute"]]  # no record
    assert page.isascii()  # non-ASCII (N·m) as character references
    # no sample: n/a, and the reason
    empty = Result(**{k: getattr(r, k)[:0] for k in (
        "t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
        "friction_torque")}, joint_names=["a", "b"],
        diverged=DivergenceError(0.0, "a", "non-finite command or state"))
    page = empty._repr_html_()
    assert _cells(page)[1] == ["a", "revolute", "n/a", "n/a"]
    assert "duration <b>?</b>" in page and "no sample" in page and "diverged at t = 0 s" in page


def test_metrics_html_table():
    m = synthetic().metrics(settle=0.25)
    page = m._repr_html_()
    rows = _cells(page)
    assert rows[0] == ["joint", "max |e|", "RMS e", "max |e| near reversals", "RMS effort",
                       "command TV"]
    assert rows[1][0] == "a" and rows[1][1] == f"{m.max_abs_error[0]:.4g}"
    assert rows[2][5] == "0" and "after t = 0.25 s" in page and page.isascii()
    empty = Result(**{k: getattr(synthetic(), k)[:0] for k in (
        "t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
        "friction_torque")}, joint_names=["a", "b"]).metrics()
    assert _cells(empty._repr_html_())[1][1:] == ["n/a"] * 5
    assert "no sample" in empty._repr_html_()
