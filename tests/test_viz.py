"""Meshcat views: the offline animation HTML (its content, and a real headless-browser
render of it) and the live viewer's streaming loop."""

from __future__ import annotations

import contextlib
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from helpers import animation_tracks, scene_commands
from tdcac_arm import ConfigError, Robot
from tdcac_arm.controllers import TDCAC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine, load_trajectory
from tdcac_arm.tuning import suggest_mbar
from tdcac_arm.viz import export_animation_html, serve_live
from tdcac_arm.viz.error_view import auto_prismatic_scale, display_configurations
from tdcac_arm.viz.frames import sample_frames

ORANGE = (0.95, 0.5, 0.1)  # the linear motor's mover, robots/linear_motor.urdf


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def motor_run(motor):
    return simulate(motor, TDCAC(1, mbar=0.3, gamma=300.0),
                    load_trajectory("paper_decaying_sine", 1), 2.0)


@pytest.fixture(scope="module")
def ur5():
    """The bundled UR5 (robots/ur5.toml: armature, friction, home pose)."""
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def ur5_run(ur5):
    mb, _ = suggest_mbar(ur5, samples=50)
    return simulate(ur5, TDCAC(6, mbar=mb, gamma=100.0),
                    DecayingSine.create(6, 0.3, 0.25, ur5.home), 1.0)


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("viz")


@pytest.fixture(scope="module")
def motor_html(motor, motor_run, out_dir):
    return export_animation_html(motor, motor_run, out_dir / "sub" / "motor.html")


@pytest.fixture(scope="module")
def ur5_html(ur5, ur5_run, out_dir):
    return export_animation_html(ur5, ur5_run, out_dir / "ur5.html")


# --------------------------------------------------------------------------- helpers
def meshcat_children() -> list[int]:
    """Meshcat server processes that are children of this test process (Linux /proc)."""
    found = []
    me = str(os.getpid())
    for d in Path("/proc").glob("[0-9]*"):
        try:
            stat = (d / "stat").read_text()
            ppid = stat.rsplit(")", 1)[1].split()[1]
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError):
            continue
        if ppid == me and "meshcat.servers" in cmd:
            found.append(int(d.name))
    return found


# --------------------------------------------------------------------------- the HTML file
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_export_leaves_no_server_running(motor_html, ur5_html):
    assert meshcat_children() == []


def check_page(path: Path, min_bytes: int) -> str:
    assert path.is_file()
    page = path.read_text(encoding="utf-8")
    assert len(page) > min_bytes
    assert page.lstrip().startswith("<!DOCTYPE html>")
    assert "new MeshCat.Viewer" in page  # meshcat's viewer JavaScript is inlined
    # offline: every scene command is inlined and decoded in order, nothing is fetched
    assert 'fetch("data:' not in page
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", page)
    urls = set(re.findall(r"https?://[^\s\"')<>]+", page))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    assert not list(path.parent.glob(f".{path.name}.*"))  # no temp file left behind
    return page


def test_motor_html(motor, motor_run, motor_html):
    page = check_page(motor_html, 500_000)
    assert "<title>linear_motor - tdcac</title>" in page
    assert "prismatic motion shown x5" in page
    tracks = animation_tracks(page)
    mover = tracks["/meshcat/controllers/tdcac/robot/visuals/mover_0"]
    ghost = tracks["/meshcat/reference/visuals/mover_0"]
    assert "/meshcat/reference/visuals/rail_0" not in tracks  # fixed parts: no ghost
    # 2 s at 30 fps: frames at 0, 1/30, ... up to the last sample (t = 1.999 s)
    assert len(mover[".position"]) == len(ghost[".position"]) == 60
    x = np.array(mover[".position"])[:, 0]
    # the mover's displayed displacement is the simulated one times the prismatic scale
    times = np.arange(60) / 30
    q = np.interp(times, motor_run.t, motor_run.q[:, 0])
    np.testing.assert_allclose(x, 5.0 * q, atol=1e-6)
    assert np.ptp(x) > 0.03
    xr = np.array(ghost[".position"])[:, 0]
    np.testing.assert_allclose(xr, 5.0 * np.interp(times, motor_run.t, motor_run.q_ref[:, 0]),
                               atol=1e-6)


