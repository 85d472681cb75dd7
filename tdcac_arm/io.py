"""File I/O: atomic file writes, output folders replaced as a whole (a transaction), strict
JSON, and reading TOML input files with errors that name the file.

Crash guarantees (SIGINT, SIGTERM, SIGKILL, power loss):

* :func:`atomic_write`: the file at ``path`` is the complete old or the complete new one
  (temp file in the same folder, fsync, rename over the target).
* :func:`output_transaction`: the folder ``out`` holds the complete old or the complete
  new set of files. Everything is written into a hidden sibling ``.NAME.new-XXXX`` and
  swapped in at the end; see its docstring for the crash windows. Each output folder has a
  lock file ``.NAME.lock`` beside it, so two commands never write into one folder at once.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fnmatch
import glob
import json
import math
import os
import re
import secrets
import shutil
import signal
import stat
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from .errors import ConfigError, FormatError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["atomic_write", "atomic_write_text", "ensure_dir", "load_toml", "output_transaction",
           "folder_lock", "output_folder", "strict_json", "json_safe", "check_out", "check_path",
           "read_manifest", "replaces_cwd", "MANIFEST"]


def load_toml(path: Path | str, what: str = "file") -> dict:
    """Parse a TOML file (UTF-8, a leading byte-order mark allowed), turning every failure
    into a FormatError naming ``what`` and the file."""
    if str(path) == "":
        raise FormatError(f"{what} path is empty: give a file name")
    p = Path(path)
    try:
        # a FIFO or device is refused before it is opened (a FIFO without a writer would
        # block forever, /dev/zero never ends); O_NONBLOCK for the race of a swapped file
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
                raise FormatError(f"{what} {str(p)!r} is {kind}: give a TOML file")
            if st.st_size > MAX_TOML_BYTES:
                raise FormatError(f"{what} {str(p)!r} is too large: {st.st_size} bytes; at most "
                                  f"{MAX_TOML_BYTES} bytes (16 MiB) are read")
            with os.fdopen(fd, "rb", closefd=False) as fh:
                data = fh.read(MAX_TOML_BYTES + 1)
        finally:
            os.close(fd)
        if len(data) > MAX_TOML_BYTES:
            raise FormatError(f"{what} {str(p)!r} is too large: more than {MAX_TOML_BYTES} bytes "
                              "(16 MiB)")
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise FormatError(f"{what} {str(p)!r} does not exist") from None
    except IsADirectoryError:
        raise FormatError(f"{what} {str(p)!r} is a directory: give a TOML file") from None
    except UnicodeDecodeError as exc:
        raise FormatError(f"{what} {str(p)!r} is not valid TOML: not UTF-8 ({exc})") from None
    except OSError as exc:
        raise FormatError(f"{what} {str(p)!r} cannot be read: {exc}") from None
    try:
        # editors on Windows write a BOM; TOML itself does not allow one
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(f"{what} {str(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise FormatError(f"{what} {str(p)!r} is nested too deeply (arrays or tables inside "
                          "each other hundreds of levels deep)") from None


MAX_TOML_BYTES = 16 * 1024 * 1024  # longest input TOML file read (16 MiB)


_NAME_MAX, _PATH_MAX = 255, 4096


def check_path(path: Any, what: str = "--out") -> Path:
    """``path`` as a Path, refused with a ConfigError naming ``what`` when no file system
    accepts it: not a path, a NUL byte, a component longer than 255 bytes, over 4096 bytes."""
    try:
        text = os.fspath(path)
    except TypeError:
        raise ConfigError(what, repr(path), "a file system path") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    shown = text if len(text) <= 80 else text[:60] + "..."
    if "\x00" in text:
        raise ConfigError(what, shown.replace("\x00", "\\x00"), "must not contain a NUL byte")
    if not text:
        raise ConfigError(what, "", "a non-empty path")
    for comp in Path(text).parts:
        n = len(os.fsencode(comp))
        if n > _NAME_MAX:
            raise ConfigError(what, shown, f"has a name of {n} bytes; at most {_NAME_MAX} "
                              "bytes per folder or file name")
    if len(os.fsencode(os.path.abspath(text))) > _PATH_MAX:
        raise ConfigError(what, shown, f"is longer than {_PATH_MAX} bytes")
    return Path(text)


def _file_ancestor(p: Path) -> Path | None:
    """The nearest existing ancestor of ``p`` if it is not a folder (a file), else None."""
    for a in Path(os.path.abspath(p)).parents:
        if os.path.lexists(a):
            return None if a.is_dir() else a
    return None


def ensure_dir(path: str | Path) -> Path:
    """Create ``path`` (and parents); ConfigError naming it if that is impossible."""
    p = check_path(path, "output directory")
    if p.exists() and not p.is_dir():
        raise ConfigError("output directory", str(p), "cannot be created: it is a file; "
                          "expected a folder")
    bad = _file_ancestor(p)
    if bad is not None:
        raise ConfigError("output directory", str(p), f"cannot be created: its parent "
                          f"{str(bad)!r} is a file")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("output directory", str(p),
                          f"cannot be created ({exc.strerror or exc})") from None
    if not os.access(p, os.W_OK):
        raise ConfigError("output directory", str(p), "is not writable")
    return p


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot fsync a directory
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)``, fsync, then rename the temp file over ``path``.

    The temp file is created with mode 0666 and the kernel applies the umask, so the
    result has the usual file mode without touching the process umask (``os.umask`` is
    process-wide: reading it by setting it races with other threads). A path no file can
    have (a folder, a NUL byte, a name too long) is a ConfigError before anything is
    created."""
    p = check_path(path, "output file")
    if p.is_dir():
        raise ConfigError("output file", str(p), "is a folder; expected a file path")
    ensure_dir(p.parent if str(p.parent) else ".")
    while True:
        tmp = p.parent / f".{p.name[:200]}.{os.getpid()}-{secrets.token_hex(4)}.tmp{p.suffix[:16]}"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:  # pragma: no cover (a 32-bit random name collided)
            continue
    try:
        writer(tmp)
        _fsync(tmp)
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write`)."""

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(path, write)


# ------------------------------------------------------------------------ strict JSON
def json_safe(obj: Any, path: str = "", reasons: dict[str, str] | None = None) -> Any:
    """``obj`` as plain JSON data: numpy scalars and arrays to Python, tuples to lists,
    every NaN or infinity to None with ``reasons[json_path] = "NaN"``, ``"Infinity"`` or
    ``"-Infinity"``."""
    reasons = {} if reasons is None else reasons
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        obj = obj.tolist()  # numpy scalar or array
    if isinstance(obj, float) and not math.isfinite(obj):
        reasons[path or "$"] = "NaN" if math.isnan(obj) else ("Infinity" if obj > 0 else "-Infinity")
        return None
    if isinstance(obj, dict):
        return {str(k): json_safe(v, f"{path}.{k}" if path else str(k), reasons)
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, f"{path}[{i}]", reasons) for i, v in enumerate(obj)]
    return obj


def strict_json(obj: Any, **kw: Any) -> str:
    """``json.dumps`` that never writes NaN or Infinity (``allow_nan=False``): such values
    become null, and a dict gets a ``"null_reasons"`` entry naming each (JSON path -> what
    the value was)."""
    reasons: dict[str, str] = {}
    data = json_safe(obj, reasons=reasons)
    if reasons and isinstance(data, dict):
        data = {**data, "null_reasons": {**data.get("null_reasons", {}),
                                         **{k: f"not a finite number ({v})"
                                            for k, v in reasons.items()}}}
    return json.dumps(data, allow_nan=False, **kw)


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
