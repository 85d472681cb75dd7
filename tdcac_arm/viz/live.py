"""The live meshcat viewer: serve a run to a browser and stream it at a chosen speed.

Owns :func:`serve_live`: waiting for a browser to connect, the real-time streaming loop,
and ending on Ctrl-C or SIGTERM so that the server subprocess is always killed.
"""

from __future__ import annotations

import time
from typing import Any

from .._params import positive_float
from .scene import build_scene, check_joint_names
from .server import ZMQ_TIMEOUT_MS, meshcat_server

__all__ = ["serve_live"]


def serve_live(robot: Any, result: Any, *, realtime: float = 1.0, fps: float = 30,
               show_reference: bool = True, prismatic_scale: float | None = None,
               wait_for_browser: bool = True, hold: bool = True) -> str:
    """Serve the run in meshcat's live viewer and play it at ``realtime`` x real speed.

    Prints the viewer URL, waits for a browser to connect (``wait_for_browser``), streams
    the frames, then leaves the animation in meshcat's "Animations" panel for replays and
    (``hold``) keeps serving until Ctrl-C (or SIGTERM). The server subprocess is killed on
    return. The translucent reference ghost is drawn for primitive shapes only (a live
    viewer cannot restyle mesh files); the green reference tool path is always drawn.

    Args:
        robot, result: as in :func:`~tdcac_arm.viz.animation.export_animation_html`.
        realtime: playback speed, dimensionless (1 = real time, 2 = twice as fast).
        fps: frame rate of the stream, 1/s (of simulated time).
        show_reference: add the reference ghost and tool path.
        prismatic_scale: display magnification of prismatic joint motion, dimensionless;
            ``None`` = automatic, ``1`` = true scale.
        wait_for_browser: stream only once a browser has connected.
        hold: keep serving after the stream until interrupted.

    Returns:
        the URL that was served.
    """
    realtime = positive_float("realtime", realtime)
    fps = positive_float("fps", fps)
    check_joint_names(robot, result)
    with meshcat_server() as vis:  # also turns SIGTERM into KeyboardInterrupt
        url = vis.url()
        print(f"meshcat viewer: {url}", flush=True)
        try:
            if wait_for_browser:
                print("waiting for a browser to connect (Ctrl-C to stop)...", flush=True)
                _wait_for_browser(vis)
            scene = build_scene(vis, robot, result, fps=fps, max_frames=100_000,
                                show_reference=show_reference,
                                prismatic_scale=prismatic_scale, live=True)
            if scene.prismatic_scale != 1.0:
                print(f"prismatic motion shown x{scene.prismatic_scale:g}", flush=True)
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

