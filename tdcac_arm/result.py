"""Simulation result, its metrics, and .npz save/load with metadata.

The metrics records (Metrics, summary_row, divergence_info) live in tdcac_arm.metrics and
are re-exported here."""

from __future__ import annotations

import json
import os
import stat
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, DivergenceError, FormatError
from .io import atomic_write
from .metrics import Metrics, _esc, _num, divergence_info, summary_row

__all__ = ["Result", "Metrics", "summary_row", "divergence_info", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_META_MAX = 16 * 2**20  # bytes of the __meta__ record read at most (a result's is ~ kB)
_FINITE = ("t", "q", "q_ref")  # simulate logs only samples where these are finite
_ARRAYS = ("t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
           "friction_torque")
_OPTIONAL = ("stop_torque",)  # arrays files written before them lack (read as zeros)


@dataclass(frozen=True)
class Result:
    """Logged closed-loop run; arrays are (N, n) per sample t_k (shape (N,) for t).

    ``friction_torque`` and ``stop_torque`` (the joint-limit hard stops' torque; zeros when
    not given) are averages over each controller period, N*m or N, positive when opposing
    positive motion (a lower stop's is <= 0)."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_ref: np.ndarray
    qdot_ref: np.ndarray
    command: np.ndarray
    applied_command: np.ndarray
    applied_torque: np.ndarray
    friction_torque: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    joint_names: list[str] = field(default_factory=list)
    metadata: dict = field(default_factory=dict)
    diverged: DivergenceError | None = None
    stop_torque: np.ndarray = None  # type: ignore[assignment]  # zeros when not given

    def __post_init__(self) -> None:
        if self.stop_torque is None:
            object.__setattr__(self, "stop_torque", np.zeros_like(self.friction_torque))

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = q_ref - q, rad or m."""
        return self.q_ref - self.q

    @property
    def H_hat(self) -> np.ndarray | None:
        """TDE estimate H_hat per sample (command units), for TDE controllers."""
        return self.signals.get("H_hat")

    @property
    def eps_hat(self) -> np.ndarray | None:
        """TDCAC's adaptive compensator eps_hat per sample (rad/s^2 or m/s^2)."""
        return self.signals.get("eps_hat")

    def reversal_times(self) -> list[np.ndarray]:
        """Per joint, the sample times where the reference velocity changes sign."""
        out = []
        for i in range(self.q.shape[1]):
            v = self.qdot_ref[:, i]
            idx = np.flatnonzero((v[:-1] > 0) & (v[1:] <= 0) | (v[:-1] < 0) & (v[1:] >= 0)) + 1
            out.append(self.t[idx])
        return out

    def metrics(self, settle: float = 0.0, window: float = 0.1) -> Metrics:
        """Tracking metrics after ``settle`` s (every sample if none is that late in a run
        that did not diverge; ``settle`` must be below the result's duration, else
        ConfigError); reversal errors within ``window`` s of a reference velocity reversal
        (see :class:`Metrics`)."""
        settle = _finite("settle", settle, 0.0, "a finite number of seconds >= 0")
        window = _finite("window", window, None, "a finite number of seconds > 0")
        duration = self._duration()
        if duration is not None and settle >= duration:
            raise ConfigError("settle", settle, f"must be below the result's duration "
                              f"({duration:g} s), seconds >= 0")
        e = self.error
        n = e.shape[1]
        div = self.diverged
        none: list[float | None] = [None] * n
        if len(self.t) == 0:
            when = (f"the run diverged at t = {div.t:g} s, before its first sample"
                    if div is not None else "the result holds no sample")
            return Metrics(list(self.joint_names), none, none, none, none, none, settle, window,
                           div is not None, f"no sample: {when}")
        mask = self.t >= settle
        before_settle = not mask.any()
        if before_settle:  # documented: no sample after settle -> every sample
            mask = np.ones_like(self.t, bool)
        es = e[mask]
        rev: list[float | None] = []
        for i, times in enumerate(self.reversal_times()):
            near = np.zeros_like(self.t, bool)
            for tr in times:
                near |= np.abs(self.t - tr) <= window
            near &= mask
            rev.append(float(np.abs(e[near, i]).max()) if near.any() else None)
        with np.errstate(over="ignore", invalid="ignore"):  # inf - inf: NaN, said by JSON
            tv = np.abs(np.diff(self.applied_command, axis=0)).sum(axis=0) if len(self.t) > 1 \
                else np.zeros(n)
        no_rev = [j for j, v in zip(self.joint_names, rev) if v is None]
        null_reason = (f"reversal_max_error is null for {_listed(no_rev)}: no reference "
                       f"velocity reversal at or after t = {settle:g} s") if no_rev else None
        coverage = None
        if div is not None:
            coverage = (f"diverged at t = {div.t:g} s: the metrics cover the {int(mask.sum())} "
                        f"logged samples from t = {float(self.t[mask][0]):g} s to before the "
                        "divergence (the diverging sample is not logged)"
                        + (f"; none was at or after settle = {settle:g} s, so every logged "
                           "sample counts" if before_settle else ""))
        with np.errstate(over="ignore"):  # a huge effort's RMS is inf (null in JSON)
            rms = np.sqrt((es**2).mean(axis=0)).tolist()
            effort = np.sqrt((self.applied_torque[mask] ** 2).mean(axis=0)).tolist()
        return Metrics(
            joints=list(self.joint_names), max_abs_error=np.abs(es).max(axis=0).tolist(),
            rms_error=rms, reversal_max_error=rev, effort_rms=effort,
            command_total_variation=tv.tolist(), settle=settle, window=window,
            diverged=div is not None, null_reason=null_reason, coverage=coverage)

    def _duration(self) -> float | None:
        """The simulated duration (s) from the metadata, else the logged time span."""
        meta = self.metadata if isinstance(self.metadata, dict) else {}
        d = meta.get("duration")
        if not isinstance(d, bool) and isinstance(d, (int, float)) and np.isfinite(d) and d > 0:
            return float(d)
        if len(self.t) > 1 and np.isfinite(self.t[-1] - self.t[0]) and self.t[-1] > self.t[0]:
            return float(self.t[-1] - self.t[0]) * len(self.t) / (len(self.t) - 1)
        return None

    def summary(self, settle: float = 0.0, window: float = 0.1,
                extra: tuple[str, ...] = ()) -> dict[str, Any]:
        """:func:`summary_row` of this run's :meth:`metrics` (``extra``: further
        :class:`Metrics` fields to include, e.g. ``("reversal_max_error",)``)."""
        m = self.metrics(settle=settle, window=window)
        own = [m.max_abs_error, *(getattr(m, k) for k in extra)]
        reason = m.null_reason if any(v is None for vals in own for v in vals) else None
        more = {"coverage": m.coverage} if m.coverage else {}
        return summary_row(m.max_abs_error, m.rms_error, self.diverged, reason,
                           **{k: getattr(m, k) for k in extra}, **more)

    def _repr_html_(self) -> str:
        """Jupyter's view: controller, robot, duration and, per joint, max |e| and RMS e over
        every sample in mrad (revolute) or mm (prismatic), and the divergence if any."""
        meta = self.metadata if isinstance(self.metadata, dict) else {}
        ctrl, robot = meta.get("controller"), meta.get("robot")
        ctrl = ctrl.get("name") if isinstance(ctrl, dict) else None
        robot = robot if isinstance(robot, dict) else {}
        kinds = robot.get("joint_types")
        kinds = list(kinds) if isinstance(kinds, (list, tuple)) else []
        n = self.q.shape[1] if self.q.ndim == 2 else 0
        names = list(self.joint_names)[:n] + [f"joint {i}" for i in range(len(self.joint_names), n)]
        N = len(self.t)
        duration = meta.get("duration")
        if isinstance(duration, bool) or not isinstance(duration, (int, float)):
            duration = float(self.t[-1] - self.t[0]) if N > 1 else None
        facts = [("controller", ctrl or "?"), ("robot", robot.get("name") or "?")]
        if meta.get("scenario"):
            facts.append(("scenario", meta["scenario"]))
        facts.append(("duration", f"{duration:g} s" if duration is not None else "?"))
        facts.append(("samples", f"{N}"))
        head = ", ".join(f"{_esc(k)} <b>{_esc(v)}</b>" for k, v in facts)
        mx = rms = np.full(n, np.nan)
        if N:
            e = np.abs(self.error)
            with np.errstate(invalid="ignore", over="ignore"):
                mx, rms = e.max(axis=0), np.sqrt((e**2).mean(axis=0))
        rows = []
        for i, name in enumerate(names):
            kind = kinds[i] if i < len(kinds) else "revolute"
            unit = "mm" if kind == "prismatic" else "mrad"
            vals = (f"{_num(mx[i] * 1e3)} {unit}", f"{_num(rms[i] * 1e3)} {unit}") if N \
                else ("n/a", "n/a")
            rows.append(f"<tr><td>{_esc(name)}</td><td>{_esc(kind)}</td><td>{vals[0]}</td>"
                        f"<td>{vals[1]}</td></tr>")
        notes = []
        if self.diverged is not None:
            d = self.diverged
            notes.append(f"diverged at t = {float(d.t):g} s, joint {d.joint}: {d.reason}")
        if not N:
            notes.append("no sample: the result holds no logged sample")
        foot = "".join(f'<p style="color:#b00">{_esc(x)}</p>' for x in notes)
        return (f'<div class="tdcac-result"><p><b>Result</b>: {head}</p>'
                "<table><thead><tr><th>joint</th><th>kind</th><th>max |e|</th>"
                f"<th>RMS e</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
                f"<small>over all {N} samples (metrics(settle=...) for a later window)"
                f"</small>{foot}</div>")

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write an .npz with every array and a JSON metadata record (atomic). A path no
        file can have (a NUL byte, a folder) is a ConfigError before anything is written."""
        _check_save_path(path)
        meta = {"format_version": FORMAT_VERSION, "joint_names": self.joint_names,
                "metadata": self.metadata, "versions": _versions(),
                "signals": sorted(self.signals),
                "diverged": None if self.diverged is None else {
                    "t": self.diverged.t, "joint": self.diverged.joint,
                    "reason": self.diverged.reason}}
        arrays = {k: getattr(self, k) for k in _ARRAYS + _OPTIONAL}
        arrays.update({f"signal_{k}": v for k, v in self.signals.items()})

        arrays["__meta__"] = np.array(json.dumps(meta, sort_keys=True))

        def write(tmp: Path) -> None:
            # np.savez stamps each member with the current time; a fixed stamp makes the
            # same run give a bit-identical file.
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                for key in sorted(arrays):
                    info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    with zf.open(info, "w", force_zip64=True) as fh:
                        np.lib.format.write_array(fh, np.asanyarray(arrays[key]),
                                                  allow_pickle=False)

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a file written by :meth:`save`; FormatError (one line) for anything else:
        missing, empty, truncated, foreign or inconsistent files."""
        p = Path(path)
        bad = f"result file {str(p)!r} is not a tdcac_arm result"
        try:
            _check_archive(p, bad)
            with zipfile.ZipFile(p) as zf:
                names = set(zf.namelist())
                if "__meta__.npy" in names and zf.getinfo("__meta__.npy").file_size > _META_MAX:
                    raise FormatError(f"{bad}: its __meta__ record is larger than "
                                      f"{_META_MAX // 2**20} MiB")
            with np.load(p, allow_pickle=False) as z:
                if not hasattr(z, "files"):
                    raise FormatError(f"{bad}: a single .npy array, not an .npz archive")
                if "__meta__" not in z.files:
                    raise FormatError(f"{bad}: it has no __meta__ record")
                meta = json.loads(str(z["__meta__"]))
                if not isinstance(meta, dict):
                    raise FormatError(f"{bad}: its metadata is not a JSON object")
                _check_version(p, meta.get("format_version"))
                missing = [k for k in _ARRAYS if k not in z.files]
                if missing:
                    raise FormatError(f"{bad}: it lacks {', '.join(missing)}")
                names = meta.get("signals", [])
                if not isinstance(names, list) or not all(isinstance(k, str) for k in names):
                    raise FormatError(f"{bad}: its signal list is malformed")
                arrays = {k: z[k] for k in _ARRAYS + _OPTIONAL if k in z.files}
                signals = {k: z[f"signal_{k}"] for k in names}
        except FileNotFoundError:
            raise FormatError(f"result file {str(p)!r} does not exist") from None
        except NotADirectoryError:
            raise FormatError(f"result file {str(p)!r} does not exist (a parent is a "
                              "file)") from None
        except IsADirectoryError:
            raise FormatError(f"result file {str(p)!r} is a folder") from None
        except FormatError:
            raise
        except EOFError:
            raise FormatError(f"{bad}: the file is empty") from None
        except Exception as exc:  # truncated zip, bad member, zlib error, ... : one line
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FormatError(f"{bad}: {msg}") from None
        joints = meta.get("joint_names")
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise FormatError(f"{bad}: joint_names is missing or not a list of names")
        if not isinstance(meta.get("metadata", {}), dict):
            raise FormatError(f"{bad}: metadata is not a table")
        _check_shapes(bad, arrays, signals, len(joints))
        _check_finite(bad, arrays)
        div = meta.get("diverged")
        if div is not None:
            if not (isinstance(div, dict) and {"t", "joint", "reason"} <= set(div)
                    and isinstance(div["t"], (int, float)) and not isinstance(div["t"], bool)):
                raise FormatError(f"{bad}: its divergence record is malformed")
            div = DivergenceError(float(div["t"]), str(div["joint"]), str(div["reason"]))
        return cls(**arrays, signals=signals, joint_names=joints,
                   metadata=meta.get("metadata", {}), diverged=div)


def _listed(names: list[str], most: int = 5) -> str:
    """``joint 'a', 'b'`` or ``7 joints ('a', 'b', ... )``: short, whatever the count."""
    shown = ", ".join(map(repr, names[:most])) + (", ..." if len(names) > most else "")
    return f"joint {shown}" if len(names) == 1 else f"{len(names)} joints ({shown})"


def _finite(field: str, value: Any, min_value: float | None, allowed: str) -> float:
    """``value`` as a float: finite, and ``>= min_value`` (``> 0`` when None)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(field, value, allowed)
    x = float(value)
    if not np.isfinite(x) or (x <= 0 if min_value is None else x < min_value):
        raise ConfigError(field, value, allowed)
    return x


def _check_version(p: Path, version: Any) -> None:
    if isinstance(version, bool) or not isinstance(version, int) or version > FORMAT_VERSION:
        raise FormatError(f"result file {str(p)!r} has format version {version!r}; this "
                          f"tdcac_arm reads versions <= {FORMAT_VERSION} (upgrade tdcac_arm)")


def _check_shapes(bad: str, arrays: dict[str, np.ndarray], signals: dict[str, np.ndarray],
                  n: int) -> None:
    """t is (N,) and every other array (N, n) of real numbers."""
    t = arrays["t"]
    if t.ndim != 1:
        raise FormatError(f"{bad}: t has shape {t.shape}, expected (N,)")
    for k, a in [*arrays.items(), *((f"signal_{k}", v) for k, v in signals.items())]:
        if a.dtype.kind not in "fiu":
            raise FormatError(f"{bad}: {k} holds {a.dtype}, expected numbers")
        if k != "t" and a.shape != (len(t), n):
            raise FormatError(f"{bad}: {k} has shape {a.shape}, expected {(len(t), n)}")


def _check_save_path(path: Any) -> None:
    """ConfigError for a save path no result file can have, before anything is written."""
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
    if not isinstance(text, str) or not text.strip():
        raise ConfigError("result path", path, "a file path (str or Path)")
    if "\x00" in text:
        raise ConfigError("result path", text, "a file path without NUL characters")
    if os.path.isdir(text):
        raise ConfigError("result path", text, "is a folder; expected a file path such as "
                          f"{os.path.join(text, 'result.npz')!r}")


def _check_archive(p: Path, bad: str) -> None:
    """FormatError unless ``p`` is a regular file starting like a zip (.npz) archive: no
    pickle fallback, and a FIFO or device (which would block or never end) is refused."""
    if "\x00" in str(p):
        raise FormatError(f"result file {str(p)!r} is not a valid path (NUL character)")
    mode = os.stat(p).st_mode  # FileNotFoundError: handled by the caller
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(str(p))
    if not stat.S_ISREG(mode):
        raise FormatError(f"{bad}: not a regular file (a FIFO, socket or device)")
    with open(p, "rb") as fh:
        head = fh.read(6)
    if not head:
        raise FormatError(f"{bad}: the file is empty")
    if head.startswith(b"\x93NUMPY"):
        raise FormatError(f"{bad}: a single .npy array, not an .npz archive")
    if not head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        raise FormatError(f"{bad} (not an .npz archive)")


def _check_finite(bad: str, arrays: dict[str, np.ndarray]) -> None:
    """t, q and q_ref are finite at every logged sample: simulate stops logging at a
    divergence (non-finite state or error), diverged or not."""
    for k in _FINITE:
        ok = np.isfinite(arrays[k])
        if not ok.all():
            row = int(np.argmin(ok if ok.ndim == 1 else ok.all(axis=1)))
            raise FormatError(f"{bad}: {k} is not finite at sample {row} (a simulated "
                              "result logs only finite t, q, q_ref)")


def _versions() -> dict[str, Any]:
    import platform

    import pinocchio

    from . import __version__

    return {"tdcac_arm": __version__, "pinocchio": pinocchio.__version__,
            "numpy": np.__version__, "python": platform.python_version()}
