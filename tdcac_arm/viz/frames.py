"""The runs of a view and their animation frames.

Owns reading the results to show (one Result or a mapping name -> Result,
:func:`as_runs`), their meshcat node names (:func:`node_keys`), the check of their joint
names against the robot, and the sampling of their finite samples on one time line
(:func:`sample_runs`): from the earliest first sample to the latest last one, a run that
ended early holding its last sample. :mod:`.scene` builds the view from these frames.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import ConfigError

__all__ = ["as_runs", "controller_name", "node_keys", "sample_runs", "sample_frames",
           "check_joint_names"]


# --------------------------------------------------------------------------- runs
def as_runs(results: Any) -> dict[str, Any]:
    """``results`` as a dict name -> result, in order.

    Args:
        results: one :class:`~tdcac_arm.result.Result` (named after its metadata's
            controller, else ``"result"``), or a mapping name -> Result (one per
            controller, e.g. every controller a scenario ran).

    Raises:
        ConfigError: an empty mapping.
    """
    if isinstance(results, Mapping):
        if not results:
            raise ConfigError("results", "{}", "at least one result to show")
        return {str(k): v for k, v in results.items()}
    return {controller_name(results) or "result": results}


def controller_name(result: Any) -> str | None:
    """The controller name recorded in ``result.metadata`` (None if there is none)."""
    meta = getattr(result, "metadata", None)
    ctrl = meta.get("controller") if isinstance(meta, dict) else None
    name = ctrl.get("name") if isinstance(ctrl, dict) else None
    return str(name) if name else None


def node_keys(names: Iterable[str]) -> list[str]:
    """A meshcat node name for each of ``names``: letters, digits, ``_ . -`` kept, any
    other character replaced by ``_``; a repeated key gets ``_2``, ``_3``, ..."""
    keys: list[str] = []
    for name in names:
        base = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name)) or "_"
        key, k = base, 1
        while key in keys:
            k += 1
            key = f"{base}_{k}"
        keys.append(key)
    return keys


# --------------------------------------------------------------------------- frames
def _finite_samples(result: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t, q, q_ref) of ``result``: finite samples only, sorted by time, duplicates dropped;
    None if no sample is finite. Raises ConfigError for arrays of the wrong shapes."""
    t = np.asarray(result.t, float).reshape(-1)
    q = np.asarray(result.q, float)
    q_ref = np.asarray(result.q_ref, float)
    if q.ndim != 2 or q.shape != (t.size, n) or q_ref.shape != q.shape:
        raise ConfigError("result", f"t {t.shape}, q {q.shape}, q_ref {q_ref.shape}",
                          f"expected t (N,) and q, q_ref (N, {n}) for this robot")
    good = np.isfinite(t) & np.isfinite(q).all(axis=1) & np.isfinite(q_ref).all(axis=1)
    t, q, q_ref = t[good], q[good], q_ref[good]
    if t.size == 0:
        return None
    if np.any(np.diff(t) <= 0):
        order = np.argsort(t, kind="stable")
        t, q, q_ref = t[order], q[order], q_ref[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, q, q_ref = t[keep], q[keep], q_ref[keep]
    return t, q, q_ref


def _frame_times(duration: float, fps: float, max_frames: int) -> np.ndarray:
    count = int(math.floor(duration * fps + 1e-9)) + 1
    if count > max_frames:
        return np.linspace(0.0, duration, max_frames)
    return np.arange(count) / fps


def _interp(tt: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """q (N, n) at the times tt, linearly interpolated, held at both ends."""
    return np.column_stack([np.interp(tt, t, q[:, i]) for i in range(q.shape[1])])


def sample_runs(results: Sequence[Any], n: int, fps: float, max_frames: int
                ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray] | None], float]:
    """Animation frames of several runs on one time line.

    The time line starts at the earliest first sample and ends at the latest last one;
    frames are every ``1/fps`` s, or ``max_frames`` evenly spaced if there would be more.
    A run is interpolated linearly at the frame times and holds its first (last) sample
    before (after) its own samples.

    Args:
        results: each has ``t`` (N,) in s and ``q``, ``q_ref`` (N, n) in rad or m;
            non-finite samples are dropped and the rest sorted by time.
        n: number of joints.
        fps: frame rate, 1/s.
        max_frames: cap on the number of frames (the rate is lowered to fit).

    Returns:
        frame times from the start (s, shape (F,)); per run, q and q_ref at those times
        (rad or m, shape (F, n)), or None for a run without a finite sample; the duration
        (s).

    Raises:
        ConfigError: arrays of the wrong shape, or no run with a finite sample.
    """
    clean = [_finite_samples(r, n) for r in results]
    kept = [c for c in clean if c is not None]
    if not kept:
        raise ConfigError("result", "no finite sample", "at least one finite (t, q, q_ref) sample")
    t0 = min(float(c[0][0]) for c in kept)
    duration = max(float(c[0][-1]) for c in kept) - t0
    times = _frame_times(duration, fps, max_frames)
    tt = t0 + times
    frames = [None if c is None else (_interp(tt, c[0], c[1]), _interp(tt, c[0], c[2]))
              for c in clean]
    return times, frames, duration


def sample_frames(result: Any, n: int, fps: float, max_frames: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Animation frames of one run: every ``1/fps`` s, or ``max_frames`` evenly spaced
    (:func:`sample_runs` of the one run).

    Returns:
        frame times from the first sample (s), q and q_ref linearly interpolated at them
        (rad or m, shape (F, n)), and the duration from the first to the last sample (s).
    """
    times, frames, duration = sample_runs([result], n, fps, max_frames)
    assert frames[0] is not None  # sample_runs raises when no run has a finite sample
    q, q_ref = frames[0]
    return times, q, q_ref, duration


def check_joint_names(robot: Any, result: Any) -> None:
    """Raise ConfigError if ``result.joint_names`` (when present) differ from the robot's;
    ``result`` may be one result or a mapping name -> result."""
    for r in (result.values() if isinstance(result, Mapping) else [result]):
        names = list(getattr(r, "joint_names", []) or [])
        if names and names != list(robot.joint_names):
            raise ConfigError("result.joint_names", names,
                              f"must match the robot's joints {robot.joint_names}")
