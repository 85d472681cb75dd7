"""The animation of several controllers: one page, a controller selector, and the tracking
error made visible (a magnified error ghost and an error-coloured tool path, labelled with
their scale). test_viz.py covers the page itself (offline, no orphan server, broken
meshes, the live viewer's clean-up)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pinocchio as pin
import pytest

from helpers import animation_tracks, scene_commands
from tdcac_arm import ConfigError
from tdcac_arm.scenario import load_scenario
from tdcac_arm.viz import export_animation_html, serve_live
from tdcac_arm.viz.error_view import (ERROR_COLORMAP, MAX_ERROR_MAGNIFICATION,
                                      PRISMATIC_ERROR_TARGET, REVOLUTE_ERROR_TARGET,
                                      auto_error_magnification, auto_prismatic_scale,
                                      display_configurations, error_colors, error_magnitude,
                                      error_unit, magnified_error_configurations)
from tdcac_arm.viz.frames import as_runs, node_keys, sample_runs


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def motor_runs():
    """The paper's linear motor, 0.5 s: TDC (errors ~0.3 mm) and TDCAC (~7 um)."""
    sc = load_scenario("paper_linear_motor", {"duration": 0.5})
    return sc.robot, {name: sc.run(name) for name in ("tdc", "tdcac")}


@pytest.fixture(scope="module")
def ur5_runs():
    """The UR5 of ur5_reversals, 0.2 s: TDC and PID (errors of 1 and 10 mrad)."""
    sc = load_scenario("ur5_reversals", {"duration": 0.2, "settle": 0})
    return sc.robot, {name: sc.run(name) for name in ("tdc", "pid")}


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    return tmp_path_factory.mktemp("animation")


@pytest.fixture(scope="module")
def motor_page(motor_runs, pages):
    robot, runs = motor_runs
    return export_animation_html(robot, runs, pages / "motor.html")


@pytest.fixture(scope="module")
def ur5_page(ur5_runs, pages):
    robot, runs = ur5_runs
    return export_animation_html(robot, runs, pages / "ur5.html")


# --------------------------------------------------------------------------- helpers


def caption_of(page: str) -> str:
    return re.search(r'<div id="tdcac-caption"[^>]*>(.*?)</div>', page, re.S).group(1)


def text_of(html: str) -> str:
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))


def frames_of(robot, runs, fps=30.0, max_frames=600):
    times, frames, _ = sample_runs(list(runs.values()), robot.n, fps, max_frames)
    return times, dict(zip(runs, frames))


# --------------------------------------------------------------------------- the page
def test_a_dict_of_runs_gives_one_page_with_a_selector(motor_runs, motor_page):
    robot, runs = motor_runs
    page = motor_page.read_text(encoding="utf-8")
    assert "<title>linear_motor - tdc, tdcac</title>" in page
    caption = caption_of(page)
    options = re.findall(r'<option value="([^"]+)">([^<]*)</option>', caption)
    assert [v for v, _ in options] == ["tdc", "tdcac"]
    # each option gives the controller's own largest error, in mm (a prismatic joint)
    for (_, label), run in zip(options, runs.values()):
        assert re.search(rf"\(max \|error\| {np.abs(run.error).max() * 1e3:.3g} mm\)", label), label
    tracks = animation_tracks(page)
    for name in ("tdc", "tdcac"):
        assert f"/meshcat/controllers/{name}/robot/visuals/mover_0" in tracks
        assert f"/meshcat/controllers/{name}/error/visuals/mover_0" in tracks
    # one reference for both (one scenario), the rail (fixed) drawn by each robot only
    assert "/meshcat/reference/visuals/mover_0" in tracks
    assert not [p for p in tracks if p.endswith("rail_0") and "/robot/" not in p]
    # the first controller is shown, the others hidden until selected
    hidden = [c["path"] for c in scene_commands(page)
              if c["type"] == "set_property" and c["property"] == "visible" and c["value"] is False]
    assert "/meshcat/controllers/tdcac" in hidden and "/meshcat/controllers/tdc" not in hidden
    # the page script knows every group it switches
    assert '["controllers", "tdc"]' in page and '["controllers", "tdcac"]' in page


