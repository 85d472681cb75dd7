"""Measured friction data for identification: reading CSV / CSV.gz logs of one joint, or
of a whole arm whose friction is the logged torque minus Pinocchio's inverse dynamics.

One-joint files have a header row and columns for time, position, optionally velocity and
acceleration (accepted, not used: no friction model here depends on it), and the friction
torque. The shared data set's names (``time_s``, ``q_rad``,
``dq_rad_s``, ``ddq_rad_s2``, ``tau_friction_Nm``) and a few common ones are recognised
(:data:`ROLE_NAMES`); any other through a mapping ``{role: column}`` (roles: time,
position, velocity, acceleration, torque; each its own column, two recognised names for one
role are refused rather than guessed). The separator (",", ";" or tab) is read off the
header line, "#" lines before it are comments; cells must be finite, |x| <= MAX_ABS.

Arm files (:func:`read_arm_log`) hold, for every joint NAME of the robot, columns
``q_NAME``, ``dq_NAME``, optionally ``ddq_NAME``, and ``tau_NAME`` (the joint torque the
drive applied), plus a time column; the mapping then names prefixes (``position=pos_``).
Friction of joint j = tau_j - RNEA(q, dq, ddq)_j, with the robot's armature included in
the mass matrix (as the plant steps it).

Missing velocity (acceleration) is the derivative of position (velocity) by
``numpy.gradient`` on the logged time stamps: second-order central differences inside,
one-sided at both ends, exact for a quadratic on an irregular grid. It amplifies
quantisation noise by about 1/dt, which the stick threshold of tdcac_arm.identify
accounts for (it is set from the velocity's own noise).
"""

from __future__ import annotations

import csv
import gzip
import io
import math
import os
from array import array
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ._params import positive_int
from .errors import ConfigError, FormatError, UnknownNameError

__all__ = ["FrictionData", "ROLES", "ROLE_NAMES", "parse_columns", "read_friction_log",
           "read_arm_log", "arm_friction"]

ROLES = ("time", "position", "velocity", "acceleration", "torque")
# recognised column names per role (case-insensitive), the shared data set's first
ROLE_NAMES: dict[str, tuple[str, ...]] = {
    "time": ("time_s", "time", "t"),
    "position": ("q_rad", "q_m", "q", "position", "pos"),
    "velocity": ("dq_rad_s", "dq_m_s", "dq", "qd", "qdot", "v", "velocity"),
    "acceleration": ("ddq_rad_s2", "ddq_m_s2", "ddq", "qdd", "qddot", "a", "acceleration"),
    "torque": ("tau_friction_nm", "tau_friction_n", "tau_friction", "friction", "tau_f",
               "tau", "torque"),
}
ARM_PREFIXES = {"position": "q_", "velocity": "dq_", "acceleration": "ddq_", "torque": "tau_"}
MAX_ROWS = 10_000_000  # a log beyond this is refused before it is parsed into memory
MAX_ABS = 1e100  # beyond it a value is no measurement, and sums of squares overflow


