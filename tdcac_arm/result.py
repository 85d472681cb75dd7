"""Simulation result, its metrics, and .npz save/load with metadata."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DivergenceError, FormatError
from .io import atomic_write

__all__ = ["Result", "Metrics", "summary_row", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_ARRAYS = ("t", "q", "qdot", "q_ref", "qdot_ref", "command", "applied_command", "applied_torque",
           "friction_torque")


@dataclass(frozen=True)
class Metrics:
    """Per-joint tracking metrics (lists, one entry per joint, SI units).

    max_abs_error / rms_error: after ``settle`` s, rad or m; reversal_max_error: max |e|
    within ``window`` s of a velocity reversal of the reference; effort_rms: RMS applied
    joint torque (N*m or N); command_total_variation: sum |u_k - u_{k-1}| of the applied
    command (chatter), command units.
    """

    joints: list[str]
    max_abs_error: list[float]
    rms_error: list[float]
    reversal_max_error: list[float]
    effort_rms: list[float]
    command_total_variation: list[float]
    settle: float
    window: float
    diverged: bool

    def to_dict(self) -> dict:
        """Plain data (metrics.json)."""
        return dict(self.__dict__)


def summary_row(max_abs_error: list[float], rms_error: list[float],
                diverged: DivergenceError | None, **extra: Any) -> dict[str, Any]:
    """One run's row in ``compare`` and ``sweep`` output: max and RMS |e| per joint (rad or
    m), any ``extra`` per-joint metrics, ``diverged`` and, for a diverged run, the
    ``divergence`` text (time, joint, reason)."""
    return {"max_abs_error": max_abs_error, "rms_error": rms_error, **extra,
            "diverged": diverged is not None, **({"divergence": str(diverged)} if diverged else {})}


@dataclass(frozen=True)
class Result:
    """Logged closed-loop run; arrays are (N, n) per sample t_k (shape (N,) for t)."""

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
        """Tracking metrics after ``settle`` s; reversal errors within ``window`` s of a
        reference velocity reversal (see :class:`Metrics`)."""
        e = self.error
        n = e.shape[1]
        mask = self.t >= settle
        if not mask.any():
            mask = np.ones_like(self.t, bool)
        es = e[mask]
        rev = []
        for i, times in enumerate(self.reversal_times()):
            near = np.zeros_like(self.t, bool)
            for tr in times:
                near |= np.abs(self.t - tr) <= window
            near &= mask
            rev.append(float(np.abs(e[near, i]).max()) if near.any() else 0.0)
        tv = np.abs(np.diff(self.applied_command, axis=0)).sum(axis=0) if len(self.t) > 1 \
            else np.zeros(n)
        return Metrics(
            joints=list(self.joint_names), max_abs_error=np.abs(es).max(axis=0).tolist(),
            rms_error=np.sqrt((es**2).mean(axis=0)).tolist(), reversal_max_error=rev,
            effort_rms=np.sqrt((self.applied_torque[mask] ** 2).mean(axis=0)).tolist(),
            command_total_variation=tv.tolist(), settle=settle, window=window,
            diverged=self.diverged is not None)

    def summary(self, settle: float = 0.0, window: float = 0.1,
                extra: tuple[str, ...] = ()) -> dict[str, Any]:
        """:func:`summary_row` of this run's :meth:`metrics` (``extra``: further
        :class:`Metrics` fields to include, e.g. ``("reversal_max_error",)``)."""
        m = self.metrics(settle=settle, window=window)
        return summary_row(m.max_abs_error, m.rms_error, self.diverged,
                           **{k: getattr(m, k) for k in extra})

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write an .npz with every array and a JSON metadata record (atomic)."""
        meta = {"format_version": FORMAT_VERSION, "joint_names": self.joint_names,
                "metadata": self.metadata, "versions": _versions(),
                "signals": sorted(self.signals),
                "diverged": None if self.diverged is None else {
                    "t": self.diverged.t, "joint": self.diverged.joint,
                    "reason": self.diverged.reason}}
        arrays = {k: getattr(self, k) for k in _ARRAYS}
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
        """Read a file written by :meth:`save`; FormatError for anything else."""
        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["__meta__"]))
                arrays = {k: z[k] for k in _ARRAYS}
                signals = {k: z[f"signal_{k}"] for k in meta.get("signals", [])}
        except FileNotFoundError:
            raise FormatError(f"result file {str(p)!r} does not exist") from None
        except (OSError, ValueError, KeyError, json.JSONDecodeError, zipfile.BadZipFile) as exc:
            raise FormatError(f"result file {str(p)!r} is not a tdcac_arm result: {exc}") from None
        version = meta.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise FormatError(f"result file {str(p)!r} has format version {version!r}; this "
                              f"tdcac_arm reads versions <= {FORMAT_VERSION} (upgrade tdcac_arm)")
        div = meta.get("diverged")
        diverged = None if div is None else DivergenceError(div["t"], div["joint"], div["reason"])
        return cls(**arrays, signals=signals, joint_names=meta["joint_names"],
                   metadata=meta["metadata"], diverged=diverged)


def _versions() -> dict[str, Any]:
    import platform

    import pinocchio

    from . import __version__

    return {"tdcac_arm": __version__, "pinocchio": pinocchio.__version__,
            "numpy": np.__version__, "python": platform.python_version()}
