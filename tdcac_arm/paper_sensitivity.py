"""Why the paper measured TDCAC 0.048 mm where the model predicts 0.012 mm: one effect at a
time (``tdcac-arm paper --sensitivity``).

Each point takes the bundled motor, adds one effect at one value, recalibrates F_c so that
TDC's max |error| is Table 2's 0.60 mm again (:func:`tdcac_arm.paper.calibrate_friction`)
and predicts TDCAC's at Table 1's per-sample gamma. Effects and their plausible ranges
(grids in :data:`DEFAULT_GRID`; where the paper is silent the assumption is stated here):

* ``inductance``: armature time constant L/R, 0.1-5 ms (L = tau_e R, tdcac_arm.drive);
* ``sensor_delay``: extra whole samples of measurement delay;
* ``dead_time``: a delay below one sample between the command and the drive (computation,
  PWM), ms, in whole plant steps (0.1 ms);
* ``encoder_resolution``: the linear scale's step, um (the bundled 1 um is assumed);
* ``encoder_noise``: Gaussian position noise before quantising, um (seed 0);
* ``stribeck``: breakaway level F_s / F_c above Coulomb, with a Gaussian Stribeck curve of
  velocity :data:`STRIBECK_VELOCITY` (2 mm/s, assumed: a linear guide's order);
* ``cogging``: force ripple amplitude, N, of period :data:`COGGING_PITCH` (12 mm, assumed:
  an iron-core linear motor's pole pitch), phase 0;
* ``current_loop``: the amplifier in current mode (tdcac_arm.drive.CurrentLoop, i_ref =
  u / R, so M_bar keeps its units) at bandwidth w_c / 2 pi, Hz, sampled every plant step
  (10 kHz), on a coil of L/R = :data:`CURRENT_LOOP_TAU` (1 ms, assumed).

Nothing here changes the bundled motor: the study reports, it does not tune.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np

from .errors import ConfigError, TdcacError
from .paper_result import MM, PaperSetup, SensitivityPoint
from .robot import Robot

__all__ = ["DEFAULT_GRID", "SMOKE_GRID", "NEUTRAL", "EFFECT_UNITS", "compute_sensitivity",
           "sensitivity_point", "effect_variant", "sensitivity_findings", "STRIBECK_VELOCITY",
           "COGGING_PITCH", "CURRENT_LOOP_TAU", "DISCRETE", "assumptions", "check_grid"]

STRIBECK_VELOCITY = 2e-3  # m/s
COGGING_PITCH = 12e-3  # m
CURRENT_LOOP_TAU = 1e-3  # s

EFFECT_UNITS = {"inductance": "ms (L/R)", "sensor_delay": "samples", "dead_time": "ms",
                "encoder_resolution": "um", "encoder_noise": "um (std)",
                "stribeck": "F_s/F_c", "cogging": "N", "current_loop": "Hz"}
DEFAULT_GRID: dict[str, tuple[float, ...]] = {
    "inductance": (0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0, 5.0),
    "sensor_delay": (1.0,),
    "dead_time": (0.1, 0.2, 0.3, 0.4, 0.5),
    "encoder_resolution": (2.0, 5.0, 10.0),
    "encoder_noise": (0.5, 1.0, 2.0),
    "stribeck": (1.2, 1.5, 2.0),
    "cogging": (0.5, 1.0, 2.0),
    "current_loop": (100.0, 300.0, 1000.0),
}
# the value at which an effect is absent (the bundled motor); none for the current loop
NEUTRAL = {"inductance": 0.0, "sensor_delay": 0.0, "dead_time": 0.0, "encoder_resolution": 1.0,
           "encoder_noise": 0.0, "stribeck": 1.0, "cogging": 0.0}
SMOKE_GRID: dict[str, tuple[float, ...]] = {"inductance": (1.0,), "sensor_delay": (1.0,)}


def _apply(effect: str, value: float, motor: Robot, coulomb: float) -> Robot:
    """The motor with one effect at ``value`` (units of EFFECT_UNITS), F_c = ``coulomb`` N."""
    if effect == "inductance":
        r = float(motor.actuator.params["resistance"][0])
        return motor.with_params(actuator={"inductance": value * 1e-3 * r})
    if effect == "sensor_delay":
        return motor.with_params(encoder={"delay": motor.encoder.delay + int(value)})
    if effect == "dead_time":
        return motor.with_params(actuator={"dead_time": value * 1e-3})
    if effect == "encoder_resolution":
        return motor.with_params(encoder={"resolution": value * 1e-6})
    if effect == "encoder_noise":
        return motor.with_params(encoder={"noise_std": value * 1e-6})
    if effect == "stribeck":
        return motor.with_params(friction={"static": value * coulomb,
                                           "stribeck_velocity": STRIBECK_VELOCITY})
    if effect == "cogging":
        return motor.with_params(actuator={"cogging_amplitude": value,
                                           "cogging_period": COGGING_PITCH})
    if effect == "current_loop":
        r = float(motor.actuator.params["resistance"][0])
        return motor.with_params(actuator={"inductance": CURRENT_LOOP_TAU * r,
                                           "current_loop_bandwidth": 2 * np.pi * value})
    raise ConfigError("sensitivity effect", effect, f"allowed: {', '.join(EFFECT_UNITS)}")


# effects counted in whole units (only their grid values exist: no interpolation between)
DISCRETE = frozenset({"sensor_delay"})
# the smallest value with a meaning, where it is not 0 (a lower one fails inside a worker)
_MINIMUM = {"stribeck": (1.0, ">= 1 (F_s below F_c is no breakaway)"),
            "current_loop": (0.0, "> 0 Hz")}


def effect_variant(effect: str, value: float) -> Callable[[Robot, float], Robot]:
    """A picklable ``(motor, F_c) -> robot`` for :func:`tdcac_arm.paper.calibrate_friction`;
    ConfigError for an unknown effect or a value it cannot take (units of EFFECT_UNITS)."""
    if effect not in EFFECT_UNITS:
        raise ConfigError("sensitivity effect", effect, f"allowed: {', '.join(EFFECT_UNITS)}")
    field = f"sensitivity {effect}"
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and np.isfinite(value)
                                       and value >= 0):
        raise ConfigError(field, value, f"a finite number >= 0, {EFFECT_UNITS[effect]}")
    if effect in DISCRETE and value != int(value):
        raise ConfigError(field, value, f"a whole number of {EFFECT_UNITS[effect]}")
    if effect in _MINIMUM:
        low, allowed = _MINIMUM[effect]
        if value < low or (effect == "current_loop" and value == 0):
            raise ConfigError(field, value, allowed)
    return partial(_apply, effect, float(value))


def _check_job(setup: PaperSetup, effect: str, value: float) -> None:
    """Fail in the caller's process on what only the plant checks (dead time: whole plant
    steps, at most one period), not in a worker after minutes."""
    effect_variant(effect, value)
    if effect == "dead_time":
        dt = setup.period / setup.substeps
        steps = value * 1e-3 / dt
        if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0) or round(steps) > setup.substeps:
            raise ConfigError(f"sensitivity {effect}", value, f"a whole number of plant steps "
                              f"({dt * 1e3:g} ms), at most one period ({setup.period * 1e3:g} ms)")


def sensitivity_point(setup: PaperSetup, effect: str, value: float) -> SensitivityPoint:
    """Recalibrate F_c on TDC with the effect on, then predict TDCAC (Table 1's per-sample
    gamma). If no F_c in ``setup.bracket`` gives TDC's 0.60 mm (the effect alone exceeds
    it), the point has ``coulomb_N`` None and TDC's error at the bracket's low end."""
    from .paper import _run, calibrate_friction, tdc_max_error

    variant = effect_variant(effect, value)
    unit = EFFECT_UNITS[effect]
    try:
        fc, tdc, _ = calibrate_friction(setup, variant=variant)
    except TdcacError:
        low = tdc_max_error(setup, setup.bracket[0], variant)
        return SensitivityPoint(effect, float(value), unit, low * MM, None, None)
    r = _run(setup, fc, setup.gamma_per_sample, variant)
    err = float(np.abs(r.error).max()) if r.diverged is None else None
    return SensitivityPoint(effect, float(value), unit, tdc * MM,
                            None if err is None else err * MM, fc)


def check_grid(setup: PaperSetup, grid: Any) -> dict[str, Sequence[float]]:
    """``grid`` ({effect: values}) checked as :func:`compute_sensitivity` needs it; a
    ConfigError names the first bad effect or value (bad input fails before any run)."""
    if not isinstance(grid, dict):
        raise ConfigError("sensitivity", grid, "a dict {effect: list of values}")
    for e, values in grid.items():
        if isinstance(values, (str, bytes, dict)) or not hasattr(values, "__iter__"):
            raise ConfigError(f"sensitivity {e}", values, "a list of values")
        for v in values:
            _check_job(setup, e, v.item() if isinstance(v, np.generic) else v)
    return dict(grid)


def _job(args: tuple[PaperSetup, str, float]) -> SensitivityPoint:
    return sensitivity_point(*args)


def compute_sensitivity(setup: PaperSetup, grid: dict[str, Sequence[float]] | None = None,
                        workers: int = 2) -> tuple[SensitivityPoint, ...]:
    """Every (effect, value) of ``grid`` (default :data:`DEFAULT_GRID`) on ``workers``
    processes, in the grid's order."""
    chosen = check_grid(setup, DEFAULT_GRID if grid is None else grid)
    jobs = [(setup, e, float(v)) for e, values in chosen.items() for v in values]
    workers = min(int(workers), os.cpu_count() or 1, max(len(jobs), 1))
    if workers <= 1:
        return tuple(_job(j) for j in jobs)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return tuple(pool.map(_job, jobs))