def test_ur5_html(ur5, ur5_run, ur5_html):
    page = check_page(ur5_html, 2_000_000)
    assert "reference path of frame tool0" in page
    tracks = animation_tracks(page)
    robot = sorted(p for p in tracks if p.startswith("/meshcat/controllers/tdcac/robot/visuals/"))
    ghost = sorted(p for p in tracks if p.startswith("/meshcat/reference/visuals/"))
    error = sorted(p for p in tracks if p.startswith("/meshcat/controllers/tdcac/error/visuals/"))
    assert len(robot) == 7 and len(ghost) == len(error) == 6  # the ghosts have no base link
    wrist = np.array(tracks["/meshcat/controllers/tdcac/robot/visuals/wrist_3_link_0"][".position"])
    assert wrist.shape == (30, 3)
    assert np.ptp(wrist, axis=0).max() > 0.02  # the arm moves
    # each mesh is stored once: the ghost clones the robot's meshes in the page
    objects = [c for c in scene_commands(page) if c.get("type") == "set_object"]
    assert not [c for c in objects if "/visuals/" in c["path"]
                and not c["path"].startswith("/meshcat/controllers/tdcac/robot/visuals")]
    assert sum(1 for c in objects if c["path"].startswith("/meshcat/controllers/tdcac/robot/visuals")) == 7


def test_export_options(motor, motor_run, out_dir):
    p = export_animation_html(motor, motor_run, out_dir / "plain.html", fps=10,
                              show_reference=False, show_error=False, max_frames=8,
                              prismatic_scale=1.0)
    page = p.read_text(encoding="utf-8")
    tracks = animation_tracks(page)
    assert set(tracks) == {"/meshcat/controllers/tdcac/robot/visuals/rail_0",
                           "/meshcat/controllers/tdcac/robot/visuals/mover_0"}
    x = np.array(tracks["/meshcat/controllers/tdcac/robot/visuals/mover_0"][".position"])[:, 0]
    assert len(x) == 8  # capped: 20 frames at 10 fps would be needed
    assert x.max() == pytest.approx(motor_run.q.max(), abs=2e-4)  # true scale
    caption = re.search(r'<div id="tdcac-caption"[^>]*>(.*?)</div>', page, re.S).group(1)
    assert "linear_motor" in caption
    assert "prismatic motion shown" not in caption and "reference" not in caption
    assert "magnified" not in caption and "tdcac-colorbar" not in caption  # show_error=False
    assert "tdcac-controller" not in caption  # one run: no selector


def test_frame_sampling_and_scaling(motor, motor_run):
    times, q, q_ref, duration = sample_frames(motor_run, 1, 30.0, 600)
    assert duration == pytest.approx(motor_run.t[-1] - motor_run.t[0])
    np.testing.assert_allclose(np.diff(times), 1 / 30)
    times, *_ = sample_frames(motor_run, 1, 1000.0, 50)
    assert len(times) == 50 and times[-1] == pytest.approx(duration)
    assert auto_prismatic_scale(motor, motor_run.q) == 5.0  # 8 mm of a 150 mm half-range
    assert auto_prismatic_scale(motor, np.array([[0.1]])) == 1.0
    assert auto_prismatic_scale(motor, np.zeros((3, 1))) == 1.0
    np.testing.assert_allclose(display_configurations(motor, np.array([[0.01]]), 5.0), [[0.05]])


def test_revolute_joints_are_never_scaled(ur5, ur5_run):
    assert auto_prismatic_scale(ur5, ur5_run.q) == 1.0
    q = ur5_run.q[:3]
    np.testing.assert_array_equal(display_configurations(ur5, q, 5.0), q)


