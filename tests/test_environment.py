"""The package in a hostile environment: HOME unset, missing or read-only, a read-only
TMPDIR, a package folder that cannot be written (numba's compiled-code cache then has no
place and used to kill every command, even ``--version``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import tdcac_arm
from tdcac_arm import _jit, _kernels

PKG_DIR = Path(tdcac_arm.__file__).resolve().parent

# A short run that compiles and calls the single-plant kernels, then says where they cached.
RUN = """
from tdcac_arm import Robot, _jit, _kernels
from tdcac_arm.controllers import TDC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory
m = Robot.load("linear_motor")
r = simulate(m, TDC(1, mbar=0.3), load_trajectory("paper_decaying_sine", 1), 0.05)
assert abs(r.error).max() < 1e-3
print("cache:", _jit.cache_location())
"""


def hostile_env(tmp_path: Path, **changes: str | None) -> dict[str, str]:
    """os.environ with every user-wide place unwritable (paths below a regular file cannot
    be created, even by root) and numba kept out of the package's own __pycache__, as for
    a read-only install; ``changes`` set (or, with None, remove) variables."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    env = dict(os.environ)
    env.update(HOME=str(blocker / "home"), XDG_CACHE_HOME=str(blocker / "cache"),
               NUMBA_CACHE_DIR=str(blocker / "numba"), TMPDIR=str(tmp_path / "tmp"),
               NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator,UserWideCacheLocator",
               MPLCONFIGDIR=str(tmp_path / "mpl"))
    (tmp_path / "tmp").mkdir(exist_ok=True)
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def run_python(code: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=300)


