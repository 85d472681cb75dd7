"""The checks a reference passes before a run, for any :class:`.base.Trajectory` (bundled
kinds and user classes alike): its highest frequency against the controller's Nyquist
frequency, its range against the joint limits, its time span against the run, and the
contract itself (:func:`check_reference`: what ``simulate`` relies on, each member checked
with a ConfigError naming it rather than failing later inside the loop or when saving)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["check_below_nyquist", "check_within_limits", "check_time_range", "check_reference"]


def check_time_range(traj: Any, duration: float, period: float) -> None:
    """ConfigError if the run's last sample time, duration - period (s), is after the end of a
    reference defined on a finite span (``time_range``: samples from a file)."""
    span = getattr(traj, "time_range", None)
    if span is None:
        return
    try:
        t0, t1 = (float(x) for x in span)
        ok = t0 <= t1  # False for NaN
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"trajectory ({type(traj).__name__}).time_range", repr(span)[:80],
                          "(t0, t1): the first and last time the reference is defined at, s, "
                          "t0 <= t1; or None")
    if t0 > 0:
        raise ConfigError(f"trajectory ({type(traj).__name__}).time_range", [t0, t1], "a span "
                          "starting at t <= 0: the run starts at t = 0 (never extrapolated)")
    span = (t0, t1)
    last = duration - period
    if last > span[1] + 1e-9 * max(1.0, abs(span[1])):
        raise ConfigError("duration", duration, f"at most {span[1] + period:.12g} s: the "
                          f"reference is defined up to t = {span[1]:g} s only (never "
                          "extrapolated; the last controller sample is at duration - period)")


def check_below_nyquist(traj: Any, period: float) -> None:
    """ConfigError unless the reference's ``max_frequency_hz`` is below the Nyquist frequency
    1/(2 L) of the controller period ``period`` (L, s): above it the sampled reference aliases
    (at f = 1/L every sample of a sine is the same while its velocity is not zero). None: not
    checked; anything but a number >= 0 is refused (a user class's bug, not a pass)."""
    f = getattr(traj, "max_frequency_hz", None)
    if f is None:
        return
    if isinstance(f, (bool, np.bool_)) or not isinstance(f, (int, float, np.integer, np.floating)
                                                          ) or not f >= 0:
        raise ConfigError(f"trajectory ({type(traj).__name__}).max_frequency_hz", f if isinstance(
            f, (int, float, str)) else repr(f), "a number of Hz >= 0 (inf allowed), or None: not "
            "checked against the Nyquist frequency")
    nyquist = 0.5 / period
    if not f < nyquist:
        key = getattr(traj, "frequency_key", "max_frequency_hz")
        owner = getattr(traj, "task_space", None) or traj  # a tool path's keys are the path's
        value = getattr(owner, key, f)
        note = (f" (a ramp of T s counts as 1 / (2 T): longer than one controller period)"
                if key == "ramp" else "")
        raise ConfigError(f"trajectory.{key}", value.tolist() if isinstance(value, np.ndarray)
                          else value, f"the reference's highest frequency {f:g} Hz must be below "
                          f"the Nyquist frequency 1/(2 L) = {nyquist:g} Hz of the controller "
                          f"period L = {period:g} s{note}")


def check_within_limits(traj: Any, lower: np.ndarray, upper: np.ndarray, joint_names: list[str]) -> None:
    """Raise ConfigError if the trajectory's range (``bounds()``: two arrays of one value per
    joint, rad or m) leaves the joint limits; a malformed ``bounds()`` is refused too."""
    if not hasattr(traj, "bounds"):
        return
    got = traj.bounds()
    n = len(joint_names)
    try:
        lo, hi = (np.asarray(b, float).reshape(-1) for b in got)
        ok = lo.shape == hi.shape == (n,) and not (np.isnan(lo).any() or np.isnan(hi).any())
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"trajectory ({type(traj).__name__}).bounds()", repr(got)[:80],
                          f"(lower, upper): two arrays of {n} numbers (rad or m), the range the "
                          "reference reaches; or no bounds() (then every sample is checked)")
    for i, name in enumerate(joint_names):
        if lo[i] < lower[i] or hi[i] > upper[i]:
            raise ConfigError(f"trajectory on joint {name}", [float(lo[i]), float(hi[i])],
                              f"must stay inside the joint limits [{lower[i]:.4g}, {upper[i]:.4g}]")


def check_reference(traj: Any, n: int, duration: float, period: float) -> None:
    """Everything about ``traj`` that can be checked before a run of ``duration`` s at
    controller period ``period`` s on a robot of ``n`` joints, without sampling it: the
    contract (``n`` an integer equal to ``n``; ``sample`` callable; ``to_dict()`` a dict
    with a ``type``, JSON-serialisable: it goes into every result file), the Nyquist check
    and ``time_range``. ConfigError naming the member otherwise."""
    name = type(traj).__name__
    if not callable(getattr(traj, "sample", None)) or not hasattr(traj, "n"):
        raise ConfigError("trajectory", name, "a Trajectory: n, sample(t) and to_dict() (subclass "
                          "tdcac_arm.trajectory.Trajectory), e.g. load_trajectory(name, n)")
    got = traj.n
    if isinstance(got, (bool, np.bool_)) or not isinstance(got, (int, np.integer)):
        raise ConfigError(f"trajectory ({name}).n", got if isinstance(got, (int, float, str))
                          else repr(got), f"an integer: the number of joints ({n})")
    if got != n:
        raise ConfigError(f"trajectory ({name}).n", int(got), f"{n}: the robot has {n} joints")
    to_dict = getattr(traj, "to_dict", None)
    if not callable(to_dict):
        raise ConfigError(f"trajectory ({name}).to_dict", "missing", "a method returning plain "
                          "data with a 'type' key (stored in every result); subclass Trajectory "
                          "for a default")
    d = to_dict()
    if not isinstance(d, dict) or not isinstance(d.get("type"), str):
        raise ConfigError(f"trajectory ({name}).to_dict()", repr(d)[:80], "a dict with a 'type' "
                          "string (stored in every result)")
    try:
        json.dumps(d, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"trajectory ({name}).to_dict()", repr(d)[:80], "JSON data: numbers "
                          f"(finite), strings, lists, dicts ({exc})") from None
    check_below_nyquist(traj, period)
    check_time_range(traj, duration, period)