def sensitivity_findings(points: Sequence[SensitivityPoint], target_mm: float,
                         baseline: SensitivityPoint | None = None) -> list[dict[str, Any]]:
    """Per effect: the largest TDCAC max |error| on its grid (mm) and the value at which
    TDCAC reaches ``target_mm`` (linear interpolation between the two simulated values in
    ``between``, the first possibly the effect's :data:`NEUTRAL` value where ``baseline``,
    the motor without any effect, stands; None if it does not reach it within the grid)."""
    out = []
    for effect in dict.fromkeys(p.effect for p in points):
        pts = [p for p in points if p.effect == effect and p.tdcac_mm is not None]
        if baseline is not None and baseline.tdcac_mm is not None and effect in NEUTRAL:
            pts = [SensitivityPoint(effect, NEUTRAL[effect], pts[0].unit if pts else "",
                                    baseline.tdc_mm, baseline.tdcac_mm, baseline.coulomb_N)] + pts
        pts.sort(key=lambda p: p.value)  # a crossing is between neighbouring values
        reach, between = None, None
        for a, b in zip(pts, pts[1:]):
            assert a.tdcac_mm is not None and b.tdcac_mm is not None
            if (a.tdcac_mm - target_mm) * (b.tdcac_mm - target_mm) <= 0 and \
                    a.tdcac_mm != b.tdcac_mm:
                w = (target_mm - a.tdcac_mm) / (b.tdcac_mm - a.tdcac_mm)
                # a whole-sample effect has no values in between: the first that reaches it
                reach = ((b.value if b.tdcac_mm >= target_mm else a.value) if effect in DISCRETE
                         else a.value + w * (b.value - a.value))
                between = [a.value, b.value]
                break
        if reach is None and pts and pts[0].tdcac_mm is not None and \
                pts[0].tdcac_mm >= target_mm:
            reach, between = pts[0].value, [pts[0].value, pts[0].value]  # from the start
        out.append({"effect": effect, "unit": EFFECT_UNITS.get(effect, ""),
                    "max_tdcac_mm": max((p.tdcac_mm for p in pts if p.tdcac_mm is not None),
                                        default=None),
                    "reaches_target_at": reach, "between": between,
                    "interpolated": reach is not None and effect not in DISCRETE
                    and between is not None and between[0] != between[1],
                    "uncalibrated_values": [p.value for p in points
                                            if p.effect == effect and p.coulomb_N is None],
                    # calibrated on TDC but TDCAC left the error bound: beyond any target
                    "unstable_values": [p.value for p in points if p.effect == effect
                                        and p.coulomb_N is not None and p.tdcac_mm is None]})
    return out


def assumptions(setup: PaperSetup) -> dict[str, float]:
    """The study's assumptions where the paper is silent, SI units (paper.json)."""
    return {"stribeck_velocity_m_s": STRIBECK_VELOCITY, "cogging_period_m": COGGING_PITCH,
            "cogging_phase_rad": 0.0, "current_loop_coil_time_constant_s": CURRENT_LOOP_TAU,
            "current_loop_period_s": setup.period / setup.substeps,
            "encoder_noise_seed": 0.0}