# --------------------------------------------------------------------------- imports
def test_version_loads_neither_numba_nor_pinocchio(tmp_path):
    code = ("import sys\nfrom tdcac_arm.cli import main\n"
            "try:\n    main(['--version'])\nexcept SystemExit as e:\n    assert not e.code\n"
            "print(sorted(m for m in ('numba', 'pinocchio') if m in sys.modules))")
    out = run_python(code, hostile_env(tmp_path), tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == [f"tdcac-arm {tdcac_arm.__version__}", "[]"]


def test_public_names_load_on_first_use():
    for name in tdcac_arm.__all__:
        assert getattr(tdcac_arm, name) is not None, name
    assert set(tdcac_arm.__all__) <= set(dir(tdcac_arm))
    with pytest.raises(AttributeError, match="no_such_name"):
        tdcac_arm.no_such_name  # noqa: B018


# --------------------------------------------------------------------------- whole runs
@pytest.mark.parametrize("change", [
    {"HOME": None},                 # HOME unset (the cache falls back to TMPDIR)
    {},                             # HOME, XDG cache and NUMBA_CACHE_DIR unwritable
])
def test_runs_with_the_temporary_folder_as_cache(tmp_path, change):
    env = hostile_env(tmp_path, **change)
    version = subprocess.run([sys.executable, "-m", "tdcac_arm", "--version"], env=env,
                             cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert version.returncode == 0, version.stderr
    out = run_python(RUN, env, tmp_path)
    assert out.returncode == 0, out.stderr
    folder = tmp_path / "tmp" / f"tdcac_arm-numba-cache-{os.getuid()}"
    # HOME unset: the user cache may still be found through the password database
    assert out.stdout.split("cache: ")[1].strip() in (str(folder), _kernels.CACHE_NUMBA_DEFAULT)
    if "HOME" not in change:
        assert list(folder.rglob("*.nbi")), "the kernels were not cached in TMPDIR"


def test_runs_with_no_writable_cache_at_all(tmp_path):
    """TMPDIR unwritable too: tempfile falls back to /tmp, and failing that nothing is
    cached; either way the run works."""
    env = hostile_env(tmp_path, TMPDIR=str(tmp_path / "a_file" / "tmp"))
    out = run_python(RUN, env, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "cache:" in out.stdout


def _can_mount_read_only() -> bool:
    if not (hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("unshare")):
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount --bind -o ro / / && exit 0"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.mark.skipif(not _can_mount_read_only(), reason="needs root and mount namespaces")
def test_runs_from_a_read_only_package_folder(tmp_path):
    """The real thing: the package folder mounted read-only (in a private mount namespace),
    HOME unusable, TMPDIR read-only: every command still runs."""
    ro_tmp = tmp_path / "ro_tmp"
    ro_tmp.mkdir()
    env = hostile_env(tmp_path, NUMBA_CACHE_LOCATOR_CLASSES=None, NUMBA_CACHE_DIR=None,
                      TMPDIR=str(ro_tmp))
    script = tmp_path / "run.py"
    script.write_text(RUN)
    inner = (f"mount --bind -o ro {PKG_DIR} {PKG_DIR} && mount --bind -o ro {ro_tmp} {ro_tmp}"
             f" && {sys.executable} -m tdcac_arm --version && {sys.executable} {script}")
    out = subprocess.run(["unshare", "-m", "sh", "-c", inner], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("tdcac-arm ")
    assert "cache:" in out.stdout


# --------------------------------------------------------------------------- the decorator
def add_one(x):
    return x + 1


@pytest.fixture
def no_numba_place(tmp_path, monkeypatch):
    """numba's own places unusable in this process, as for a read-only install without
    HOME; the kernels' cache decision is made afresh."""
    from numba.core import config

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("HOME", str(blocker / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))
    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.setattr(config, "CACHE_LOCATOR_CLASSES",
                        "UserProvidedCacheLocator,UserWideCacheLocator")
    monkeypatch.setattr(_jit, "_cache_location", None)
    return config


def test_falls_back_to_a_private_temporary_folder(tmp_path, monkeypatch, no_numba_place):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    f = _jit._compiled(add_one)
    assert f(1) == 2
    folder = tmp_path / f"tdcac_arm-numba-cache-{os.getuid()}"
    assert _jit.cache_location() == str(folder)
    assert list(folder.rglob("*add_one*.nbi"))
    assert no_numba_place.CACHE_DIR == ""  # the user's numba setting is left as it was
    assert folder.stat().st_mode & 0o077 == 0


def test_compiles_without_cache_when_nothing_is_writable(tmp_path, monkeypatch,
                                                         no_numba_place):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "a_file" / "tmp"))
    f = _jit._compiled(add_one)
    assert f(2) == 3
    assert _jit.cache_location() is False


def test_refuses_a_temporary_folder_others_can_write(tmp_path, monkeypatch, no_numba_place):
    """numba's cache files are pickles: one planted in a shared folder would run code."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    folder = tmp_path / f"tdcac_arm-numba-cache-{os.getuid()}"
    folder.mkdir()
    folder.chmod(0o777)
    f = _jit._compiled(add_one)
    assert f(3) == 4
    assert _jit.cache_location() is False
    assert not list(folder.iterdir())


def test_a_broken_cache_file_costs_a_recompilation(tmp_path, monkeypatch, no_numba_place):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert _jit._compiled(add_one)(1) == 2
    index = list(tmp_path.rglob("*add_one*.nbi"))
    assert index
    for path in index + list(tmp_path.rglob("*add_one*.nbc")):
        path.write_bytes(path.read_bytes()[:10])  # truncated, as after a full disk
    fresh = _jit._cached(add_one, _jit.cache_location())
    assert fresh(41) == 42


def test_cache_write_failure_keeps_the_compiled_code(tmp_path, monkeypatch, no_numba_place):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    f = _jit._compiled(add_one)
    folder = Path(_jit.cache_location())
    shutil.rmtree(folder)
    folder.write_text("")  # the folder replaced by a file: every save fails
    try:
        assert f(1.5) == 2.5  # a new signature: compiled, the save fails, the call works
        assert f(2.5) == 3.5
    finally:
        folder.unlink()