@dataclass(frozen=True)
class FrictionData:
    """One joint's logged motion and friction, one entry per sample.

    Attributes:
        name: the file name (shown in reports).
        t: time, s, strictly increasing.
        q: position, rad or m.
        v: velocity, rad/s or m/s (logged, or ``numpy.gradient(q, t)``).
        tau: friction torque, N*m or N, positive when opposing positive motion.
        velocity_source: "logged" or "differentiated".
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    velocity_source: str = "logged"

    def __post_init__(self) -> None:
        # built by hand through the API too: the reader's guarantees, checked once here
        # (equal 1-D float arrays, finite, time strictly increasing), so a fit never meets
        # an IndexError or a NaN deep inside the optimiser
        for f in ("t", "q", "v", "tau"):
            raw = getattr(self, f)
            try:
                a = np.array(raw, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"FrictionData.{f}", type(raw).__name__,
                                  "a 1-D array of numbers") from None
            if a.ndim != 1:
                raise ConfigError(f"FrictionData.{f}", f"shape {a.shape}", "a 1-D array")
            if not (np.isfinite(a).all() and (np.abs(a) <= MAX_ABS).all()):
                raise ConfigError(f"FrictionData.{f}", "a non-finite or huge value",
                                  f"finite numbers of magnitude <= {MAX_ABS:g}")
            object.__setattr__(self, f, a)
        n = {f: len(getattr(self, f)) for f in ("t", "q", "v", "tau")}
        if len(set(n.values())) != 1:
            raise ConfigError("FrictionData", n, "t, q, v and tau of one length")
        if n["t"] < 3:
            raise ConfigError("FrictionData.t", f"{n['t']} samples", "at least 3")
        if not (np.diff(self.t) > 0).all():
            raise ConfigError("FrictionData.t", "not increasing", "strictly increasing time")
        if self.velocity_source not in ("logged", "differentiated"):
            raise ConfigError("FrictionData.velocity_source", self.velocity_source,
                              "'logged' or 'differentiated'")

    @property
    def dt(self) -> np.ndarray:
        """Step before each sample, s (the first repeats the second)."""
        d = np.diff(self.t)
        return np.concatenate([d[:1], d]) if len(d) else np.ones(1)

    def every(self, k: int) -> "FrictionData":
        """Every k-th sample (a decimated copy, e.g. for a quick fit), k >= 1."""
        k = positive_int("k", k)
        return replace(self, t=self.t[::k], q=self.q[::k], v=self.v[::k], tau=self.tau[::k])


def parse_columns(text: str | Mapping[str, str] | None) -> dict[str, str]:
    """``"time=t,velocity=qd,torque=tau"`` (or a dict) -> {role: column}; ConfigError for an
    unknown role, an empty name or a role given twice."""
    if text is None:
        return {}
    if not isinstance(text, (str, Mapping)):
        raise ConfigError("columns", text, "a 'ROLE=NAME,...' string or a {role: column} "
                          "mapping")
    items = list(text.items()) if isinstance(text, Mapping) else \
        [tuple(p.split("=", 1)) if "=" in p else (p, "") for p in str(text).split(",") if p.strip()]
    out: dict[str, str] = {}
    for role, col in items:
        role, col = str(role).strip(), str(col).strip()
        if role not in ROLES:
            raise UnknownNameError("column role", role, ROLES)
        if not col:
            raise ConfigError("--columns", text, f"role {role!r} needs a column name: ROLE=NAME")
        if role in out:
            raise ConfigError("--columns", text, f"role {role!r} is given twice")
        if col.lower() in (c.lower() for c in out.values()):
            raise ConfigError("--columns", text, f"column {col!r} is named for two roles; "
                              f"each role needs its own column")
        out[role] = col
    return out


_SEPARATORS = (",", ";", "\t")


def _open_text(p: Path) -> Any:
    """The file as a text stream, gzip-decompressed when it starts with the gzip magic;
    streamed, so a huge or endless file is refused by the row / field limits, not by memory."""
    with p.open("rb") as fh:
        magic = fh.read(2)
    raw: Any = gzip.open(p, "rb") if magic == b"\x1f\x8b" else p.open("rb")
    return io.TextIOWrapper(raw, encoding="utf-8-sig", newline="")


def _read_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Header and float rows of a CSV or CSV.gz file (separator ",", ";" or tab, taken from
    the header line; lines starting with "#" before the header are comments); FormatError
    naming row and column."""
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError("file", path, "a file path (str or pathlib.Path)")
    p = Path(path)
    if not p.is_file():
        raise ConfigError("file", str(path), "does not exist or is not a regular file")
    try:
        with _open_text(p) as fh:
            return _parse_rows(p.name, fh)
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile, csv.Error) as exc:
        raise FormatError(f"{p.name}: cannot read it as CSV or gzip-compressed CSV ({exc})") \
            from None


