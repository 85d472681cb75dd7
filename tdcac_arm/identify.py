"""Friction identification from measured data: robust least squares of a friction model
(tdcac_arm.friction_models) to logged friction of one joint (tdcac_arm.identify_data).

How a fit works (:func:`identify`):

* **Stick regime.** Samples with |v| below the stick threshold ``v_stick`` are where a
  static model is ambiguous (any torque inside the breakaway box is consistent with rest,
  and the sign of a noisy velocity is arbitrary). The static models (``coulomb_viscous``,
  ``stribeck``) are fitted to the sliding samples only and the number excluded is
  reported; ``lugre`` is fitted to every sample (its bristle state describes the stick and
  pre-sliding regime). ``v_stick`` defaults to three times the velocity noise, estimated
  per file as 1.4826 MAD(diff v) / sqrt(2), and at least 1e-3 max|v|.
* **RMS.** Reported over every row of a file, as the data's publishers compute it (the
  static models evaluated at the logged velocity there, like theirs), and separately over
  the sliding rows.
* **Estimator.** ``scipy.optimize.least_squares`` (trf, bounds, soft-L1 loss with the
  robust residual scale 1.4826 MAD of an initial linear fit), a few starts for the
  Stribeck velocity and LuGre's sigma0. Standard errors: s^2 (J^T W J)^-1, J the
  Jacobian of the residuals in the reported parameters at the optimum (one-sided
  differences inside the bounds), W the robust weights rho'(r^2 / f^2), s^2 =
  sum w r^2 / (N - p). A parameter at a bound keeps the standard error of the free fit.
* **Identifiability.** :class:`IdentificationError` names a parameter the data cannot
  determine and why: too few sliding samples in a direction, no motion above the
  Stribeck velocity, no Stribeck dip, a parameter without effect or a rank-deficient
  Jacobian (and which parameter it trades off with), a shape parameter (Stribeck
  exponent, LuGre sigma0) whose standard error exceeds its value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ._params import positive_float, positive_int
from .errors import ConfigError, IdentificationError, UnknownNameError
from .friction_models import (MODELS, Bias, from_internal, internal_bounds, internal_names,
                              param_names, predict, to_internal)
from .identify_checks import (MIN_SLIDING, check_shape, check_stribeck, no_effect,
                              precheck)
from .identify_data import FrictionData

__all__ = ["IdentificationError", "FileFit", "Identification", "identify", "stick_threshold",
           "MIN_SLIDING", "MAX_FOURIER"]

MAX_FOURIER = 20  # position terms beyond this fit the noise, not the friction
_TR_SOLVER = "lsmr"  # iterative: no dense SVD of the N x p Jacobian per iteration
_START_SAMPLES = 3000  # starts of the Stribeck fit use a decimated copy beyond this
_COND_LIMIT = 1e8  # condition number of the normalised weighted Jacobian beyond: rank-deficient


@dataclass(frozen=True)
class FileFit:
    """How the model matches one file: rows, RMS over every row (N*m or N), the stick rows
    (|v| < v_stick) and the RMS over the sliding rows only."""

    file: str
    samples: int
    rms_Nm: float
    stick_samples: int
    rms_sliding_Nm: float
    v_stick: float

    def to_dict(self) -> dict[str, object]:
        """The ``fit`` / ``validation`` entry of the JSON output."""
        return {"file": self.file, "samples": self.samples, "rms_Nm": self.rms_Nm}


@dataclass(frozen=True)
class Identification:
    """An identified model: parameters, standard errors, the match per file."""

    model: str
    params: dict[str, float]
    stderr: dict[str, float]
    fit: list[FileFit]
    validation: list[FileFit]
    bias: Bias
    excluded_stick: int  # fit samples a static model left out (0 for lugre)
    joint: str | None = None
    sources: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # model="auto": why a model was refused

    def predict(self, data: FrictionData) -> np.ndarray:
        """Model friction along ``data`` (N*m or N), bias terms included."""
        return predict(self.model, self.params, data, self.bias)

    def plant_params(self) -> dict[str, float]:
        """The parameters the plant applies (the [friction] block's keys)."""
        return {k: self.params[k] for k in MODELS[self.model].plant_params}

    def to_json(self) -> dict[str, object]:
        """Exactly {model, params, stderr, fit, validation, toml} (SI units)."""
        from .identify_toml import friction_toml

        return {"model": self.model, "params": dict(self.params), "stderr": dict(self.stderr),
                "fit": [f.to_dict() for f in self.fit],
                "validation": [f.to_dict() for f in self.validation],
                "toml": friction_toml(self)}


def stick_threshold(data: FrictionData) -> float:
    """Default stick threshold of a file, rad/s or m/s: 3 x the velocity noise
    (1.4826 MAD(diff v) / sqrt(2)), at least 1e-3 max|v| (and > 0)."""
    dv = np.diff(data.v)
    noise = 1.4826 * float(np.median(np.abs(dv - np.median(dv)))) / np.sqrt(2.0) if len(dv) else 0.0
    vmax = float(np.abs(data.v).max())
    return max(3.0 * noise, 1e-3 * vmax, 1e-12)


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r ** 2))) if len(r) else float("nan")


