"""Output folders replaced as a whole (a transaction), their locks and manifests.

Crash guarantee (SIGINT, SIGTERM, SIGKILL, power loss): :func:`output_transaction` leaves
the folder ``out`` holding the complete old or the complete new set of files. Everything is
written into a hidden sibling ``.NAME.new-XXXX`` and swapped in at the end; see its docstring
for the crash windows. Each output folder has a lock file ``.NAME.lock`` beside it, so two
commands never write into one folder at once. Single files: :mod:`tdcac_arm.io`.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fnmatch
import glob
import json
import os
import re
import secrets
import shutil
import signal
import sys
from pathlib import Path
from typing import Iterable, Iterator

from .errors import ConfigError
from .io import _file_ancestor, _fsync, atomic_write_text, check_path, ensure_dir

__all__ = ["output_transaction", "folder_lock", "output_folder", "check_out", "read_manifest",
           "replaces_cwd", "MANIFEST"]


# ------------------------------------------------------------- transactional folders
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2
MANIFEST = ".tdcac-outputs.json"  # inside an output folder: the files tdcac-arm wrote there


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False where the OS or
    the file system cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def replaces_cwd(out: str | Path) -> bool:
    """Whether ``out`` is the current folder or one of its parents."""
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the current folder was deleted
        return False
    real = Path(os.path.abspath(out)).resolve()
    return real == cwd or real in cwd.parents


def check_out(out: str | Path, whole: bool = True) -> Path:
    """The one --out check of every subcommand, before anything (the lock file included)
    is created: a usable path, not ``/``, not a file nor inside one, writable if it exists;
    and (``whole``: it will be replaced as a whole) not the current folder, one of its
    parents or a mount point. Returns the path."""
    out = check_path(out, "--out")
    absolute = Path(os.path.abspath(out))
    real = absolute.resolve() if absolute.is_symlink() else absolute
    if real == Path(real.anchor) or absolute == Path(absolute.anchor):
        raise ConfigError("--out", str(out), "is the root folder; give a folder for the outputs")
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "is a file; expected a folder")
    bad = _file_ancestor(real)
    if bad is not None:
        raise ConfigError("--out", str(out), f"its parent {str(bad)!r} is a file; expected a "
                          "folder")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError("--out", str(out), "is not writable")
    if not whole:
        return out
    if replaces_cwd(out):
        raise ConfigError("--out", str(out), "must not be the current folder or one of its "
                          "parents: the output folder is replaced as a whole")
    if out.is_dir() and os.path.ismount(out):
        raise ConfigError("--out", str(out), "is a mount point; the output folder is replaced "
                          "as a whole, so give a folder inside it")
    return out


_check_out = check_out  # the earlier name


@contextlib.contextmanager
def folder_lock(out: str | Path, whole: bool = False) -> Iterator[Path]:
    """Hold the lock of output folder ``out`` (``fcntl.flock`` on ``.NAME.lock`` beside
    it); ConfigError at once if another command holds it. Yields the absolute folder path.
    ``out`` is checked first (:func:`check_out`), so a refused folder leaves no lock file.

    The lock file stays (deleting it would let a third process lock a different inode)."""
    check_out(out, whole)
    out = Path(os.path.abspath(out))
    if out.is_symlink():
        out = out.resolve()  # replace the folder it points to, keep the link
    parent = ensure_dir(out.parent)
    lock = parent / f".{out.name}.lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise ConfigError("--out", str(out), f"its lock file {str(lock)!r} cannot be created "
                          f"({exc.strerror or exc})") from None
    try:
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover (not POSIX): no lock
            pass
        except OSError:
            raise ConfigError("--out", str(out), f"another tdcac-arm command is writing into "
                              f"it (lock {str(lock)!r} is held); wait for it to finish or "
                              f"choose another folder") from None
        yield out
    finally:
        os.close(fd)  # releases the lock


@contextlib.contextmanager
def output_folder(out: str | Path) -> Iterator[Path]:
    """Lock output folder ``out`` (:func:`folder_lock`), clean what a killed command left in
    and beside it, create it and yield its path: for commands that write single files into
    it atomically where the folder cannot be replaced as a whole."""
    with folder_lock(out) as out:
        _recover(out)
        yield ensure_dir(out)


def _remove(p: Path) -> None:
    shutil.rmtree(p, ignore_errors=True) if p.is_dir() and not p.is_symlink() else \
        p.unlink(missing_ok=True)


def _recover(out: Path) -> None:
    """Clean what a killed transaction on ``out`` left (called with the lock held): stale
    staging folders go; a set moved aside goes too, or is moved back if ``out`` is missing
    (a kill between the two renames of the fallback swap)."""
    parent = out.parent
    stale_new = sorted(parent.glob(f".{glob.escape(out.name)}.new-*"))
    stale_old = sorted(parent.glob(f".{glob.escape(out.name)}.old-*"),
                       key=lambda p: p.stat().st_mtime)
    for p in stale_new:
        _remove(p)
    if not out.exists() and stale_old:
        os.rename(stale_old.pop(), out)  # the complete old set, back in place
    for p in stale_old:
        _remove(p)
    if out.is_dir():  # temp files of atomic_write from a killed process
        for p in out.iterdir():
            if _TEMP_FILE.match(p.name):
                _remove(p)


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


# atomic_write's temp files (and the mkstemp names of earlier versions)
_TEMP_FILE = re.compile(r"^\..+\.tmp(\.[^.]*)?$")


def _matches(name: str, patterns: Iterable[str]) -> bool:
    return any(fnmatch.fnmatchcase(name, pat) for pat in patterns)


def _owned(name: str, patterns: Iterable[str]) -> bool:
    return _matches(name, patterns) or bool(_TEMP_FILE.match(name))


def read_manifest(out: str | Path) -> set[str] | None:
    """The names listed in ``out``'s manifest (the files tdcac-arm wrote there), or None
    where it has none (a folder of an earlier version, or not written by tdcac-arm)."""
    try:
        data = json.loads((Path(out) / MANIFEST).read_text(encoding="utf-8"))
        files = data["files"]
        if data.get("written_by") != "tdcac_arm" or not isinstance(files, list):
            return None
        return {f for f in files if isinstance(f, str) and "/" not in f}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _provably_ours(path: str) -> bool:
    """A result .npz of tdcac_arm (its ``__meta__`` records a tdcac_arm version): the only
    files a folder without a manifest loses on a rerun."""
    import zipfile

    if not path.endswith(".npz"):
        return False
    try:
        with zipfile.ZipFile(path) as zf:
            with zf.open("__meta__.npy") as fh:
                import numpy as np

                meta = json.loads(str(np.lib.format.read_array(fh, allow_pickle=False)))
        return isinstance(meta, dict) and "tdcac_arm" in (meta.get("versions") or {})
    except Exception:  # noqa: BLE001 (anything unreadable is not provably ours)
        return False


@contextlib.contextmanager
def output_transaction(out: str | Path, owned: Iterable[str]) -> Iterator[Path]:
    """Write an output folder as a whole: yields a fresh staging folder to write into;
    on success it replaces ``out``, on any exception (Ctrl-C included) ``out`` is untouched.

    ``owned``: glob patterns of the files this command writes (``result*.npz``, ...).
    Every transaction records the files it wrote in a manifest, ``.tdcac-outputs.json``
    inside the folder. Entries of the old ``out`` matching ``owned`` *and* listed in its
    manifest are dropped (a rerun with fewer controllers leaves no old
    ``result_<name>.npz``); in a folder without a manifest only result .npz files that
    tdcac_arm provably wrote (their ``__meta__`` says so) are dropped. Every other entry (a
    user's ``result_mine.npz`` or notes, another command's ``sweep.json``) is carried into
    the new set as a hard link; a file the command writes under the same name replaces it.

    Steps and what a kill at each leaves (the folder lock is held throughout):

    1. check ``out`` (:func:`check_out`), lock, clean what an earlier killed run left
       (:func:`_recover`), create the stage ``.NAME.new-XXXX`` beside ``out``. Killed here
       or while writing: ``out`` is the old set; the stage is removed by the next run.
    2. write the manifest, fsync the stage (every file was fsynced by :func:`atomic_write`).
    3. swap, with SIGINT and SIGTERM blocked. On Linux one ``renameat2(RENAME_EXCHANGE)``:
       ``out`` is the old set before and the new set after, there is no moment between.
       Elsewhere two renames: ``out`` -> ``.NAME.old-XXXX`` then stage -> ``out``; only a
       SIGKILL or power loss between them leaves ``out`` missing for a reader, with the
       complete old set in ``.NAME.old-XXXX``, which the next run moves back.
    4. delete the old set (now hidden). Killed here: a partly deleted hidden folder, which
       the next run removes; ``out`` is the complete new set.
    """
    patterns = list(owned)
    with folder_lock(out, whole=True) as out:
        _recover(out)
        stage = out.parent / f".{out.name}.new-{secrets.token_hex(4)}"
        try:
            os.mkdir(stage, 0o777)  # the kernel applies the umask, as for any new folder
        except OSError as exc:
            raise ConfigError("--out", str(out), f"cannot create the staging folder beside "
                              f"it ({exc.strerror or exc}); its parent must be writable") from None
        try:
            previous = read_manifest(out) if out.is_dir() else None
            carried: dict[str, int] = {}  # name -> inode in the stage
            if out.is_dir():
                for entry in os.scandir(out):
                    name = entry.name
                    if name == MANIFEST or _TEMP_FILE.match(name):
                        continue
                    if _matches(name, patterns) and (
                            name in previous if previous is not None else
                            entry.is_file(follow_symlinks=False) and _provably_ours(entry.path)):
                        continue
                    if entry.is_dir(follow_symlinks=False):
                        shutil.copytree(entry.path, stage / name, symlinks=True,
                                        copy_function=_link_or_copy)
                    elif entry.is_symlink():
                        os.symlink(os.readlink(entry.path), stage / name)
                    elif _matches(name, patterns):  # a user's file under a name the
                        shutil.copy2(entry.path, stage / name)  # command may write: a copy,
                    else:  # so that writing it in the stage can never change the old set
                        _link_or_copy(entry.path, str(stage / name))
                    carried[name] = os.lstat(stage / name).st_ino
            yield stage
            ours = {name for name in carried if previous and name in previous}
            for entry in os.scandir(stage):
                if entry.name != MANIFEST and carried.get(entry.name) != \
                        entry.inode():
                    ours.add(entry.name)  # written by this command
            atomic_write_text(stage / MANIFEST, json.dumps(
                {"written_by": "tdcac_arm", "files": sorted(ours)}, indent=1) + "\n")
            if out.is_dir():
                os.chmod(stage, out.stat().st_mode & 0o7777)  # keep the folder's mode
            _fsync(stage)
            _swap(stage, out)
        except BaseException:
            _remove(stage)
            raise


def _swap(stage: Path, out: Path) -> None:
    """Step 3-4 of :func:`output_transaction`."""
    blockable = hasattr(signal, "pthread_sigmask")
    if blockable:
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        if not out.exists():
            os.rename(stage, out)
            aside = None
        elif _exchange(stage, out):
            aside = stage  # the stage's name now holds the old set
        else:
            aside = out.parent / f".{out.name}.old-{secrets.token_hex(4)}"
            os.rename(out, aside)
            try:
                os.rename(stage, out)
            except OSError:
                os.rename(aside, out)  # put the old set back before reporting
                raise
        _fsync(out.parent)
    finally:
        if blockable:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
    if aside is not None:
        _remove(aside)
