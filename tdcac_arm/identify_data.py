"""Measured friction data for identification: reading CSV / CSV.gz logs of one joint, or
of a whole arm whose friction is the logged torque minus Pinocchio's inverse dynamics.

One-joint files have a header row and columns for time, position, optionally velocity and
acceleration (accepted, not used: no friction model here depends on it), and the friction
torque. The shared data set's names (``time_s``, ``q_rad``,
``dq_rad_s``, ``ddq_rad_s2``, ``tau_friction_Nm``) and a few common ones are recognised
(:data:`ROLE_NAMES`); any other through a mapping ``{role: column}`` (roles: time,
position, velocity, acceleration, torque).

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
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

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

    @property
    def dt(self) -> np.ndarray:
        """Step before each sample, s (the first repeats the second)."""
        d = np.diff(self.t)
        return np.concatenate([d[:1], d]) if len(d) else np.ones(1)

    def every(self, k: int) -> "FrictionData":
        """Every k-th sample (a decimated copy, e.g. for a quick fit)."""
        return replace(self, t=self.t[::k], q=self.q[::k], v=self.v[::k], tau=self.tau[::k])


def parse_columns(text: str | Mapping[str, str] | None) -> dict[str, str]:
    """``"time=t,velocity=qd,torque=tau"`` (or a dict) -> {role: column}; ConfigError for an
    unknown role, an empty name or a role given twice."""
    if text is None:
        return {}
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
        out[role] = col
    return out


def _read_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Header and float rows of a CSV or CSV.gz file; FormatError naming row and column."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("file", str(path), "does not exist or is not a file")
    try:
        raw = p.read_bytes()
        text = gzip.decompress(raw).decode("utf-8-sig") if raw[:2] == b"\x1f\x8b" \
            else raw.decode("utf-8-sig")
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as exc:
        raise FormatError(f"{p.name}: cannot read it as CSV or gzip-compressed CSV ({exc})") \
            from None
    rows = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(rows, [])]
    if not header or not any(header):
        raise FormatError(f"{p.name}: empty file; expected a header row of column names")
    values: list[list[float]] = []
    for i, row in enumerate(rows, start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) != len(header):
            raise FormatError(f"{p.name}: row {i} has {len(row)} values, the header "
                              f"{len(header)} columns")
        try:
            vals = [float(x) for x in row]
        except ValueError:
            bad = next(x for x in row if not _is_float(x))
            raise FormatError(f"{p.name}: row {i}: {bad!r} is not a number") from None
        if not all(map(math.isfinite, vals)):
            col = header[next(j for j, x in enumerate(vals) if not math.isfinite(x))]
            raise FormatError(f"{p.name}: row {i}, column {col!r}: not finite")
        values.append(vals)
        if len(values) > MAX_ROWS:
            raise FormatError(f"{p.name}: more than {MAX_ROWS} rows")
    return header, np.array(values, dtype=float).reshape(-1, len(header))


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


def _column(name: str, header: list[str], table: np.ndarray, role: str, given: bool,
            required: bool) -> np.ndarray | None:
    lower = [h.lower() for h in header]
    candidates = (name,) if given else ROLE_NAMES.get(role, (name,))
    for c in candidates:
        if c.lower() in lower:
            return table[:, lower.index(c.lower())]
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
        raise FormatError(f"{fname}: time must increase strictly (row {i}: {t[i - 2]!r} after "
                          f"{t[i - 3]!r})")
    return t


def read_friction_log(path: str | Path, columns: str | Mapping[str, str] | None = None
                      ) -> FrictionData:
    """One joint's friction log (CSV or CSV.gz): see the module docstring for columns.

    Raises: ConfigError / UnknownNameError for a missing file or column, FormatError for a
    malformed file (row and column named)."""
    mapping = parse_columns(columns)
    header, table = _read_table(path)
    fname = Path(path).name
    col = {r: _column(mapping.get(r, r), header, table, r, r in mapping,
                      r in ("time", "position", "torque")) for r in ROLES}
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
    t = _time(fname, _column(mapping.get("time", "time"), header, table, "time",  # type: ignore[arg-type]
                             "time" in mapping, True))
    arrays: dict[str, np.ndarray | None] = {}
    for role, prefix in ARM_PREFIXES.items():
        prefix = mapping.get(role, prefix)
        cols = [_column(prefix + j, header, table, role, True,
                        role in ("position", "torque")) for j in robot.joint_names]
        arrays[role] = None if any(c is None for c in cols) else np.stack(cols, axis=1)  # type: ignore[arg-type]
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
