"""A joint reference read from a file of samples (CSV with a header, or NPZ).

Columns: ``time`` (s, increasing), one per joint named as the robot's joints (rad or m),
optionally ``<joint>_vel`` (per s) and, with it, ``<joint>_acc`` (per s^2), for every joint
or for none. Between the samples the reference is a piecewise polynomial matching the
file at every sample: the positions, and the velocities and accelerations where given
(scipy ``BPoly.from_derivatives``: cubic Hermite with velocities, quintic with both);
without velocities a C2 cubic spline (``CubicSpline``, not-a-knot) gives them. It is never
extrapolated: a time outside the file's span is refused.
"""

from __future__ import annotations

import csv
import gzip
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn, Sequence

import numpy as np

from ..errors import ConfigError
from .base import Trajectory

__all__ = ["Samples", "read_columns", "write_csv", "VEL_SUFFIX", "ACC_SUFFIX"]

VEL_SUFFIX, ACC_SUFFIX = "_vel", "_acc"
MAX_ROWS = 10**7  # a larger file is refused (it would take GBs as floats)


def read_columns(path: Path) -> dict[str, np.ndarray]:
    """The named columns of a CSV (header row, then numbers; ``.csv.gz``: gzip-compressed) or
    NPZ (1-D arrays of real numbers) file; ConfigError naming the row and column of a bad
    cell, a duplicated column name or an unreadable file."""
    if not path.is_file():
        raise ConfigError("trajectory.file", str(path), "an existing CSV or NPZ file")
    if path.suffix.lower() == ".npz":
        return _read_npz(path)
    return _read_csv(path)


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):  # a bare .npy array named .npz
            raise ValueError("not an NPZ archive of named arrays (np.savez)")
        with z:
            raw = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ConfigError("trajectory.file", str(path), f"a readable NPZ file ({exc})") from None
    for k, v in raw.items():
        if v.dtype.kind not in "fiu":  # complex would lose its imaginary part, text be parsed
            raise ConfigError(f"trajectory.file {path.name}: array {k}", str(v.dtype),
                              "real numbers (a float or integer array; not complex, boolean, "
                              "text or objects)")
        if v.ndim != 1:
            raise ConfigError(f"trajectory.file {path.name}: array {k}", list(v.shape),
                              "1-D arrays, one per column")
    return {k: v.astype(float) for k, v in raw.items()}


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    gz = path.suffix.lower() == ".gz"
    try:
        with (gzip.open(path, "rt", encoding="utf-8-sig", newline="") if gz else
              open(path, newline="", encoding="utf-8-sig")) as fh:
            lines: list[tuple[int, str]] = []
            for i, line in enumerate(fh, 1):
                if line.strip() and not line.lstrip().startswith("#"):
                    lines.append((i, line))
                    if len(lines) > MAX_ROWS + 1:  # stop reading: refused below
                        break
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        what = "gzip-compressed UTF-8 CSV" if gz else "UTF-8 CSV"
        raise ConfigError("trajectory.file", str(path), f"a readable {what} file ({exc})") from None
    if len(lines) < 2 or len(lines) > MAX_ROWS + 1:
        raise ConfigError("trajectory.file", str(path), f"a header row and 1 to {MAX_ROWS} rows")
    head = [h.strip() for h in next(csv.reader([lines[0][1]]))]
    sep = next((c for c in ";\t" if len(head) == 1 and c in head[0]), None)
    if sep is not None:
        raise ConfigError(f"trajectory.file {path.name}: header", head[0], "comma-separated "
                          f"names (this header is separated by {sep!r})")
    seen: set[str] = set()
    for h in head:
        if not h or h in seen:
            raise ConfigError(f"trajectory.file {path.name}: header", h, "a name per column, "
                              "each once (time, <joint>, <joint>_vel, <joint>_acc)")
        seen.add(h)
    body = [line for _, line in lines[1:]]
    try:  # numpy's C parser: a 10^6-row log in about a second
        data = np.loadtxt(body, delimiter=",", dtype=float, ndmin=2, comments=None,
                          quotechar='"')
    except ValueError:
        data = None
    if data is None or data.shape[1] != len(head):
        _bad_cell(path, head, lines[1:])
    return {h: data[:, i] for i, h in enumerate(head)}


def _bad_cell(path: Path, head: list[str], rows: list[tuple[int, str]]) -> NoReturn:
    """The ConfigError for the first row of ``rows`` ((line, text)) that is not as many
    numbers as ``head`` has names."""
    for k, (line, text) in enumerate(rows, 1):
        cells = next(csv.reader([text]))
        where = f"trajectory.file {path.name}: row {k} (line {line})"
        if len(cells) != len(head):
            raise ConfigError(where, f"{len(cells)} values", f"{len(head)} comma-separated "
                              f"values, as many as names in the header ({', '.join(head)})")
        for name, cell in zip(head, cells):
            try:
                float(cell)
            except ValueError:
                raise ConfigError(f"{where}, column {name}", cell, "a number") from None
    raise ConfigError(f"trajectory.file {path.name}", str(path), "numbers below the header row")


def write_csv(path: str | Path, t: np.ndarray, q: np.ndarray, joint_names: Sequence[str],
              qd: np.ndarray | None = None, qdd: np.ndarray | None = None) -> Path:
    """Write samples in this module's CSV format (repr precision: read back exactly)."""
    from ..io import atomic_write_text

    head = ["time", *joint_names]
    cols = [np.asarray(t, float)[:, None], np.asarray(q, float)]
    for arr, suffix in ((qd, VEL_SUFFIX), (qdd, ACC_SUFFIX)):
        if arr is not None:
            head += [j + suffix for j in joint_names]
            cols.append(np.asarray(arr, float))
    table = np.hstack(cols)
    lines = [",".join(head), *(",".join(repr(float(x)) for x in row) for row in table)]
    return atomic_write_text(path, "\n".join(lines) + "\n")


