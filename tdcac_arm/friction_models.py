"""The friction models tdcac_arm.identify fits, evaluated through the plant's own objects.

Each model is the friction law a robot file can carry plus two terms the plant does not
apply (a sensor or rigid-body-model bias, not friction): a constant ``offset`` and,
optionally, K Fourier terms in position,

    bias(q) = offset + sum_k fourier_cos<k> cos(2 pi k (q - q0) / P) + fourier_sin<k> sin(...),

with q0 the lowest fitted position and P twice the fitted position range (fixed, not
fitted: the series then represents any smooth function over the range, a trend included).

* ``coulomb_viscous``: asymmetric Coulomb ``coulomb`` (v > 0), ``coulomb_negative``
  (v < 0) and ``viscous``: :meth:`tdcac_arm.friction.Friction.kinetic` without a
  Stribeck curve.
* ``stribeck``: adds ``static`` >= both Coulomb levels, ``stribeck_velocity``,
  ``stribeck_exponent``: the full sliding law of :class:`~tdcac_arm.friction.Friction`.
* ``lugre``: ``sigma0``, ``sigma1``, ``sigma2``, ``coulomb``, ``static``,
  ``stribeck_velocity``: :meth:`tdcac_arm.friction.LuGre.simulate` along the logged
  velocity (output error; the bristles start in the steady state of the first sample).

The optimiser works on internal coordinates that keep every candidate loadable (the
Coulomb levels as fractions of ``static``, log10 sigma0); parameters, standard errors and
the TOML block are in the plant's units: N*m or N, s, rad or m.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from .friction import Friction, LuGre
from .identify_data import FrictionData

__all__ = ["MODELS", "ModelSpec", "Bias", "param_names", "plant_model", "predict",
           "to_internal", "from_internal", "internal_bounds", "internal_names", "PARAM_UNITS"]


@dataclass(frozen=True)
class ModelSpec:
    """A model's name, its plant parameters (keys of the robot file's [friction] block)
    and whether its fit uses the stick samples (a dynamic model) or excludes them."""

    name: str
    plant_params: tuple[str, ...]
    dynamic: bool


MODELS: dict[str, ModelSpec] = {m.name: m for m in (
    ModelSpec("coulomb_viscous", ("coulomb", "coulomb_negative", "viscous"), False),
    ModelSpec("stribeck", ("coulomb", "coulomb_negative", "static", "stribeck_velocity",
                           "stribeck_exponent", "viscous"), False),
    ModelSpec("lugre", ("sigma0", "sigma1", "sigma2", "coulomb", "static",
                        "stribeck_velocity"), True),
)}

PARAM_UNITS = {"coulomb": "N*m", "coulomb_negative": "N*m", "static": "N*m",
               "viscous": "N*m*s/rad", "stribeck_velocity": "rad/s", "stribeck_exponent": "1",
               "sigma0": "N*m/rad", "sigma1": "N*m*s/rad", "sigma2": "N*m*s/rad",
               "offset": "N*m"}  # prismatic joints: N, m in place of N*m, rad


@dataclass(frozen=True)
class Bias:
    """The fixed geometry of the Fourier terms: q0 (rad or m) and period P (> 0)."""

    terms: int
    q0: float = 0.0
    period: float = 1.0

    @classmethod
    def of(cls, terms: int, data: list[FrictionData]) -> "Bias":
        q = np.concatenate([d.q for d in data])
        span = float(q.max() - q.min())
        return cls(terms, float(q.min()), 2.0 * span if span > 0 else 1.0)

    def names(self) -> list[str]:
        return ["offset"] + [f"fourier_{f}{k}" for k in range(1, self.terms + 1)
                             for f in ("cos", "sin")]

    def basis(self, q: np.ndarray) -> np.ndarray:
        """Columns of the bias terms at positions q, shape (T, 1 + 2K)."""
        cols = [np.ones_like(q)]
        for k in range(1, self.terms + 1):
            w = 2.0 * np.pi * k * (q - self.q0) / self.period
            cols += [np.cos(w), np.sin(w)]
        return np.stack(cols, axis=1)


def param_names(model: str, bias: Bias) -> list[str]:
    """Every fitted parameter of ``model``: its plant parameters, then the bias terms."""
    return list(MODELS[model].plant_params) + bias.names()


def plant_model(model: str, p: dict[str, float]) -> Friction | LuGre:
    """The one-joint plant object of parameters ``p`` (validated by its create())."""
    if model == "lugre":
        return LuGre.create(1, **{k: p[k] for k in MODELS["lugre"].plant_params})
    extra = {} if model == "coulomb_viscous" else {
        "static": p["static"], "stribeck_velocity": p["stribeck_velocity"],
        "stribeck_exponent": p["stribeck_exponent"]}
    return Friction.create(1, coulomb=p["coulomb"], coulomb_negative=p["coulomb_negative"],
                           viscous=p["viscous"], **extra)


def predict(model: str, p: dict[str, float], data: FrictionData, bias: Bias) -> np.ndarray:
    """Model friction at every sample of ``data`` (N*m or N): the plant's law along the
    logged velocity plus the bias terms."""
    law = plant_model(model, p)
    v = data.v[:, None]
    if isinstance(law, LuGre):
        law.z = law.steady_state(v[0])
        f = law.simulate(v, data.dt)[:, 0]
    else:
        f = law.kinetic(v)[:, 0]
    coef = np.array([p[n] for n in bias.names()])
    return f + bias.basis(data.q) @ coef


# ---------------------------------------------------------------- optimiser coordinates
def internal_names(model: str, bias: Bias) -> list[str]:
    """The parameter each internal coordinate stands for (named in identifiability errors).

    ``coulomb_viscous`` has no offset coordinate: on sliding samples a constant offset and
    the Coulomb asymmetry are the same function (1 = [v > 0] + [v < 0]), so the data fix only
    the effective levels c+ = F_c+ + offset and c- = F_c- - offset. The offset is then the
    least that keeps both Coulomb levels >= 0 (0 unless a level would be negative)."""
    names = bias.names()
    if model == "coulomb_viscous":
        return ["coulomb", "coulomb_negative", "viscous"] + names[1:]
    if model == "stribeck":
        return ["static", "coulomb", "coulomb_negative", "stribeck_velocity",
                "stribeck_exponent", "viscous"] + names
    return ["sigma0", "sigma1", "sigma2", "static", "coulomb", "stribeck_velocity"] + names


def to_internal(model: str, p: dict[str, float], bias: Bias) -> np.ndarray:
    """Internal coordinates of parameters ``p`` (see the module docstring)."""
    tail = [p[n] for n in bias.names()]
    if model == "coulomb_viscous":
        o = tail.pop(0)
        head = [p["coulomb"] + o, p["coulomb_negative"] - o, p["viscous"]]
    elif model == "stribeck":
        fs = p["static"]
        head = [fs, _ratio(p["coulomb"], fs), _ratio(p["coulomb_negative"], fs),
                p["stribeck_velocity"], p["stribeck_exponent"], p["viscous"]]
    else:
        head = [np.log10(p["sigma0"]), p["sigma1"], p["sigma2"], p["static"],
                _ratio(p["coulomb"], p["static"]), p["stribeck_velocity"]]
    return np.array(head + tail, dtype=float)


def _ratio(a: float, b: float) -> float:
    return min(1.0, a / b) if b > 0 else 1.0


def from_internal(model: str, x: np.ndarray, bias: Bias) -> dict[str, float]:
    """Inverse of :func:`to_internal` (for coulomb_viscous: the offset convention of
    :func:`internal_names`; effective levels both < 0 give Coulomb levels clipped at 0)."""
    x = [float(v) for v in x]  # type: ignore[assignment]
    names = bias.names()
    if model == "coulomb_viscous":
        cp, cn = x[0], x[1]
        o = cp if cp < 0 else -cn if cn < 0 else 0.0
        p = dict(coulomb=max(cp - o, 0.0), coulomb_negative=max(cn + o, 0.0), viscous=x[2],
                 offset=o)
        p.update(zip(names[1:], x[3:]))
        return p
    if model == "stribeck":
        fs = x[0]
        p = dict(coulomb=x[1] * fs, coulomb_negative=x[2] * fs, static=fs,
                 stribeck_velocity=x[3], stribeck_exponent=x[4], viscous=x[5])
    else:
        p = dict(sigma0=10.0 ** x[0], sigma1=x[1], sigma2=x[2], coulomb=x[4] * x[3],
                 static=x[3], stribeck_velocity=x[5])
    p.update(zip(names, x[len(MODELS[model].plant_params):]))
    return p


def internal_bounds(model: str, bias: Bias, v_lo: float, v_hi: float, dt: float,
                    q_span: float, force: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the internal coordinates: levels >= 0, Coulomb fractions in [0, 1],
    Stribeck velocity within the logged speeds [v_lo, v_hi], exponent in [0.2, 10];
    LuGre's sigma0 between the stiffness that deflects over the whole position range and
    the one that deflects by a thousandth of a sample's travel at v_lo (``force`` the data's
    friction scale)."""
    inf = np.inf
    n_bias = len(bias.names())
    if model == "coulomb_viscous":
        lo, hi = [-inf, -inf, 0.0], [inf, inf, inf]
        n_bias -= 1  # no offset coordinate
    elif model == "stribeck":
        lo, hi = [0.0, 0.0, 0.0, v_lo, 0.2, 0.0], [inf, 1.0, 1.0, v_hi, 10.0, inf]
    else:
        s0_lo = np.log10(force / max(q_span, 1e-12))
        s0_hi = np.log10(force / max(1e-3 * v_lo * dt, 1e-15))
        lo, hi = [s0_lo, 0.0, 0.0, 1e-12, 1e-6, v_lo], [max(s0_hi, s0_lo + 1), inf, inf, inf,
                                                         1.0, v_hi]
    return np.array(lo + [-inf] * n_bias), np.array(hi + [inf] * n_bias)
