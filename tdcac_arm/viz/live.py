"""The live meshcat viewer: serve a run to a browser and stream it at a chosen speed.

Owns :func:`serve_live`: waiting for a browser to connect, the real-time streaming loop,
and ending on Ctrl-C or SIGTERM so that the server subprocess is always killed.

A live view streams one controller's run (every node is moved over the socket at each
frame, so several full robots would not keep up with real time); given a dict of runs it
shows the one named by ``controller`` (the first by default) and says so. The exported
page (:mod:`.animation`) is the place to switch between controllers.
"""

from __future__ import annotations

import time
from typing import Any

from .._params import positive_float
from ..errors import ConfigError
from .frames import as_runs, check_joint_names
from .scene import build_scene
from .server import ZMQ_TIMEOUT_MS, meshcat_server

__all__ = ["serve_live"]


def serve_live(robot: Any, results: Any, *, realtime: float = 1.0, fps: float = 30,
               show_reference: bool = True, show_error: bool = True,
               error_magnification: float | None = None, prismatic_scale: float | None = None,
               controller: str | None = None, wait_for_browser: bool = True,
               hold: bool = True) -> str:
    """Serve a run in meshcat's live viewer and play it at ``realtime`` x real speed.

    Prints the viewer URL, waits for a browser to connect (``wait_for_browser``), streams
    the frames, then leaves the animation in meshcat's "Animations" panel for replays and
    (``hold``) keeps serving until Ctrl-C (or SIGTERM). The server subprocess is killed on
    return. The translucent reference and error ghosts are drawn for primitive shapes only
    (a live viewer cannot restyle mesh files); the green reference tool path and the
    error-coloured tool path are always drawn.

    Args:
        robot: as in :func:`~tdcac_arm.viz.animation.export_animation_html`.
        results: one Result, or a dict controller name -> Result (one is shown: see
            ``controller``).
        realtime: playback speed, dimensionless (1 = real time, 2 = twice as fast).
        fps: frame rate of the stream, 1/s (of simulated time).
        show_reference: add the reference ghost and tool path.
        show_error: add the magnified error ghost and error-coloured tool path.
        error_magnification: the error ghost's ``k``, dimensionless; ``None`` = automatic,
            for the run shown (the exported page of several runs uses one ``k`` for all).
        prismatic_scale: display magnification of prismatic joint motion, dimensionless;
            ``None`` = automatic, ``1`` = true scale.
        controller: with a dict, the name of the run to show (default: the first).
        wait_for_browser: stream only once a browser has connected.
        hold: keep serving after the stream until interrupted.

    Returns:
        the URL that was served.
    """
    realtime = positive_float("realtime", realtime)
    fps = positive_float("fps", fps)
    if error_magnification is not None:
        error_magnification = positive_float("error_magnification", error_magnification)
    runs = as_runs(results)
    check_joint_names(robot, runs)
    name = next(iter(runs)) if controller is None else str(controller)
    if name not in runs:
        raise ConfigError("controller", controller, f"one of {', '.join(runs)}")
    if len(runs) > 1:
        others = ", ".join(n for n in runs if n != name)
        print(f"live view of controller {name} (also run: {others}; the exported "
              "animation.html switches between them)", flush=True)
    with meshcat_server() as vis:  # also turns SIGTERM into KeyboardInterrupt
        url = vis.url()
        print(f"meshcat viewer: {url}", flush=True)
        try:
            if wait_for_browser:
                print("waiting for a browser to connect (Ctrl-C to stop)...", flush=True)
                _wait_for_browser(vis)
            scene = build_scene(vis, robot, {name: runs[name]}, fps=fps, max_frames=100_000,
                                show_reference=show_reference,
                                prismatic_scale=prismatic_scale, live=True,
                                show_error=show_error, error_magnification=error_magnification)
            if scene.prismatic_scale != 1.0:
                print(f"prismatic motion shown x{scene.prismatic_scale:g}", flush=True)
            if scene.error_magnification is not None:
                top = scene.error_top * scene.error_factor
                print(f"error magnified {scene.error_magnification:g}x (magenta ghost); tool "
                      f"path coloured by |error|, yellow 0 to dark red {top:.3g} "
                      f"{scene.error_unit}", flush=True)
            start = time.perf_counter()
            for k, t in enumerate(scene.times):
                scene.show_frame(vis, k)
                delay = start + t / realtime - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            vis.set_animation(scene.animation(vis), play=False)
            if hold:
                print("done; replay from the viewer's Animations panel; Ctrl-C to stop",
                      flush=True)
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return url


def _wait_for_browser(vis: Any) -> None:
    """meshcat's ``wait`` without the socket timeout (a person may take a while)."""
    import zmq

    sock = vis.window.zmq_socket
    sock.setsockopt(zmq.RCVTIMEO, -1)
    try:
        vis.wait()
    finally:
        sock.setsockopt(zmq.RCVTIMEO, ZMQ_TIMEOUT_MS)
