"""Faults during `tdcac-arm run` (issue 12): SIGINT, SIGTERM and SIGKILL at seeded random
moments leave ``--out`` holding the complete old set or the complete new set, byte for
byte; leftovers of a killed run are cleaned by the next one; two runs into one folder do
not interleave.

The old set is the linear motor with controllers tdc and tdcac (result_tdc.npz,
result_tdcac.npz, ...); the new set another scenario with tdcac only, so the file lists
differ and a mixed folder cannot pass as either. Runs are short (0.4 s simulated, no
animation, whose HTML is not byte-reproducible); the whole module takes ~35 s on two cores.
"""

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import TWO_CONTROLLER_SPEC
from tdcac_arm.outdir import MANIFEST

SPEC = TWO_CONTROLLER_SPEC
CLI = [sys.executable, "-m", "tdcac_arm"]


def start(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([*CLI, "run", str(spec), "--out", str(out), "--no-animation",
                             "--quiet", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    """(work dir, new-run spec, old set, new set, wall time of a new run in s)."""
    d = tmp_path_factory.mktemp("faults")
    old_spec, new_spec = d / "old.toml", d / "new.toml"
    old_spec.write_text(SPEC.format(name="old_set", duration=0.3))
    new_spec.write_text(SPEC.format(name="new_set", duration=0.4))
    for spec, out, extra in ((old_spec, d / "ref_old", ()), (new_spec, d / "ref_new",
                                                             ("--controllers", "tdcac"))):
        t0 = time.monotonic()
        proc = start(spec, out, *extra)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        wall = time.monotonic() - t0
    old, new = snapshot(d / "ref_old"), snapshot(d / "ref_new")
    assert "result_tdc.npz" in old and "result_tdc.npz" not in new
    return d, new_spec, old, new, wall


def assert_old_or_new(out: Path, old: dict, new: dict) -> str:
    """The folder is one complete set, byte for byte; which one."""
    now = snapshot(out)
    assert not [n for n in now if n.startswith(".") and n != MANIFEST], now.keys()  # no temp file inside
    for label, ref in (("old", old), ("new", new)):
        if now.keys() == ref.keys():
            bad = [n for n in now if now[n] != ref[n]]
            assert not bad, f"{label} file list but {bad} differ"
            return label
    raise AssertionError(f"mixed folder: {sorted(now)}")


def leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir()
                  if p.name.startswith(f".{out.name}.") and p.name != f".{out.name}.lock")


EXIT = {signal.SIGINT: (130, -signal.SIGINT), signal.SIGTERM: (143, -signal.SIGTERM),
        signal.SIGKILL: (-signal.SIGKILL,)}


@pytest.mark.parametrize("sig, seed", [(s, k) for s in (signal.SIGINT, signal.SIGTERM,
                                                        signal.SIGKILL) for k in range(2)],
                         ids=lambda v: getattr(v, "name", str(v)))
def test_a_signal_at_a_random_moment_leaves_the_old_or_the_new_set(sets, sig, seed):
    d, new_spec, old, new, wall = sets
    out = d / f"out_{sig.name}_{seed}"
    shutil.copytree(d / "ref_old", out)  # the complete old set, as a run wrote it
    # after interpreter start-up (before it Python itself prints a KeyboardInterrupt
    # traceback), up to past the end of a typical run so the swap is covered too
    delay = random.Random(1000 * sig + seed).uniform(0.3, 1.15 * wall)
    proc = start(new_spec, out, "--controllers", "tdcac")
    time.sleep(delay)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, *EXIT[sig]), (proc.returncode, err)
    if proc.returncode in (130, 143):  # handled: one line, no traceback
        assert "Traceback" not in err and err.strip().count("\n") == 0, err
    which = assert_old_or_new(out, old, new)
    if proc.returncode == 0:
        assert which == "new"
    print(f"{sig.name} after {delay:.2f} s: exit {proc.returncode}, {which} set")
    if sig != signal.SIGKILL:
        assert leftovers(out) == []  # a handled signal cleans up its staging folder
        return
    # the next run cleans whatever the killed one left and writes the new set
    proc = start(new_spec, out, "--controllers", "tdcac")
    assert proc.wait(timeout=120) == 0
    assert assert_old_or_new(out, old, new) == "new" and leftovers(out) == []


def test_a_rerun_with_fewer_controllers_leaves_only_the_new_files(sets):
    d, new_spec, old, new, _ = sets
    out = d / "rerun"
    shutil.copytree(d / "ref_old", out)
    (out / "notes.txt").write_text("mine")  # not a run output: carried over
    proc = start(new_spec, out, "--controllers", "tdcac")
    assert proc.wait(timeout=120) == 0
    assert (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    assert assert_old_or_new(out, old, new) == "new"


def test_two_runs_into_one_folder_do_not_interleave(sets):
    d, new_spec, old, new, _ = sets
    out = d / "both"
    a = start(d / "old.toml", out)
    b = start(new_spec, out, "--controllers", "tdcac")
    results = [(p.wait(timeout=120), p.stderr.read()) for p in (a, b)]
    assert any(rc == 0 for rc, _ in results), results
    for rc, err in results:
        assert rc in (0, 2), err
        if rc == 2:
            assert "another tdcac-arm command is writing into it" in err
            assert err.strip().count("\n") == 0
    assert assert_old_or_new(out, old, new) in ("old", "new")
    assert leftovers(out) == []


def test_leftovers_of_a_killed_run_are_cleaned_by_the_next(sets):
    d, new_spec, old, new, _ = sets
    out = d / "stale"
    shutil.copytree(d / "ref_old", out)
    stage = d / ".stale.new-deadbeef"  # as a SIGKILL while writing leaves them
    stage.mkdir()
    (stage / "result_tdcac.npz").write_bytes(b"half")
    (out / ".metrics.json.123-abcd0123.tmp.json").write_text("{")
    proc = start(new_spec, out, "--controllers", "tdcac")
    assert proc.wait(timeout=120) == 0
    assert leftovers(out) == [] and assert_old_or_new(out, old, new) == "new"


@pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX signals")
def test_sigterm_while_sweeping_exits_143_with_one_line(sets, tmp_path):
    d, new_spec, *_ = sets
    (tmp_path / "sweep.json").write_text("old")
    proc = subprocess.Popen([*CLI, "sweep", str(new_spec), "--param",
                             "controllers.tdcac.gamma=10,100,1000,2000", "--controller", "tdcac", "--executor",
                             "process", "--workers", "2", "--out", str(tmp_path), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 143), err
    assert "Traceback" not in err and err.strip().count("\n") <= 0
    if proc.returncode == 143:
        assert (tmp_path / "sweep.json").read_text() == "old"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".") and p.name != MANIFEST]
