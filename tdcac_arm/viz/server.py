"""meshcat's ZMQ/web server subprocess: started for one view, always killed afterwards.

Both the static export (:mod:`.animation`, which asks the server for its HTML) and the
live viewer (:mod:`.live`) talk to meshcat through :func:`meshcat_server`.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import Any, Iterator

__all__ = ["meshcat_server", "ZMQ_TIMEOUT_MS"]

ZMQ_TIMEOUT_MS = 60_000  # a wedged server fails the call instead of hanging it


@contextlib.contextmanager
def meshcat_server(quiet: bool = True) -> Iterator[Any]:
    """A ``meshcat.Visualizer`` on a fresh server subprocess, killed (and reaped) on exit.

    Args:
        quiet: hide the server's start-up message.

    Yields:
        the Visualizer; its socket calls time out after ``ZMQ_TIMEOUT_MS`` ms.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # zmq.eventloop.ioloop
        import meshcat
    import zmq

    out = io.StringIO()
    with contextlib.redirect_stdout(out) if quiet else contextlib.nullcontext():
        vis = meshcat.Visualizer()
    window = vis.window
    proc = getattr(window, "server_proc", None)
    try:
        sock = window.zmq_socket
        sock.setsockopt(zmq.RCVTIMEO, ZMQ_TIMEOUT_MS)
        sock.setsockopt(zmq.SNDTIMEO, ZMQ_TIMEOUT_MS)
        sock.setsockopt(zmq.LINGER, 0)
        yield vis
    finally:
        with contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
        if proc is not None and proc.poll() is None:
            proc.kill()
        if proc is not None:
            with contextlib.suppress(Exception):
                proc.wait(timeout=10)
            for stream in (proc.stdout, proc.stderr):
                with contextlib.suppress(Exception):
                    stream.close()