def _parse_rows(fname: str, fh: Any) -> tuple[list[str], np.ndarray]:
    line_no, first = 0, ""
    for first in fh:
        line_no += 1
        if first.strip() and not first.lstrip().startswith("#"):
            break
    else:
        first = ""
    if not first.strip():
        raise FormatError(f"{fname}: empty file; expected a header row of column names")
    sep = next((c for c in _SEPARATORS if c in first), ",")
    header = [h.strip() for h in next(csv.reader([first], delimiter=sep))]
    if all(_is_float(h) for h in header if h):
        raise FormatError(f"{fname}: line {line_no} is numbers, not a header: the first "
                          f"line must name the columns (e.g. time_s,q_rad,dq_rad_s,"
                          f"tau_friction_Nm)")
    dup = sorted({h for h in header if [x.lower() for x in header].count(h.lower()) > 1})
    if dup or not all(header):
        raise FormatError(f"{fname}: the header names a column twice or leaves one unnamed "
                          f"({dup or header}); every column needs its own name")
    values = array("d")  # 8 bytes a cell (a list of float lists: ~40): 1e7 rows fit
    n_rows = 0
    for i, row in enumerate(csv.reader(fh, delimiter=sep), start=line_no + 1):
        if not row or not "".join(row).strip():
            continue
        if len(row) != len(header):
            raise FormatError(f"{fname}: row {i} has {len(row)} values, the header "
                              f"{len(header)} columns (separator {sep!r})")
        try:
            vals = [float(x) for x in row]
        except ValueError:
            bad = next(x for x in row if not _is_float(x))
            raise FormatError(f"{fname}: row {i}: {bad!r} is not a number") from None
        if not all(math.isfinite(x) and abs(x) <= MAX_ABS for x in vals):
            j = next(j for j, x in enumerate(vals) if not (math.isfinite(x) and abs(x) <= MAX_ABS))
            what = "not finite" if not math.isfinite(vals[j]) else \
                f"{vals[j]!r} exceeds the magnitude limit {MAX_ABS:g}"
            raise FormatError(f"{fname}: row {i}, column {header[j]!r}: {what}")
        values.extend(vals)
        n_rows += 1
        if n_rows > MAX_ROWS:
            raise FormatError(f"{fname}: more than {MAX_ROWS} rows")
    return header, np.frombuffer(values, dtype=float).reshape(n_rows, len(header)).copy()


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def _column(name: str, header: list[str], role: str, given: bool, required: bool
            ) -> int | None:
    """Index of ``role``'s column: the one named (``given``) or the first recognised name."""
    lower = [h.lower() for h in header]
    candidates = (name,) if given else ROLE_NAMES.get(role, (name,))
    found = [header[lower.index(c.lower())] for c in candidates if c.lower() in lower]
    if len(found) > 1:  # e.g. tau (the drive torque) beside tau_friction: do not guess
        raise ConfigError(f"columns.{role}", found, f"one {role} column; name the one to use "
                          f"with --columns {role}=NAME")
    if found:
        return header.index(found[0])
    if given:  # a column the user named must exist, even for an optional role
        raise UnknownNameError(f"{role} column", name, header)
    if not required:
        return None
    raise ConfigError(f"columns.{role}", None, f"no {role} column among {header}; name it with "
                      f"--columns {role}=NAME (recognised: {', '.join(ROLE_NAMES[role])})")


def _time(fname: str, t: np.ndarray, minimum: int = 3) -> np.ndarray:
    if len(t) < minimum:
        raise FormatError(f"{fname}: {len(t)} rows; at least {minimum} are needed")
    if not (np.diff(t) > 0).all():
        i = int(np.argmax(np.diff(t) <= 0)) + 3  # 1-based file line of the offending row
        raise FormatError(f"{fname}: time must increase strictly (row {i}: "
                          f"{float(t[i - 2])!r} after {float(t[i - 3])!r})")
    return t


