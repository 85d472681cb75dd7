"""What the data can and cannot determine, checked around a friction fit.

Before fitting (:func:`precheck`): enough sliding samples in each direction, enough for the
parameters, a varying position for Fourier terms. After (:func:`check_stribeck`,
:func:`check_shape`, :func:`no_effect`): motion beyond the Stribeck curve, a model's shape
parameter determined, a parameter with no effect. Each raises an
:class:`~tdcac_arm.errors.IdentificationError` naming the parameter and why.
"""

from __future__ import annotations

import numpy as np

from .errors import IdentificationError
from .friction_models import Bias, param_names
from .identify_data import FrictionData

__all__ = ["MIN_SLIDING", "precheck", "no_effect", "check_shape", "check_stribeck"]

MIN_SLIDING = 10  # sliding samples needed per direction (per parameter set, below)


def precheck(model: str, data: list[FrictionData], sliding: list[np.ndarray],
              thresholds: list[float], bias: Bias) -> None:
    """The parameters that too little motion leaves undetermined, named before fitting."""
    v = np.concatenate([d.v[s] for d, s in zip(data, sliding)])
    th = f"{min(thresholds):.3g}" if len(set(thresholds)) == 1 else \
        f"{min(thresholds):.3g}..{max(thresholds):.3g}"
    n_pos, n_neg = int((v > 0).sum()), int((v < 0).sum())
    if model == "lugre":
        if n_pos + n_neg < MIN_SLIDING:
            raise IdentificationError("coulomb", f"only {n_pos + n_neg} samples slide "
                                      f"(|v| >= {th}); at least {MIN_SLIDING} are needed")
    else:
        for name, count, sign in (("coulomb", n_pos, ">"), ("coulomb_negative", n_neg, "<")):
            if count < MIN_SLIDING:
                raise IdentificationError(name, f"only {count} sliding samples with v {sign} "
                                          f"{'' if sign == '>' else '-'}{th} (the stick "
                                          f"threshold); at least {MIN_SLIDING} are needed")
    n_par = len(param_names(model, bias))
    if len(v) < n_par + MIN_SLIDING:
        raise IdentificationError(param_names(model, bias)[-1], f"{len(v)} sliding samples "
                                  f"for {n_par} parameters")
    if bias.terms and not np.ptp(np.concatenate([d.q for d in data])) > 0:
        raise IdentificationError("fourier_cos1", "the position does not vary in the data")


def no_effect(model: str, name: str, p: dict[str, float]) -> str:
    if model == "stribeck" and name in ("stribeck_velocity", "stribeck_exponent") and \
            p["static"] - max(p["coulomb"], p["coulomb_negative"]) <= 1e-9 * p["static"]:
        return ("the data show no Stribeck dip (the fit has static = coulomb), so the "
                "Stribeck curve has no effect; fit coulomb_viscous instead")
    return "it has no effect on the predicted friction of these data"


# the parameter that carries a model's extra physics; undetermined, the model is not supported
# by the data (a 1-sigma interval reaching zero: no Stribeck dip, no pre-sliding)
_SHAPE = {"stribeck": ("stribeck_exponent", "the shape of the Stribeck dip (the data show "
                       "no clear dip); fit coulomb_viscous"),
          "lugre": ("sigma0", "the bristle stiffness (the data show no pre-sliding "
                    "displacement); fit stribeck or coulomb_viscous")}


def check_shape(model: str, params: dict[str, float], stderr: dict[str, float]) -> None:
    if model not in _SHAPE:
        return
    name, what = _SHAPE[model]
    if stderr[name] > abs(params[name]):
        raise IdentificationError(name, f"standard error {stderr[name]:.3g} exceeds the "
                                  f"value {params[name]:.3g}: the data do not determine "
                                  f"{what}")


def check_stribeck(p: dict[str, float], data: list[FrictionData],
                    sliding: list[np.ndarray]) -> None:
    """The Coulomb levels are only seen where the Stribeck curve has decayed (to 5 %)."""
    v = np.concatenate([d.v[s] for d, s in zip(data, sliding)])
    vs, delta = p["stribeck_velocity"], p["stribeck_exponent"]
    v_decayed = vs * np.log(20.0) ** (1.0 / delta)  # exp(-(v / vs)^delta) = 0.05
    above = int((np.abs(v) > v_decayed).sum())
    if above < MIN_SLIDING:
        raise IdentificationError("coulomb", f"no motion above the Stribeck velocity: "
                                  f"{above} samples have |v| > {v_decayed:.3g} (where the "
                                  f"Stribeck curve has decayed to 5 %; v_s = {vs:.3g}, "
                                  f"delta = {delta:.3g}, max |v| = {np.abs(v).max():.3g}); the "
                                  f"Coulomb level cannot be told from the static level: record "
                                  f"faster motion or fit coulomb_viscous")