def test_bad_arguments(motor, motor_run, ur5_run, tmp_path):
    with pytest.raises(ConfigError, match="fps"):
        export_animation_html(motor, motor_run, tmp_path / "x.html", fps=0)
    with pytest.raises(ConfigError, match="joint"):
        export_animation_html(motor, ur5_run, tmp_path / "x.html")
    with pytest.raises(ConfigError, match="realtime"):
        serve_live(motor, motor_run, realtime=0)
    with pytest.raises(ConfigError, match="error_magnification"):
        export_animation_html(motor, motor_run, tmp_path / "x.html", error_magnification=0)
    with pytest.raises(ConfigError, match="at least one result"):
        export_animation_html(motor, {}, tmp_path / "x.html")
    with pytest.raises(ConfigError, match="controller"):
        serve_live(motor, {"a": motor_run}, controller="b", wait_for_browser=False, hold=False)
    assert not (tmp_path / "x.html").exists()


# --------------------------------------------------------------------------- no orphans
# A process that exports animations on request (one line on stdin, one export) and goes
# on after an interrupted one: the test interrupts exports at random instants.
EXPORTER = """
import sys
from tdcac_arm import Robot
from tdcac_arm.controllers import TDC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory
from tdcac_arm.viz.animation import export_animation_html
motor = Robot.load("linear_motor")
run = simulate(motor, TDC(1, mbar=0.3), load_trajectory("paper_decaying_sine", 1), 0.2)
print("ready", flush=True)
try:
    while sys.stdin.readline():
        print("go", flush=True)
        try:
            export_animation_html(motor, run, sys.argv[1])
            print("done", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
except KeyboardInterrupt:  # a signal that came after the export: end quietly
    sys.exit(130)
"""


def marked_servers(marker: str) -> list[int]:
    """Live meshcat servers whose environment holds TDCAC_TEST_MARKER=marker (a server
    inherits it from the process the test started, however that one ended)."""
    tag = f"TDCAC_TEST_MARKER={marker}".encode()
    found = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if tag not in (d / "environ").read_bytes().split(b"\0"):
                continue
            cmd = (d / "cmdline").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if b"meshcat.servers" in cmd and state != "Z":  # a zombie is dead, awaiting reaping
            found.append(int(d.name))
    return found


def start_exporter(script: Path, out: Path, marker: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, str(script), str(out)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, TDCAC_TEST_MARKER=marker))
    assert proc.stdout.readline().strip() == "ready"
    return proc


