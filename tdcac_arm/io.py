"""File I/O: atomic writes (a crash never leaves a half-written file where a good one was)
and reading TOML input files with errors that name the file."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Callable

from .errors import ConfigError, FormatError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["atomic_write", "atomic_write_text", "ensure_dir", "load_toml"]


def load_toml(path: Path | str, what: str = "file") -> dict:
    """Parse a TOML file, turning every failure into a FormatError naming ``what`` and the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise FormatError(f"{what} {str(p)!r} does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"{what} {str(p)!r} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise FormatError(f"{what} {str(p)!r} cannot be read: {exc}") from None


def ensure_dir(path: str | Path) -> Path:
    """Create ``path`` (and parents); ConfigError naming it if that is impossible."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("output directory", str(p), f"cannot be created ({exc.strerror})") from None
    if not os.access(p, os.W_OK):
        raise ConfigError("output directory", str(p), "is not writable")
    return p


def atomic_write(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` then rename the temp file over ``path``."""
    p = Path(path)
    ensure_dir(p.parent if str(p.parent) else ".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix, dir=p.parent)
    os.close(fd)
    try:
        writer(Path(tmp))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write`)."""

    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(path, write)
