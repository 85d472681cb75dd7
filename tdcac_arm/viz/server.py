"""meshcat's ZMQ/web server subprocess: started for one view, always stopped afterwards.

Both the static export (:mod:`.animation`, which asks the server for its HTML) and the
live viewer (:mod:`.live`) talk to meshcat through :func:`meshcat_server`.

No server outlives its view, whatever ends it. meshcat's own start-up cannot promise that:
it reads the server's URLs with no time limit and, if Ctrl-C arrives meanwhile, loses the
process, which runs in its own session so that the terminal's Ctrl-C never reaches it; and
a SIGTERM ends Python without running any clean-up. Here:

* the server is started with Ctrl-C and SIGTERM held back until its process is recorded,
  and the ``finally`` that kills it is entered before its URLs are awaited;
* the server runs in its own process group (a terminal's Ctrl-C reaches only this
  process, which then stops it), and the whole group is killed, again with the two
  signals held back until that is done;
* while the server runs, SIGTERM raises KeyboardInterrupt like Ctrl-C (when the program
  has not installed a handler of its own), so the clean-up runs;
* the server exits by itself when its standard input reaches end of file, that is when
  this process has died for any reason, SIGKILL included.
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import subprocess
import sys
import threading
import warnings
from typing import Any, Iterator

from ..errors import TdcacError

__all__ = ["meshcat_server", "ZMQ_TIMEOUT_MS", "START_TIMEOUT_S"]

ZMQ_TIMEOUT_MS = 60_000  # a wedged server fails the call instead of hanging it
START_TIMEOUT_S = 60.0   # for the server to print its URLs (it takes ~0.2 s)

# The server process: meshcat's own server, plus a thread that ends it when our end of
# its stdin pipe closes. "meshcat.servers.zmqserver" stays in the command line, so the
# process can be recognised (and tests look for it).
_SERVER_CODE = """\
import os, sys, threading
def _exit_with_parent():
    sys.stdin.buffer.read()
    os._exit(0)
threading.Thread(target=_exit_with_parent, daemon=True).start()
sys.argv = ["meshcat.servers.zmqserver"]
from meshcat.servers.zmqserver import main
main()
"""


@contextlib.contextmanager
def meshcat_server(quiet: bool = True) -> Iterator[Any]:
    """A ``meshcat.Visualizer`` on a fresh server subprocess, killed (and reaped) on exit.

    Args:
        quiet: do not print the viewer URL when the server is up.

    Yields:
        the Visualizer; its socket calls time out after ``ZMQ_TIMEOUT_MS`` ms.

    Raises:
        TdcacError: the server exited or printed no URLs within ``START_TIMEOUT_S`` s.
        KeyboardInterrupt: Ctrl-C or SIGTERM; the server is stopped first.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # zmq.eventloop.ioloop
        import meshcat
        import meshcat.visualizer
    import zmq

    proc: subprocess.Popen | None = None
    output: _ServerOutput | None = None
    window: Any = None
    with _sigterm_as_interrupt():
        try:
            with _interrupts_held():  # no Ctrl-C between the fork and `proc = ...`
                proc = _spawn()
                output = _ServerOutput(proc)
            zmq_url, web_url = output.urls(START_TIMEOUT_S)
            window = _connect_window(meshcat.visualizer.ViewerWindow, proc, zmq_url, web_url)
            sock = window.zmq_socket
            sock.setsockopt(zmq.RCVTIMEO, ZMQ_TIMEOUT_MS)
            sock.setsockopt(zmq.SNDTIMEO, ZMQ_TIMEOUT_MS)
            sock.setsockopt(zmq.LINGER, 0)
            if not quiet:
                print(f"meshcat server: {web_url}", flush=True)
            yield meshcat.Visualizer(window=window)
        finally:
            with _interrupts_held():  # a second Ctrl-C must not cut the clean-up short
                if window is not None:
                    with contextlib.suppress(Exception):
                        window.zmq_socket.close(linger=0)
                if proc is not None:
                    _stop(proc, output)


