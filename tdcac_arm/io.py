"""File I/O: atomic file writes, strict JSON, output paths checked, and reading TOML input
files with errors that name the file.

Crash guarantee (SIGINT, SIGTERM, SIGKILL, power loss): after :func:`atomic_write` the file
at ``path`` is the complete old or the complete new one (temp file in the same folder, fsync,
rename over the target). Whole output folders: :mod:`tdcac_arm.outdir`.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import stat
import sys
from pathlib import Path
from typing import Any, Callable

from .errors import ConfigError, FormatError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["atomic_write", "atomic_write_text", "ensure_dir", "load_toml", "strict_json",
           "json_safe", "check_path"]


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