def test_the_caption_states_the_magnification_and_the_error_scale(motor_runs, motor_page):
    robot, runs = motor_runs
    caption = caption_of(motor_page.read_text(encoding="utf-8"))
    text = text_of(caption)
    times, frames = frames_of(robot, runs)
    s = auto_prismatic_scale(robot, *(a for f in frames.values() for a in f))
    k = auto_error_magnification(robot, [r.q - r.q_ref for r in runs.values()], s)
    assert k > 1
    assert f"error magnified {k:g}× (q_ref + {k:g} (q - q_ref)" in text
    assert f"prismatic joints {k * s:g}× as shown" in text  # on top of the prismatic scale
    assert f"prismatic motion shown x{s:g}" in text
    # the colour bar: its colours, from 0 to the largest error, in mm
    assert 'id="tdcac-colorbar"' in caption
    assert "#ffffb2" in caption and "#bd0026" in caption
    top = max(np.abs(r.error).max() for r in runs.values()) * 1e3
    assert re.search(rf"colour = largest joint \|error\| 0 {top:.3g} mm", text), text
    assert "mrad" not in text
    assert re.search(r'data-tdcac-show="error" checked>error ×' + re.escape(f"{k:g}"), caption)


def test_ur5_errors_are_labelled_in_mrad(ur5_runs, ur5_page):
    robot, runs = ur5_runs
    page = ur5_page.read_text(encoding="utf-8")
    text = text_of(caption_of(page))
    k = auto_error_magnification(robot, [r.q - r.q_ref for r in runs.values()])
    largest = max(np.abs(r.error).max() for r in runs.values())
    assert 0.08 <= k * largest <= REVOLUTE_ERROR_TARGET  # shown as a visible angle
    assert f"error magnified {k:g}×" in text and "as shown" not in text
    assert re.search(rf"0 {largest * 1e3:.3g} mrad", text)
    assert "mm" not in text
    assert "tdc (max |error|" in text and "pid (max |error|" in text
    assert "path of frame tool0 on the error ghost" in text


def test_the_error_ghost_is_the_magnified_error(motor_runs, motor_page):
    """The ghost's mover (prismatic, home 0) is at s (q_ref + k (q - q_ref)) in every frame."""
    robot, runs = motor_runs
    tracks = animation_tracks(motor_page.read_text(encoding="utf-8"))
    times, frames = frames_of(robot, runs)
    s = auto_prismatic_scale(robot, *(a for f in frames.values() for a in f))
    k = auto_error_magnification(robot, [r.q - r.q_ref for r in runs.values()], s)
    for name, (q, q_ref) in frames.items():
        ghost = np.array(tracks[f"/meshcat/controllers/{name}/error/visuals/mover_0"][".position"])[:, 0]
        robot_x = np.array(tracks[f"/meshcat/controllers/{name}/robot/visuals/mover_0"][".position"])[:, 0]
        np.testing.assert_allclose(ghost, s * (q_ref[:, 0] + k * (q[:, 0] - q_ref[:, 0])), atol=1e-6)
        np.testing.assert_allclose(robot_x, s * q[:, 0], atol=1e-6)
    # TDC's error is visible: its ghost is up to PRISMATIC_ERROR_TARGET (as shown) off
    q, q_ref = frames["tdc"]
    off = s * k * np.abs(q - q_ref).max()
    assert 0.4 * PRISMATIC_ERROR_TARGET <= off <= PRISMATIC_ERROR_TARGET