def kill_marked(marker: str) -> list[int]:
    survivors = marked_servers(marker)
    for pid in survivors:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    return survivors


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs Linux /proc")
def test_interrupted_exports_leave_no_server(tmp_path):
    """36 exports interrupted by SIGINT or SIGTERM at seeded random instants of their
    duration (~0.3 s, two thirds of it the server's start-up): no server may survive a
    single one."""
    rng = random.Random(20261215)
    script = tmp_path / "exporter.py"
    script.write_text(EXPORTER)
    marker = uuid.uuid4().hex
    proc = start_exporter(script, tmp_path / "a.html", marker)
    orphans, interrupted = [], 0
    try:
        durations = []  # two whole exports: the signals are sent within such a time
        for _ in range(2):
            t0 = time.perf_counter()
            proc.stdin.write("\n")
            proc.stdin.flush()
            assert [proc.stdout.readline().strip() for _ in "12"] == ["go", "done"]
            durations.append(time.perf_counter() - t0)
        latest = 0.9 * min(durations)
        for trial in range(36):
            if proc.poll() is not None:
                proc = start_exporter(script, tmp_path / "a.html", marker)
            proc.stdin.write("\n")
            proc.stdin.flush()
            assert proc.stdout.readline().strip() == "go"
            sig = rng.choice([signal.SIGINT, signal.SIGTERM])
            time.sleep(rng.uniform(0.0, latest))
            proc.send_signal(sig)
            reply = proc.stdout.readline().strip()
            if reply == "interrupted":
                interrupted += 1
            else:  # the export had finished (or the process ended): start another one
                proc.wait(timeout=30)
            survivors = kill_marked(marker)
            if survivors:
                orphans.append((trial, sig.name, reply))
    finally:
        proc.kill()
        proc.wait()
        kill_marked(marker)
    assert not orphans, f"meshcat servers left running after {orphans}"
    assert interrupted >= 24  # most signals did land inside an export


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs Linux /proc")
def test_a_killed_viewer_leaves_no_server(tmp_path):
    """SIGKILL runs no clean-up at all: the server ends itself when its stdin closes."""
    script = tmp_path / "viewer.py"
    script.write_text("import time\nfrom tdcac_arm.viz.server import meshcat_server\n"
                      "with meshcat_server():\n    print('up', flush=True)\n"
                      "    time.sleep(60)\n")
    marker = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, TDCAC_TEST_MARKER=marker))
    try:
        assert proc.stdout.readline().strip() == "up"
        assert marked_servers(marker)
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 10
    while marked_servers(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not kill_marked(marker)


def test_server_start_failures_are_reported_and_cleaned_up(monkeypatch):
    from tdcac_arm import TdcacError
    from tdcac_arm.viz import server

    monkeypatch.setattr(server, "_SERVER_CODE", "print('no port free'); raise SystemExit(3)")
    with pytest.raises(TdcacError, match="exited during start-up: no port free"):
        with server.meshcat_server():
            pass
    monkeypatch.setattr(server, "_SERVER_CODE",
                        "import time; print('meshcat.servers hanging'); time.sleep(60)")
    monkeypatch.setattr(server, "START_TIMEOUT_S", 0.5)
    t0 = time.monotonic()
    with pytest.raises(TdcacError, match="no URL within 0.5 s"):
        with server.meshcat_server():
            pass
    assert time.monotonic() - t0 < 10
    if Path("/proc/self/stat").exists():
        assert meshcat_children() == []


def test_interrupts_are_held_until_the_block_ends():
    from tdcac_arm.viz.server import _interrupts_held

    steps = []
    with pytest.raises(KeyboardInterrupt):
        with _interrupts_held():
            signal.raise_signal(signal.SIGINT)
            steps.append("after the signal")
        steps.append("not reached")
    assert steps == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --------------------------------------------------------------------------- broken meshes
def urdf_with_mover_mesh(tmp_path: Path, mesh: str) -> Path:
    """The linear motor's URDF with the mover drawn by the mesh file ``mesh``."""
    text = (Path(__file__).resolve().parents[1] / "robots" / "linear_motor.urdf").read_text()
    box = '<geometry><box size="0.08 0.08 0.04"/></geometry>'
    assert text.count(box) == 1
    path = tmp_path / "motor.urdf"
    path.write_text(text.replace(box, f'<geometry><mesh filename="{mesh}"/></geometry>'))
    return path


@pytest.mark.parametrize("mesh, content", [("missing_mover.stl", None),
                                           ("garbage.stl", b"not an STL file"),
                                           ("empty.stl", b"")])
def test_an_unusable_mesh_is_left_out_with_one_warning(tmp_path, motor_run, mesh, content):
    if content is not None:
        (tmp_path / mesh).write_bytes(content)
    robot = Robot.load(urdf_with_mover_mesh(tmp_path, mesh))
    with pytest.warns(UserWarning) as record:
        path = export_animation_html(robot, motor_run, tmp_path / "anim.html")
    messages = [str(w.message) for w in record if issubclass(w.category, UserWarning)]
    assert len(messages) == 1 and mesh in messages[0] and "\n" not in messages[0], messages
    page = check_page(path, 100_000)
    tracks = animation_tracks(page)
    assert "/meshcat/controllers/tdcac/robot/visuals/rail_0" in tracks  # the other parts are drawn
    assert not [p for p in tracks if "mover" in p]


def test_geometry_that_cannot_be_built_gives_a_view_without_robot():
    from types import SimpleNamespace

    from tdcac_arm.viz.geometry import visual_geometry

    def broken():
        raise ValueError("From file: x.cpp\nmessage: Could not load resource\nHint: ...")

    stub = SimpleNamespace(name="stub", source={}, visual_model=broken, model=None)
    with pytest.warns(UserWarning, match=r"robot 'stub'.*Could not load resource.*no robot"):
        geom = visual_geometry(stub)
    assert geom.ngeoms == 0


def test_serve_live_streams_and_cleans_up(motor, motor_run, capsys):
    url = serve_live(motor, motor_run, realtime=50.0, wait_for_browser=False, hold=False)
    assert url.startswith("http://127.0.0.1:")
    assert url in capsys.readouterr().out
    if Path("/proc/self/stat").exists():
        assert meshcat_children() == []


# --------------------------------------------------------------------------- headless browser
def chromium() -> str | None:
    for exe in ("chromium", "chromium-browser"):
        found = shutil.which(exe)
        if found:
            return found
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def screenshots(exe: str, urls: dict[str, str], tmp: Path) -> dict[str, np.ndarray]:
    """Render each URL offline (name -> RGB float image), all browsers in parallel."""
    import matplotlib.image as mpimg

    procs = {}
    for name, url in urls.items():
        png = tmp / f"{name}.png"
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--host-resolver-rules=MAP * ~NOTFOUND",
               f"--user-data-dir={tmp / ('profile_' + name)}", "--window-size=800,600",
               "--virtual-time-budget=8000", f"--screenshot={png}", url]
        procs[name] = (subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE), png)
    images = {}
    for name, (proc, png) in procs.items():
        try:
            _, err = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            pytest.fail(f"chromium timed out rendering {urls[name]}")
        log = err.decode(errors="replace")[-2000:]
        assert png.is_file(), f"no screenshot of {urls[name]}: {log}"
        images[name] = mpimg.imread(png)[..., :3]
    return images