class _Problem:
    """The residuals of one model on a set of files, in internal coordinates."""

    def __init__(self, model: str, data: list[FrictionData], bias: Bias,
                 masks: list[np.ndarray]) -> None:
        self.model, self.data, self.bias, self.masks = model, data, bias, masks
        self.names = param_names(model, bias)
        self.y = np.concatenate([d.tau[m] for d, m in zip(data, masks)])

    def external(self, p: dict[str, float]) -> np.ndarray:
        return np.concatenate([predict(self.model, p, d, self.bias)[m]
                               for d, m in zip(self.data, self.masks)]) - self.y

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.external(from_internal(self.model, x, self.bias))


def _check_files(data: FrictionData | Sequence[FrictionData], what: str) -> list[FrictionData]:
    if isinstance(data, FrictionData):
        data = [data]
    if isinstance(data, (str, bytes)) or not isinstance(data, Sequence):
        raise ConfigError(what, type(data).__name__, "a FrictionData or a list of them "
                          "(tdcac_arm.identify_data.read_friction_log)")
    data = list(data)
    if what == "data" and not data:
        raise ConfigError("data", data, "at least one FrictionData (tdcac_arm.identify_data"
                          ".read_friction_log) to fit")
    for d in data:
        if not isinstance(d, FrictionData):
            raise ConfigError(what, type(d).__name__, "FrictionData objects "
                              "(tdcac_arm.identify_data.read_friction_log)")
    return data


