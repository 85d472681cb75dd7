"""Every example runs (short smoke versions where the full one is long)."""

import subprocess
import sys
from pathlib import Path

import pytest

EX = Path(__file__).parent.parent / "examples"


@pytest.mark.parametrize("script, args", [
    ("quick_start.py", []),
    ("custom_urdf.py", ["--smoke"]),
    ("sweep.py", ["--smoke"]),
    ("arm_study.py", ["ur5_reversals", "--smoke"]),
    ("arm_study.py", ["panda_reversals", "--smoke"]),
    ("long_run.py", ["--hours", "0.002", "--log-every", "100"]),
])
def test_example_runs(script, args):
    proc = subprocess.run([sys.executable, str(EX / script), *args], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "max" in proc.stdout or "error" in proc.stdout
    assert "%|" not in proc.stderr  # stderr is not a terminal: no progress bar in the log


def run_in_terminal(argv: list[str]) -> tuple[int, str]:
    """Run ``argv`` with stderr on a pseudo-terminal (100 columns); (status, stderr)."""
    import fcntl
    import os
    import pty
    import select
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    err = b""
    while select.select([master], [], [], 120)[0]:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        err += chunk
    os.close(master)
    return proc.wait(timeout=120), err.decode(errors="replace")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX pseudo-terminal")
def test_long_run_shows_progress_in_a_terminal():
    rc, err = run_in_terminal([sys.executable, str(EX / "long_run.py"), "--hours", "0.01"])
    assert rc == 0 and "simulating" in err and "100/100%" in err


def test_paper_example_is_the_cli(tmp_path, monkeypatch):
    """paper_reproduction.py calls the same run_paper as the CLI (covered by test_paper)."""
    text = (EX / "paper_reproduction.py").read_text()
    assert "run_paper(out)" in text