def _spawn() -> subprocess.Popen:
    """Start the server in a new session (its own process group), stdout+stderr piped."""
    import meshcat

    env = dict(os.environ)
    # as meshcat does: the server finds meshcat even when it was added through sys.path
    site = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
    return subprocess.Popen([sys.executable, "-u", "-c", _SERVER_CODE], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def _stop(proc: subprocess.Popen, output: _ServerOutput | None) -> None:
    """Kill the server's process group (the server alone where there are no groups), reap
    it and close the pipes."""
    if proc.poll() is None:  # not reaped yet, so its pid (= group id) cannot be reused
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (AttributeError, OSError):  # no process groups (Windows), or already gone
            with contextlib.suppress(OSError):
                proc.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    if output is not None:
        output.join(timeout=5)  # the pipe is at end of file once the server is dead
    for stream in (proc.stdin, proc.stdout):
        if stream is not None:
            with contextlib.suppress(Exception):
                stream.close()


class _ServerOutput(threading.Thread):
    """Reads the server's output until end of file: its two URLs, then a tail of lines.

    Reading in a thread keeps the wait for the URLs bounded and interruptible, and keeps
    the pipe drained, so a talkative server never blocks on a full pipe.
    """

    def __init__(self, proc: subprocess.Popen) -> None:
        super().__init__(name="meshcat-server-output", daemon=True)
        self._stream = proc.stdout
        self._found: dict[str, str] = {}
        self._ready = threading.Event()
        self.tail: collections.deque[str] = collections.deque(maxlen=20)
        self.start()

    def run(self) -> None:
        if self._stream is None:  # not piped: nothing to read
            self._ready.set()
            return
        try:
            for raw in iter(self._stream.readline, b""):
                line = raw.decode("utf-8", errors="replace").rstrip()
                self.tail.append(line)
                key, sep, value = line.partition("=")
                if sep and key in ("zmq_url", "web_url") and key not in self._found:
                    self._found[key] = value
                    if len(self._found) == 2:
                        self._ready.set()
        except (OSError, ValueError):  # the pipe was closed under us
            pass
        finally:
            self._ready.set()  # end of file: the server has exited

    def urls(self, timeout: float) -> tuple[str, str]:
        """The server's ZMQ and web URLs, once it has printed both."""
        if not self._ready.wait(timeout):
            raise TdcacError(f"the meshcat server printed no URL within {timeout:g} s")
        if len(self._found) < 2:
            text = " | ".join(line for line in self.tail if line)[-500:]
            raise TdcacError("the meshcat server exited during start-up"
                             + (f": {text}" if text else ""))
        return self._found["zmq_url"], self._found["web_url"]


def _connect_window(base: Any, proc: subprocess.Popen, zmq_url: str, web_url: str) -> Any:
    """A meshcat ``ViewerWindow`` connected to the server started here (meshcat's own
    ``__init__`` would start, or query, a server itself and print its URL)."""
    window = base.__new__(base)
    window.server_proc, window.zmq_url, window.web_url = proc, zmq_url, web_url
    window.connect_zmq()
    return window


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the block, then deliver them to the handlers that
    were in place (so Ctrl-C raises KeyboardInterrupt after the block, not inside it).

    Only the main thread receives Python signal handlers; elsewhere nothing is held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        pending.append(signum)

    # a handler installed by C code reads back as None and cannot be restored: leave it
    signums = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not None]
    old = {s: signal.signal(s, hold) for s in signums}
    try:
        yield
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
        for held in dict.fromkeys(pending):  # each once, in order of arrival
            signal.raise_signal(held)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """While a server runs, SIGTERM raises KeyboardInterrupt like Ctrl-C, so the server is
    stopped. Only if SIGTERM has its default action (which would end Python without any
    clean-up): a handler of the program's own is kept."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