def identify(data: FrictionData | Sequence[FrictionData], model: str, *, fourier: int = 0,
             validate: Sequence[FrictionData] = (), stick_velocity: float | None = None,
             joint: str | None = None) -> Identification:
    """Fit ``model`` (coulomb_viscous, stribeck, lugre) to one or more files of one joint.

    Args:
        data: the files to fit (together).
        model: the friction model, see tdcac_arm.friction_models; "auto" takes, of
            lugre, stribeck and coulomb_viscous, the one the data determine with the lowest
            RMS over every fitted row.
        fourier: K, the number of Fourier terms in position (0-20).
        validate: files evaluated with the fitted model (not fitted).
        stick_velocity: |v| below it is stick (rad/s or m/s); default per file, see
            :func:`stick_threshold`.
        joint: the joint's name, for the report and the TOML block.

    Raises: UnknownNameError for a model, ConfigError for a bad option,
    IdentificationError when the data cannot determine a parameter.
    """
    if joint is not None and not isinstance(joint, str):
        raise ConfigError("joint", joint, "a joint name (str) or None")
    if model == "auto":
        return _auto(data, fourier=fourier, validate=validate, stick_velocity=stick_velocity,
                     joint=joint)
    if model not in MODELS:
        raise UnknownNameError("friction model", model, [*MODELS, "auto"])
    fourier = positive_int("fourier", fourier, min_value=0)
    if fourier > MAX_FOURIER:
        raise ConfigError("fourier", fourier, f"at most {MAX_FOURIER} position terms")
    fit_data = _check_files(data, "data")
    val_data = _check_files(validate, "validate")
    if any(v is d for v in val_data for d in fit_data):
        raise ConfigError("validate", "a fitted FrictionData", "files not fitted (a fitted "
                          "file's validation RMS would be in-sample)")
    v_fixed = None if stick_velocity is None else positive_float("stick_velocity",
                                                                stick_velocity)
    thresholds = [v_fixed if v_fixed is not None else stick_threshold(d) for d in fit_data]
    spec = MODELS[model]
    sliding = [np.abs(d.v) >= th for d, th in zip(fit_data, thresholds)]
    masks = [np.ones(len(d.t), bool) for d in fit_data] if spec.dynamic else sliding
    bias = Bias.of(fourier, fit_data)
    precheck(model, fit_data, sliding, thresholds, bias)
    prob = _Problem(model, fit_data, bias, masks)
    x, bounds = _solve(prob, fit_data, sliding, thresholds)
    params = from_internal(model, x, bias)
    if model == "coulomb_viscous" and x[0] + x[1] < 0:
        raise IdentificationError("coulomb", f"the measured friction assists the motion in "
                                  f"both directions (effective levels {x[0]:.3g} for v > 0, "
                                  f"{-x[1]:.3g} for v < 0): the torque data carry a sign error "
                                  f"or a bias larger than the friction")
    if model == "stribeck":
        check_stribeck(params, fit_data, sliding)
    if model == "lugre" and x[0] >= bounds[1][0] - 1e-6:
        raise IdentificationError("sigma0", f"the fit runs to the stiffest bristles the bound "
                                  f"allows (sigma0 = {params['sigma0']:.3g}): the data show no "
                                  f"pre-sliding displacement, so LuGre reduces to its static "
                                  f"curve; fit stribeck")
    stderr = _stderr(prob, x, bounds)
    check_shape(model, params, stderr)
    excluded = 0 if spec.dynamic else int(sum((~s).sum() for s in sliding))
    ident = Identification(model, params, stderr, [], [], bias, excluded, joint,
                           [d.name for d in fit_data])
    ident.fit.extend(_file_fit(ident, d, th) for d, th in zip(fit_data, thresholds))
    ident.validation.extend(_file_fit(ident, d, v_fixed if v_fixed is not None else
                                      stick_threshold(d)) for d in val_data)
    return ident


AUTO_ORDER = ("lugre", "stribeck", "coulomb_viscous")


def _auto(data: FrictionData | Sequence[FrictionData], **kw: object) -> Identification:
    """``model="auto"``: of lugre, stribeck, coulomb_viscous, the one the data determine with
    the lowest RMS over every fitted row (a tie keeps the earlier); ``notes`` records why
    each other one was not chosen. A determined fit can still be worse than a simpler one
    (a LuGre fit on data without pre-sliding, whose bristle dynamics only add error), so
    being determined alone does not choose a model."""
    notes: list[str] = []
    fits: list[tuple[float, Identification]] = []
    last: IdentificationError | None = None
    for m in AUTO_ORDER:
        try:
            ident = identify(data, m, **kw)  # type: ignore[arg-type]
        except IdentificationError as exc:
            notes.append(f"{m}: not determined: {exc}")
            last = exc
            continue
        n = sum(f.samples for f in ident.fit)
        fits.append((float(np.sqrt(sum(f.samples * f.rms_Nm ** 2 for f in ident.fit) / n)),
                     ident))
    if not fits:
        assert last is not None
        raise last
    best_rms, best = min(fits, key=lambda f: f[0])  # min keeps the first of equal RMS
    notes += [f"{i.model}: determined, but RMS {r:.4g} > {best_rms:.4g} of {best.model}"
              for r, i in fits if i is not best]
    best.notes.extend(notes)
    return best


def _file_fit(ident: Identification, d: FrictionData, v_stick: float) -> FileFit:
    r = ident.predict(d) - d.tau
    slide = np.abs(d.v) >= v_stick
    return FileFit(d.name, len(r), _rms(r), int((~slide).sum()), _rms(r[slide]), v_stick)


