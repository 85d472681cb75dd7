"""Parameter tables -> objects: the one conversion of a friction, actuator or sensor table
(robot TOML, scenario override, keyword dict) into Friction / LuGre / Actuator / Encoder,
used by :meth:`tdcac_arm.robot.Robot.with_params`.

A table updates the current object: its values replace the current ones, a table naming
another friction ``model`` or actuator ``type`` starts afresh, and keys of the other model
are refused by name.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ._params import call_with_keywords
from .actuators import Actuator
from .errors import ConfigError
from .friction import Friction, LuGre
from .sensors import Encoder

__all__ = ["update_from_table", "friction_from_table", "actuator_from_table",
           "encoder_from_table", "effort_limit"]


def effort_limit(model: pin.Model) -> np.ndarray:
    """URDF effort limits, N*m or N; a missing (zero) limit means unlimited."""
    return np.where(model.effortLimit > 0, model.effortLimit, np.inf)


def update_from_table(current: Any, value: Any, from_table: Any) -> Any:
    """``current`` if ``value`` is None, ``from_table(value)`` for a dict, else ``value``."""
    if value is None:
        return current
    return from_table(value) if isinstance(value, dict) else value


LUGRE_ONLY = ("sigma0", "sigma1", "sigma2")
EXACT_ONLY = ("coulomb_negative", "viscous", "stribeck_exponent")


def friction_from_table(current: Friction | LuGre, table: dict, n: int) -> Friction | LuGre:
    """``current`` updated by a friction table; ``model`` switches between the exact dry
    friction ("exact") and LuGre ("lugre"), and a table naming another model starts afresh."""
    table = dict(table)
    kind = "lugre" if isinstance(current, LuGre) else "exact"
    model = table.pop("model", kind)
    if model not in ("exact", "lugre"):
        raise ConfigError("friction.model", model, "one of: exact, lugre")
    wrong = [k for k in (EXACT_ONLY if model == "lugre" else LUGRE_ONLY) if k in table]
    if wrong:
        raise ConfigError(f"friction.{wrong[0]}", table[wrong[0]],
                          "only with model = \"exact\" (LuGre here has one Coulomb level, "
                          "sigma2 as its viscous term and a Gaussian Stribeck curve)"
                          if model == "lugre" else "only with model = \"lugre\"")
    if model == "exact":
        return (current if isinstance(current, Friction) else Friction.none(n)).replace(**table)
    base = current.to_dict() if model == kind else {}
    fields = {**base, **table}
    missing = [k for k in ("sigma0", "sigma1", "coulomb") if k not in fields]
    if missing:
        raise ConfigError(f"friction.{missing[0]}", None,
                          "required with model = \"lugre\" (sigma0, sigma1, coulomb; sigma2, "
                          "static and stribeck_velocity optional)")
    return call_with_keywords("friction", LuGre.create, n, fields)


def actuator_from_table(current: Actuator, table: dict, model: pin.Model) -> Actuator:
    """``current`` updated by an actuator table (a table naming another type starts afresh)."""
    same = table.get("type", current.kind) == current.kind
    base = {"type": current.kind, **current.params} if same else {}
    return Actuator.from_dict(current.n, {**base, **table}, effort_limit(model))


def encoder_from_table(current: Encoder, table: dict, n: int) -> Encoder:
    """``current`` updated by a sensor table; ``counts_per_rev`` replaces the resolution."""
    base = {"resolution": current.resolution, "noise_std": current.noise_std,
            "delay": current.delay}
    if "counts_per_rev" in table:
        base.pop("resolution")
    return Encoder.from_dict(n, {**base, **table})