@dataclass(frozen=True)
class Samples(Trajectory):
    """Samples of q (and optionally qdot, qddot) at the file's times, interpolated.

    Attributes:
        file: where they came from (recorded in the metadata).
        times: (k,) s; positions (k, n); velocities, accelerations: (k, n) or None.
    """

    file: str
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    _poly: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def load(cls, path: str | Path, joint_names: Sequence[str]) -> "Samples":
        """Read ``path`` (CSV or NPZ) for the joints ``joint_names``."""
        p = Path(path)
        cols = read_columns(p)
        where = f"trajectory.file {p.name}"
        need = ["time", *joint_names]
        missing = [c for c in need if c not in cols]
        if missing:
            raise ConfigError(where, sorted(cols), f"columns time and one per joint named as "
                              f"the robot's joints ({', '.join(joint_names)}); missing: "
                              f"{', '.join(missing)}")
        known = set(need) | {j + s for j in joint_names for s in (VEL_SUFFIX, ACC_SUFFIX)}
        extra = sorted(set(cols) - known)
        if extra:
            raise ConfigError(where, extra[0], "unknown column; allowed: time, <joint>, "
                              f"<joint>{VEL_SUFFIX}, <joint>{ACC_SUFFIX}")

        def block(suffix: str) -> np.ndarray | None:
            have = [j + suffix in cols for j in joint_names]
            if not any(have):
                return None
            if not all(have):
                j = joint_names[have.index(False)]
                raise ConfigError(where, f"no {j}{suffix}", f"<joint>{suffix} for every joint or "
                                  "for none")
            return np.column_stack([cols[j + suffix] for j in joint_names])

        vel, acc = block(VEL_SUFFIX), block(ACC_SUFFIX)
        if acc is not None and vel is None:
            raise ConfigError(where, f"<joint>{ACC_SUFFIX}", f"accelerations only together with "
                              f"velocities (<joint>{VEL_SUFFIX})")
        q = np.column_stack([cols[j] for j in joint_names])
        return cls.create(str(p), cols["time"], q, vel, acc)

    @classmethod
    def create(cls, file: str, times: Any, positions: Any, velocities: Any = None,
               accelerations: Any = None) -> "Samples":
        """Validated samples: finite, times strictly increasing, at least 2 (4 without
        velocities: the not-a-knot spline needs them), the first at t <= 0."""
        t = np.asarray(times, float)
        arrays = [np.asarray(a, float) for a in (positions, velocities, accelerations)
                  if a is not None]
        where = f"trajectory.file {Path(file).name}"
        need = 2 if velocities is not None else 4
        if t.ndim != 1 or len(t) < need or any(a.shape != arrays[0].shape or a.ndim != 2
                                                or len(a) != len(t) for a in arrays):
            raise ConfigError(where, f"{t.size} samples", f"at least {need} rows, one value per "
                              "column in each")
        for name, a in (("time", t), *zip(("positions", "velocities", "accelerations"), arrays)):
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                raise ConfigError(f"{where}: {name} at row {int(bad[0][0]) + 1}", float(
                    a[tuple(bad[0])]), "finite numbers")
        steps = np.flatnonzero(np.diff(t) <= 0)
        if steps.size:
            i = int(steps[0]) + 1
            raise ConfigError(f"{where}: time at row {i + 1}", float(t[i]), f"times must increase "
                              f"(> {t[i - 1]:g} s, the row before)")
        if t[0] > 0:
            raise ConfigError(f"{where}: first time", float(t[0]), "<= 0 s: the run starts at "
                              "t = 0 and a reference is never extrapolated")
        from scipy.interpolate import BPoly, CubicSpline

        q, *rest = arrays
        poly = (CubicSpline(t, q) if not rest else
                BPoly.from_derivatives(t, np.stack([q, *rest], axis=1)))
        vel = rest[0] if rest else None
        acc = rest[1] if len(rest) > 1 else None
        return cls(file, t, q, vel, acc, _poly=poly)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.positions.shape[1])

    @property
    def time_range(self) -> tuple[float, float]:
        """(first, last) sample time, s: the reference is defined only inside."""
        return float(self.times[0]), float(self.times[-1])

    @property
    def max_frequency_hz(self) -> None:
        """None: a file's frequency content is not known (its own Nyquist frequency 1 / (2 min
        dt) would refuse a log sampled at the controller rate, the common case), so it is
        not checked against the controller's Nyquist frequency."""
        return None

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference at time t (s) inside :attr:`time_range`; ConfigError outside."""
        t = np.asarray(t, float)
        lo, hi = self.time_range
        out = (t < lo) | (t > hi)
        if out.any():
            bad = float(t[out].max() if (t > hi).any() else t[out].min())
            raise ConfigError("duration", bad, f"the reference from {Path(self.file).name} is "
                              f"defined from {lo:g} to {hi:g} s only (never extrapolated): "
                              "shorten the run or extend the file")
        flat = t.reshape(-1)
        shape = t.shape[:-1] + (self.n,) if t.ndim else (self.n,)
        vals = [self._poly(flat, nu).reshape(shape) for nu in (0, 1, 2)]
        return vals[0], vals[1], vals[2]

    def to_dict(self) -> dict:
        """Plain data: the file and what it held (not the samples themselves)."""
        return {"type": "samples", "file": self.file, "samples": int(len(self.times)),
                "time_range": list(self.time_range),
                "derivatives": "file" if self.velocities is not None else "cubic spline",
                "accelerations": "file" if self.accelerations is not None else "interpolant"}