def _robust_scale(prob: _Problem, x: np.ndarray) -> float:
    r = prob(x)
    s = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return max(s, 1e-9 * float(np.abs(prob.y).max() + 1e-300))


def _least_squares(prob: _Problem, x0: np.ndarray, bounds: tuple[np.ndarray, np.ndarray],
                   f_scale: float, max_nfev: int | None = None) -> tuple[np.ndarray, float]:
    from scipy.optimize import least_squares

    x0 = np.clip(x0, bounds[0], bounds[1])
    res = least_squares(prob, x0, bounds=bounds, loss="soft_l1", f_scale=f_scale,
                        x_scale="jac", method="trf", max_nfev=max_nfev, tr_solver=_TR_SOLVER)
    x = res.x.copy()
    for b in bounds:  # trf stays strictly inside: a coordinate a hair from a bound is on it
        near = np.isfinite(b) & (np.abs(x - b) <= 1e-9 * (1.0 + np.abs(b)))
        x[near] = b[near]
    return x, float(res.cost)


def _solve(prob: _Problem, data: list[FrictionData], sliding: list[np.ndarray],
           thresholds: list[float]) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Initial linear fit, then robust least squares from a few data-driven starts."""
    model, bias = prob.model, prob.bias
    v_all = np.concatenate([d.v for d in data])
    v_lo, v_hi = min(thresholds), float(np.abs(v_all).max())
    dt = float(np.median(np.concatenate([d.dt for d in data])))
    q_span = float(np.ptp(np.concatenate([d.q for d in data]))) or 1.0
    force = float(np.percentile(np.abs(np.concatenate([d.tau for d in data])), 95)) or 1.0
    bounds = internal_bounds(model, bias, v_lo, v_hi, dt, q_span, force)
    cv = _linear_start(data, sliding, bias)
    if model == "coulomb_viscous":
        cv_prob = prob
    else:
        cv_prob = _Problem("coulomb_viscous", data, bias, sliding)
    cv_bounds = internal_bounds("coulomb_viscous", bias, v_lo, v_hi, dt, q_span, force)
    f_scale = _robust_scale(cv_prob, np.clip(to_internal("coulomb_viscous", cv, bias),
                                             *cv_bounds))
    if model == "coulomb_viscous":
        return _least_squares(prob, to_internal(model, cv, bias), bounds, f_scale)[0], bounds
    # the starts run on at most ~_START_SAMPLES sliding samples (every k-th), the best
    # of them is then refined on all of them
    k = max(1, int(np.ceil(sum(int(m.sum()) for m in sliding) / _START_SAMPLES)))
    s_quick = _Problem("stribeck", [d.every(k) for d in data], bias, [m[::k] for m in sliding])
    s_bounds = internal_bounds("stribeck", bias, v_lo, v_hi, dt, q_span, force)
    best: tuple[np.ndarray, float] | None = None
    for vs in np.geomspace(2 * v_lo, max(v_hi / 2, 2 * v_lo), 4):  # Stribeck velocity starts
        start = dict(cv, static=1.2 * max(cv["coulomb"], cv["coulomb_negative"]) + 1e-9,
                     stribeck_velocity=float(vs), stribeck_exponent=2.0)
        cand = _least_squares(s_quick, to_internal("stribeck", start, bias), s_bounds, f_scale,
                              max_nfev=40 * len(s_bounds[0]))
        if best is None or cand[1] < best[1]:
            best = cand
    assert best is not None
    s_prob = prob if model == "stribeck" else _Problem("stribeck", data, bias, sliding)
    best = _least_squares(s_prob, best[0], s_bounds, f_scale, max_nfev=40 * len(s_bounds[0]))
    if model == "stribeck":
        return best[0], bounds
    st = from_internal("stribeck", best[0], bias)
    fc = 0.5 * (st["coulomb"] + st["coulomb_negative"]) or 1e-3 * force
    start = dict(st, coulomb=fc, static=max(st["static"], fc), sigma1=0.0,
                 sigma2=st["viscous"])
    best = None
    for z in np.geomspace(1e-3 * v_lo * dt, q_span, 8):  # bristle deflection starts
        x0 = np.clip(to_internal("lugre", dict(start, sigma0=start["static"] / z), bias),
                     *bounds)
        r = prob(x0)
        cost = float(np.sum(f_scale ** 2 * (np.sqrt(1 + (r / f_scale) ** 2) - 1)))
        if best is None or cost < best[1]:
            best = (x0, cost)
    assert best is not None
    return _least_squares(prob, best[0], bounds, f_scale, max_nfev=200)[0], bounds


def _linear_start(data: list[FrictionData], sliding: list[np.ndarray], bias: Bias
                  ) -> dict[str, float]:
    """Ordinary least squares of the Coulomb-viscous model (linear in its parameters) on the
    sliding samples, clipped to the physical signs."""
    v = np.concatenate([d.v[s] for d, s in zip(data, sliding)])
    q = np.concatenate([d.q[s] for d, s in zip(data, sliding)])
    y = np.concatenate([d.tau[s] for d, s in zip(data, sliding)])
    A = np.column_stack([(v > 0).astype(float), -(v < 0).astype(float), v, bias.basis(q)[:, 1:]])
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    p = dict(coulomb=float(coef[0]), coulomb_negative=float(coef[1]),
             viscous=max(float(coef[2]), 0.0), offset=0.0)
    p.update(zip(bias.names()[1:], map(float, coef[3:])))
    return from_internal("coulomb_viscous", to_internal("coulomb_viscous", p, bias), bias)


def _stderr(prob: _Problem, x: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]
            ) -> dict[str, float]:
    """Standard errors: the weighted Jacobian in the internal coordinates at the optimum
    (one-sided differences inside the bounds), mapped to the reported parameters through
    the Jacobian G of the coordinate map (cov = G C G^T). IdentificationError for a
    coordinate without effect or a rank-deficient Jacobian."""
    model, bias = prob.model, prob.bias
    names = internal_names(model, bias)
    r0 = prob(x)
    J = np.empty((len(r0), len(x)))
    G = np.empty((len(prob.names), len(x)))
    p0 = from_internal(model, x, bias)
    for i in range(len(x)):
        h = 1e-6 * max(abs(x[i]), 1e-3 * _coordinate_scale(x, i, names[i]))
        step = h if x[i] + h <= bounds[1][i] else -h
        xi = x.copy()
        xi[i] += step
        J[:, i] = (prob(xi) - r0) / step
        pi = from_internal(model, xi, bias)
        G[:, i] = [(pi[n] - p0[n]) / step for n in prob.names]
    f = 1.4826 * float(np.median(np.abs(r0 - np.median(r0)))) or 1.0
    w = 1.0 / np.sqrt(1.0 + (r0 / f) ** 2)  # soft-L1: rho'(z), z = (r / f)^2
    Jw = J * np.sqrt(w)[:, None]
    norms = np.linalg.norm(Jw, axis=0)
    for i, n in enumerate(names):
        if not norms[i] > 1e-12 * max(norms.max(), 1e-300):
            raise IdentificationError(n, no_effect(model, n, p0))
    A = Jw / norms
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    if s[-1] < s[0] / _COND_LIMIT:
        order = np.argsort(-np.abs(vt[-1]))
        raise IdentificationError(names[order[0]], f"rank-deficient Jacobian (condition "
                                  f"number {s[0] / max(s[-1], 1e-300):.3g}): it trades off "
                                  f"with {names[order[1]]}; the data do not separate them")
    dof = max(len(r0) - len(x), 1)
    s2 = float(np.sum(w * r0 ** 2)) / dof
    cov = s2 * np.linalg.inv(A.T @ A) / np.outer(norms, norms)
    cov_p = G @ cov @ G.T
    return {n: float(np.sqrt(max(cov_p[i, i], 0.0))) for i, n in enumerate(prob.names)}


def _coordinate_scale(x: np.ndarray, i: int, name: str) -> float:
    """A typical size of coordinate i for its difference step (levels: the largest level)."""
    return 1.0 if name in ("sigma0", "stribeck_velocity", "stribeck_exponent") or i >= 6 \
        else max(float(np.abs(x[:3]).max()), 1e-12)