def webgl_available(exe: str, tmp: Path) -> bool:
    probe = tmp / "probe.html"
    probe.write_text("<html><body><script>document.body.setAttribute('data-webgl', "
                     "!!document.createElement('canvas').getContext('webgl'));"
                     "</script></body></html>")
    out = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                          f"--user-data-dir={tmp / 'profile_probe'}", "--dump-dom",
                          probe.as_uri()], capture_output=True, timeout=60)
    return b'data-webgl="true"' in out.stdout


def orange_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the mover's orange (any shading): strong red, medium green, little blue."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 0.45) & (r - g > 0.2) & (g - b > 0.12) & (b < 0.35)


def test_browser_renders_robot_and_animation(motor_run, motor_html, ur5_html, tmp_path):
    exe = chromium()
    if exe is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    # the mover's largest displacement from home
    t_peak = float(motor_run.t[np.argmax(np.abs(motor_run.q[:, 0]))] - motor_run.t[0])
    shots = screenshots(exe, {
        "motor_start": motor_html.as_uri() + "#t=0",
        "motor_peak": motor_html.as_uri() + f"#t={t_peak:.3f}",
        "ur5": ur5_html.as_uri() + "#t=0.5",
        "ur5_hidden": ur5_html.as_uri() + "#t=0.5&hide=robot,reference,error",
    }, tmp_path)
    shots = {name: img[170:] for name, img in shots.items()}  # below the caption (colour bar)
    empty = shots["ur5_hidden"]
    # meshcat's background gradient is drawn with WebGL: light blue top, dark blue bottom
    if np.abs(empty[20].mean(axis=0) - empty[-20].mean(axis=0)).max() < 0.1:
        if not webgl_available(exe, tmp_path):
            pytest.skip("this chromium has no WebGL, so nothing can be rendered")
        pytest.fail("the exported page rendered no meshcat scene")
    assert not orange_mask(empty).any()

    # linear motor: the orange mover is on screen and slides between the two instants
    start, peak = orange_mask(shots["motor_start"]), orange_mask(shots["motor_peak"])
    assert start.sum() > 3000 and peak.sum() > 3000, (start.sum(), peak.sum())
    x0 = np.nonzero(start)[1].mean()
    x1 = np.nonzero(peak)[1].mean()
    assert abs(x1 - x0) > 10, (x0, x1)  # pixels; ~5x 8 mm at 0.4 m from the camera

    # UR5: the arm covers a sizeable part of the otherwise empty scene
    changed = np.abs(shots["ur5"] - empty).max(axis=2) > 0.1
    assert changed.mean() > 0.015, changed.mean()
    rows, cols = np.nonzero(changed)
    assert np.ptp(rows) > 100 and np.ptp(cols) > 150  # an arm, not a few stray pixels
