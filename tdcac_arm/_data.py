"""Find the bundled data folders (robots/, trajectories/, scenarios/).

In a wheel they sit inside the package (tdcac_arm/robots, ...); in a source
checkout or an editable install they sit beside the package at the repo root.
"""

from __future__ import annotations

from pathlib import Path

from .errors import FormatError

_PKG = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The bundled folder ``name`` (``robots``, ``trajectories`` or ``scenarios``).

    Raises:
        FormatError: the folder is in neither place (a broken installation).
    """
    cands = (_PKG / name, _PKG.parent / name)
    for cand in cands:
        if cand.is_dir():
            return cand
    raise FormatError(f"bundled data folder {name!r} is missing (looked for "
                      f"{' and '.join(map(str, cands))}); reinstall tdcac_arm")


def bundled_names(folder: str, suffix: str = ".toml") -> list[str]:
    """Names (file stems) of the bundled files of one kind; none if the folder is missing
    or cannot be read."""
    try:
        return sorted(p.stem for p in data_dir(folder).glob(f"*{suffix}"))
    except (FormatError, OSError):
        return []
