"""The kernels' compiler: numba with an on-disk cache where one can be written.

Owns the choice of the compiled-code cache (numba's own places, a private per-user folder,
or none) so that no environment (HOME unset, read-only install, read-only TMPDIR) stops the
package at import; :mod:`tdcac_arm._kernels` decorates its kernels with :func:`_compiled`.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from typing import Any, Callable, Iterator

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a dependency, this keeps a fallback
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


# --------------------------------------------------------------------------- compiled-code cache
# numba's ``cache=True`` raises at import ("no locator available") when none of its places
# can be written: NUMBA_CACHE_DIR, the package's __pycache__ (read-only in a system or
# read-only site-packages), the user cache dir (HOME unset, missing or read-only). That
# stopped every command, so the kernels fall back to a private folder in the temporary
# directory and, failing that, are compiled in memory at each start. A cache only saves
# compilation time: the machine code and the numbers are the same either way.
CACHE_NUMBA_DEFAULT = "numba"  # cache_location(): numba's own places (see above)
_cache_location: str | bool | None = None  # numba default, a folder, False (none); None: undecided


def cache_location() -> str | bool | None:
    """Where the kernels' compiled code is cached: ``CACHE_NUMBA_DEFAULT`` (numba's own
    places), the path of the fallback folder in the temporary directory, or False (compiled
    in memory, nothing written). None before the first kernel is defined."""
    return _cache_location


def _writable_dir(path: str) -> bool:
    """True if ``path`` is (or can be made) a folder a file can be written in: numba's test."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _private_temp_cache() -> str | None:
    """A per-user cache folder in the temporary directory, or None if there is none.

    Refused unless the folder is a real directory owned by this user and writable by no one
    else: numba's cache files are pickles, so loading one planted by another user in a
    shared /tmp would run their code.
    """
    try:
        base = tempfile.gettempdir()  # TMPDIR, else /tmp, /var/tmp, the working directory
    except OSError:
        return None
    uid = os.getuid() if hasattr(os, "getuid") else None
    path = os.path.join(base, "tdcac_arm-numba-cache" + (f"-{uid}" if uid is not None else ""))
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode):  # a symlink or a file in its place
        return None
    if uid is not None and (st.st_uid != uid or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)):
        return None
    return path if _writable_dir(path) else None


@contextlib.contextmanager
def _numba_cache_dir(path: str) -> Iterator[None]:
    """Point numba's cache at ``path`` while kernels are defined, then restore the setting.

    numba reads ``config.CACHE_DIR`` once per function, when it looks for a cache location,
    so the kernels keep this folder while the user's own numba code is left alone.
    """
    from numba.core import config as numba_config

    config: Any = numba_config  # settings filled in at run time, unknown to type checkers
    old = config.CACHE_DIR
    config.CACHE_DIR = path
    try:
        yield
    finally:
        config.CACHE_DIR = old


def _cached(func: Callable, location: str | bool) -> Any:
    """``njit(cache=True)(func)`` at ``location``; raises RuntimeError if numba finds no place."""
    if location is False:
        return njit(func)
    if location == CACHE_NUMBA_DEFAULT:
        return _tolerate_cache_faults(njit(cache=True)(func))
    with _numba_cache_dir(str(location)):
        return _tolerate_cache_faults(njit(cache=True)(func))


def _tolerate_cache_faults(dispatcher: Any) -> Any:
    """A cache that breaks after import (disk full, folder removed, a truncated or foreign
    index file) costs a recompilation, never the run."""
    cache: Any = getattr(dispatcher, "_cache", None)
    load = getattr(cache, "load_overload", None)
    save = getattr(cache, "save_overload", None)
    if load is None or save is None:  # another numba version: keep its behaviour
        return dispatcher

    def load_overload(sig: Any, target_context: Any) -> Any:
        try:
            return load(sig, target_context)
        except Exception:  # any unreadable entry: None makes numba compile afresh
            return None

    def save_overload(sig: Any, data: Any) -> None:
        try:
            save(sig, data)
        except Exception:  # the compiled code is kept; stop trying to write
            cache.disable()

    cache.load_overload = load_overload
    cache.save_overload = save_overload
    return dispatcher


def _cache_candidates() -> Iterator[str]:
    """Cache places in order of preference; the temporary folder is made only if needed."""
    yield CACHE_NUMBA_DEFAULT
    temp = _private_temp_cache()
    if temp is not None:
        yield temp


def _compiled(func: Callable) -> Any:
    """The kernels' decorator: numba with an on-disk cache where one can be written.

    The first kernel decides the place (numba's own, else the private temporary folder,
    else none) and the others follow, so one import writes to one place.
    """
    global _cache_location
    if _cache_location is None:
        for location in _cache_candidates():
            try:
                compiled = _cached(func, location)
            except RuntimeError:  # "cannot cache function ...: no locator available"
                continue
            _cache_location = location
            return compiled
        _cache_location = False
    try:
        return _cached(func, _cache_location)
    except RuntimeError:  # the place vanished since the first kernel
        return njit(func)