def test_the_ur5_error_ghost_follows_the_magnified_configuration(ur5_runs, ur5_page):
    robot, runs = ur5_runs
    tracks = animation_tracks(ur5_page.read_text(encoding="utf-8"))
    times, frames = frames_of(robot, runs)
    k = auto_error_magnification(robot, [r.q - r.q_ref for r in runs.values()])
    model, geom = robot.model, robot.visual_model()
    data, gdata = model.createData(), pin.GeometryData(geom)
    gid = geom.getGeometryId("wrist_3_link_0")
    q, q_ref = frames["pid"]
    ghost = np.array(tracks["/meshcat/controllers/pid/error/visuals/wrist_3_link_0"][".position"])
    actual = np.array(tracks["/meshcat/controllers/pid/robot/visuals/wrist_3_link_0"][".position"])
    for f in (0, len(times) // 2, len(times) - 1):
        qe = q_ref[f] + k * (q[f] - q_ref[f])
        pin.forwardKinematics(model, data, qe)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        np.testing.assert_allclose(ghost[f], gdata.oMg[gid].translation, atol=1e-6)
    assert np.abs(ghost - actual).max() > 0.01  # m: the magnified error shows


def test_a_single_result_still_works(motor_runs, pages):
    robot, runs = motor_runs
    page = export_animation_html(robot, runs["tdc"], pages / "single.html").read_text(encoding="utf-8")
    assert "<title>linear_motor - tdc</title>" in page
    caption = caption_of(page)
    assert "<select" not in caption  # nothing to choose
    text = text_of(caption)
    assert f"max |error| {np.abs(runs['tdc'].error).max() * 1e3:.3g} mm" in text
    assert "error magnified" in text
    tracks = animation_tracks(page)
    assert {"/meshcat/controllers/tdc/robot/visuals/mover_0",
            "/meshcat/controllers/tdc/error/visuals/mover_0",
            "/meshcat/reference/visuals/mover_0"} <= set(tracks)


def test_the_export_is_deterministic_and_bounded(motor_runs, pages):
    robot, runs = motor_runs
    a = export_animation_html(robot, runs, pages / "a.html", max_frames=5).read_bytes()
    b = export_animation_html(robot, runs, pages / "b.html", max_frames=5).read_bytes()
    assert a == b
    tracks = animation_tracks(a.decode("utf-8"))
    assert {len(t[".position"]) for t in tracks.values()} == {5}


def test_magnification_and_no_error_options(motor_runs, pages):
    robot, runs = motor_runs
    page = export_animation_html(robot, runs, pages / "k.html", error_magnification=50,
                                 prismatic_scale=1).read_text(encoding="utf-8")
    assert "error magnified 50× (q_ref + 50 (q - q_ref))" in text_of(caption_of(page))
    tracks = animation_tracks(page)
    times, frames = frames_of(robot, runs)
    q, q_ref = frames["tdc"]
    x = np.array(tracks["/meshcat/controllers/tdc/error/visuals/mover_0"][".position"])[:, 0]
    np.testing.assert_allclose(x, q_ref[:, 0] + 50 * (q[:, 0] - q_ref[:, 0]), atol=1e-6)
    page = export_animation_html(robot, runs, pages / "plain.html",
                                 show_error=False).read_text(encoding="utf-8")
    assert not [p for p in animation_tracks(page) if "/error/" in p]
    assert "magnified" not in caption_of(page) and "tdcac-colorbar" not in page


def test_runs_without_samples_or_with_other_references(motor_runs, pages):
    robot, runs = motor_runs
    tdc = runs["tdc"]
    empty = dataclasses.replace(tdc, q=np.full_like(tdc.q, np.nan))
    with pytest.warns(UserWarning, match="'broken'.*leaves it out"):
        page = export_animation_html(robot, {"tdc": tdc, "broken": empty},
                                     pages / "skip.html").read_text(encoding="utf-8")
    assert "not shown (no finite sample): broken" in caption_of(page)
    assert not [p for p in animation_tracks(page) if "broken" in p]
    with pytest.raises(ConfigError, match="no finite sample"):
        export_animation_html(robot, {"broken": empty}, pages / "none.html")
    # references that differ: each run gets its own reference ghost, in its group
    moved = dataclasses.replace(tdc, q_ref=tdc.q_ref + 0.002, q=tdc.q + 0.002)
    page = export_animation_html(robot, {"a": tdc, "b/c": moved},
                                 pages / "refs.html").read_text(encoding="utf-8")
    tracks = animation_tracks(page)
    assert "/meshcat/controllers/a/reference/visuals/mover_0" in tracks
    assert "/meshcat/controllers/b_c/reference/visuals/mover_0" in tracks
    assert "/meshcat/reference/visuals/mover_0" not in tracks
    assert '<option value="b_c">b/c (max' in caption_of(page)


# --------------------------------------------------------------------------- the functions
def test_magnified_error_configurations():
    q_ref = np.array([[0.1, -0.2], [0.3, 0.0]])
    q = q_ref + np.array([[1e-3, -2e-3], [0.0, 5e-4]])
    k = 20.0
    np.testing.assert_allclose(magnified_error_configurations(q, q_ref, k), q_ref + k * (q - q_ref))
    np.testing.assert_allclose(magnified_error_configurations(q, q_ref, 1.0), q)
    np.testing.assert_allclose(magnified_error_configurations(q[0], q_ref[0], k),
                               [0.1 + 0.02, -0.2 - 0.04])
    np.testing.assert_allclose(error_magnitude(q, q_ref), [2e-3, 5e-4])


def test_the_displayed_ghost_adds_the_prismatic_scale(motor):
    q_ref, q = np.array([[0.004]]), np.array([[0.0041]])
    shown = display_configurations(motor, magnified_error_configurations(q, q_ref, 10.0), 5.0)
    np.testing.assert_allclose(shown, [[5.0 * (0.004 + 10.0 * 0.0001)]])


def test_auto_error_magnification(motor, ur5_runs):
    robot, runs = ur5_runs
    e = np.zeros((3, 6))
    e[1, 4] = 4e-3  # 4 mrad -> 0.2 / 4e-3 = 50
    assert auto_error_magnification(robot, [e]) == 50.0
    e[2, 0] = -9e-3  # the largest error sets it: 22.2 -> 20
    assert auto_error_magnification(robot, [e]) == 20.0
    assert auto_error_magnification(robot, [e, 10 * e]) == 2.0  # one k for all runs
    assert auto_error_magnification(robot, [np.zeros((4, 6))]) == 1.0  # nothing to magnify
    assert auto_error_magnification(robot, [np.full((2, 6), 0.5)]) == 1.0  # visible already
    assert auto_error_magnification(robot, [np.full((2, 6), 1e-9)]) == MAX_ERROR_MAGNIFICATION
    assert auto_error_magnification(robot, [np.full((2, 6), np.nan)]) == 1.0
    # prismatic: 0.3 mm shown x5 -> 0.02 / 1.5e-3 = 13.3 -> 10
    assert auto_error_magnification(motor, [np.array([[3e-4]])], 5.0) == 10.0
    assert auto_error_magnification(motor, [np.array([[3e-4]])], 1.0) == 50.0


def test_error_units_and_colours(motor, ur5_runs):
    robot, _ = ur5_runs
    assert error_unit(robot) == ("mrad", 1e3)
    assert error_unit(motor) == ("mm", 1e3)
    c = error_colors(np.array([0.0, 0.5, 1.0, 3.0, np.nan]), 1.0)
    assert c.shape == (5, 3) and c.dtype == np.float32
    np.testing.assert_allclose(c[0], ERROR_COLORMAP[0], atol=1e-6)
    np.testing.assert_allclose(c[2], ERROR_COLORMAP[-1], atol=1e-6)
    np.testing.assert_allclose(c[3], ERROR_COLORMAP[-1], atol=1e-6)  # clipped at the top
    np.testing.assert_allclose(c[1], ERROR_COLORMAP[2], atol=1e-6)
    np.testing.assert_allclose(error_colors(np.array([1.0]), 0.0)[0], ERROR_COLORMAP[0], atol=1e-6)


def test_runs_and_node_keys(motor_runs):
    _, runs = motor_runs
    assert list(as_runs(runs["tdcac"])) == ["tdcac"]  # named by its metadata
    assert list(as_runs(runs)) == ["tdc", "tdcac"]
    bare = dataclasses.replace(runs["tdc"], metadata={})
    assert list(as_runs(bare)) == ["result"]
    with pytest.raises(ConfigError):
        as_runs({})
    assert node_keys(["tdc", "a b", "a/b", "", "x.y-z"]) == ["tdc", "a_b", "a_b_2", "_", "x.y-z"]


def test_runs_share_one_time_line(motor_runs):
    robot, runs = motor_runs
    short = dataclasses.replace(runs["tdc"], **{f: getattr(runs["tdc"], f)[:200] for f in ("t", "q", "q_ref")})
    times, frames, duration = sample_runs([short, runs["tdcac"]], 1, 30.0, 600)
    assert duration == pytest.approx(runs["tdcac"].t[-1] - runs["tdcac"].t[0])
    q_short = frames[0][0]
    assert len(q_short) == len(times)
    np.testing.assert_allclose(q_short[times > short.t[-1] - short.t[0]], short.q[-1, 0])  # held


def test_serve_live_takes_a_dict(motor_runs, capsys):
    robot, runs = motor_runs
    url = serve_live(robot, runs, controller="tdcac", realtime=100.0, wait_for_browser=False,
                     hold=False)
    out = capsys.readouterr().out
    assert url in out
    assert "live view of controller tdcac (also run: tdc" in out
    assert "error magnified" in out and " mm" in out


# --------------------------------------------------------------------------- headless browser
def test_browser_switches_controllers(motor_runs, pages, tmp_path):
    """The selector in the page really shows one controller at a time."""
    from test_viz import chromium, orange_mask, screenshots

    exe = chromium()
    if exe is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    robot, runs = motor_runs
    tdc = runs["tdc"]
    shifted = dataclasses.replace(tdc, q=tdc.q + 0.004)  # another controller, 4 mm off
    page = export_animation_html(robot, {"near": tdc, "far": shifted}, pages / "browser.html",
                                 prismatic_scale=5.0)
    t = 0.25
    shots = screenshots(exe, {
        "near": page.as_uri() + f"#t={t}&hide=reference,error",
        "far": page.as_uri() + f"#controller=far&t={t}&hide=reference,error",
        "ghost": page.as_uri() + f"#controller=far&t={t}&hide=robot,reference",
    }, tmp_path)
    near, far = orange_mask(shots["near"]), orange_mask(shots["far"])
    if near.sum() < 3000:
        pytest.skip("this chromium rendered no scene (no WebGL?)")
    assert far.sum() > 3000
    assert 0.7 < far.sum() / near.sum() < 1.4  # one mover each, not two
    assert np.nonzero(far)[1].mean() - np.nonzero(near)[1].mean() > 5  # pixels: 20 mm shown
    img = shots["ghost"][170:]  # below the caption (its colour bar has orange in it)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    magenta = (r - g > 0.15) & (b - g > 0.2)
    assert magenta.sum() > 1000  # the error ghost is drawn (its meshes cloned in the page)
    assert not orange_mask(img).any()  # and the robots are hidden