def read_friction_log(path: str | Path, columns: str | Mapping[str, str] | None = None
                      ) -> FrictionData:
    """One joint's friction log (CSV or CSV.gz): see the module docstring for columns.

    Raises: ConfigError / UnknownNameError for a missing file or column, FormatError for a
    malformed file (row and column named)."""
    mapping = parse_columns(columns)
    header, table = _read_table(path)
    fname = Path(path).name
    idx = {r: _column(mapping.get(r, r), header, r, r in mapping,
                      r in ("time", "position", "torque")) for r in ROLES}
    used = [(r, i) for r, i in idx.items() if i is not None]
    for r, i in used:  # one column read as two quantities is a mislabelled file
        other = [o for o, k in used if k == i and o != r]
        if other:
            raise ConfigError(f"columns.{r}", header[i], f"a column other than the "
                              f"{other[0]} column (each role needs its own column; name "
                              f"them with --columns ROLE=NAME)")
    col = {r: None if i is None else table[:, i] for r, i in idx.items()}
    t = _time(fname, col["time"])  # type: ignore[arg-type]
    q = np.asarray(col["position"])
    v = col["velocity"]
    source = "logged"
    if v is None:
        v, source = np.gradient(q, t), "differentiated"
    return FrictionData(fname, t, np.asarray(q), np.asarray(v), np.asarray(col["torque"]),
                        source)


@dataclass(frozen=True)
class ArmLog:
    """An arm's log: time (T,), and q, dq, ddq, tau of shape (T, n) in robot joint order."""

    name: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    velocity_source: str


def read_arm_log(path: str | Path, robot: Any,
                 columns: str | Mapping[str, str] | None = None) -> ArmLog:
    """An arm's log for ``robot`` (a tdcac_arm.Robot): q_NAME, dq_NAME, [ddq_NAME], tau_NAME
    for every joint NAME and a time column; ``columns`` maps roles to other prefixes (and
    ``time`` to its column)."""
    mapping = parse_columns(columns)
    header, table = _read_table(path)
    fname = Path(path).name
    it = _column(mapping.get("time", "time"), header, "time", "time" in mapping, True)
    assert it is not None  # required: _column raised otherwise
    t = _time(fname, table[:, it])
    lower = {h.lower() for h in header}
    prefixes = {role: mapping.get(role, p) for role, p in ARM_PREFIXES.items()}
    for role, prefix in prefixes.items():
        other = [r for r, p in prefixes.items() if r != role and p.lower() == prefix.lower()]
        if other:
            raise ConfigError(f"columns.{role}", prefix, f"a prefix other than the {other[0]} "
                              f"prefix (each role needs its own columns)")
    arrays: dict[str, np.ndarray | None] = {}
    for role, prefix in prefixes.items():
        optional = role in ("velocity", "acceleration") and role not in mapping
        if optional and not any((prefix + j).lower() in lower for j in robot.joint_names):
            arrays[role] = None  # not logged: differentiated below
            continue
        # a role logged for some joints must be logged for all (a typo, not an absence)
        cols = [_column(prefix + j, header, role, True, True) for j in robot.joint_names]
        arrays[role] = table[:, [c for c in cols if c is not None]]
    q, tau = arrays["position"], arrays["torque"]
    assert q is not None and tau is not None
    dq, source = arrays["velocity"], "logged"
    if dq is None:
        dq, source = np.gradient(q, t, axis=0), "differentiated"
    ddq = arrays["acceleration"]
    if ddq is None:
        ddq = np.gradient(dq, t, axis=0)
    return ArmLog(fname, t, q, dq, ddq, tau, source)


def arm_friction(log: ArmLog, robot: Any, joint: str) -> FrictionData:
    """Friction of ``joint``: the logged torque minus Pinocchio's RNEA along the log
    (``robot.configuration`` maps joint coordinates to Pinocchio's configuration)."""
    import pinocchio as pin

    j = robot.joint_index(joint)
    model = robot.model
    data = model.createData()
    config = robot.configuration(log.q)
    rigid = np.array([pin.rnea(model, data, config[k], log.dq[k], log.ddq[k])[j]
                      for k in range(len(log.t))])
    return FrictionData(f"{log.name}:{joint}", log.t, log.q[:, j].copy(), log.dq[:, j].copy(),
                        log.tau[:, j] - rigid, log.velocity_source)
