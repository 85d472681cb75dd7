"""The ``[friction]`` block of an identified model, ready for a robot TOML file, and the
replay that reads it back.

Keys are the robot files' (tdcac_arm.robot_loading.FRICTION_SCHEMA): ``coulomb``,
``coulomb_negative``, ``viscous`` (+ ``static``, ``stribeck_velocity``,
``stribeck_exponent`` for ``stribeck``); for LuGre ``model = "lugre"`` with ``sigma0``,
``sigma1``, ``sigma2``, ``coulomb``, ``static``, ``stribeck_velocity``. Values are per
joint: scalars for the identified joint alone, or lists over a robot's joints (the other
joints keep the robot's values) when a robot is given. Numbers are written with repr, so
the block reloads bit for bit. Terms the plant does not apply (the offset and the Fourier
terms in position: a sensor or rigid-body-model bias, not friction) are written as
comments with their values. Units: N*m (N), rad/s (m/s), s.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .friction import LuGre
from .friction_models import PARAM_UNITS, plant_model
from .identify import Identification
from .identify_data import FrictionData
from .io import tomllib

__all__ = ["friction_toml", "read_friction_block", "replay"]


def _value(x: float) -> str:
    return repr(float(x))


def _comment(text: str) -> str:
    """Text safe inside a TOML comment: a control character (a newline in a file name or a
    joint label would end the comment and inject a key) is written escaped."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def _string(text: str) -> str:
    """A TOML basic string: JSON's escapes are TOML's, and TOML also wants DEL escaped."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def friction_toml(ident: Identification, robot: Any = None) -> str:
    """The block as TOML text (``robot``: a tdcac_arm.Robot whose joint ``ident.joint``
    was identified, for per-joint lists)."""
    m = ident.model
    p = ident.plant_params()
    files = ", ".join(ident.sources)
    lines = ["[friction]",
             _comment(f"# identified by tdcac-arm identify (model {m}) from {files}"
                      + (f", joint {ident.joint}" if ident.joint else "")),
             _comment("# " + "; ".join(f"{f.file}: RMS {f.rms_Nm:.4g} N*m over {f.samples} "
                                       f"rows" for f in ident.fit))]
    if m == "lugre":
        lines.append('model = "lugre"')
    if m == "coulomb_viscous":
        lines.append("# static = max(coulomb, coulomb_negative) (the loader's default): "
                     "breakaway at the Coulomb level, no Stribeck curve")
    lists = robot is not None and robot.n > 1 and ident.joint is not None and m != "lugre"
    j = robot.joint_index(ident.joint) if lists else 0
    current = robot.friction.to_dict() if lists else {}
    text: str
    if robot is not None and robot.n > 1 and not lists:
        lines.append(_comment(f"# the scalars below apply to every joint; for joint "
                              f"{ident.joint} only, give lists over {robot.joint_names}"))
    for k, v in p.items():
        unit = PARAM_UNITS[k]
        if lists:
            vals = list(current[k])
            vals[j] = v
            text = "[" + ", ".join(_value(x) for x in vals) + "]"
        else:
            text = _value(v)
        lines.append(f"{k} = {text}  # {unit}")
    lines.append(f"source = {_string(f'tdcac-arm identify, model {m}, from {files}')}")
    lines.append("# not applied by the plant (a sensor or rigid-body-model bias, not friction):")
    lines.append(f"#   offset = {_value(ident.params['offset'])}  # N*m, constant")
    if ident.bias.terms:
        lines.append(f"#   position terms: q0 = {_value(ident.bias.q0)} rad, period P = "
                     f"{_value(ident.bias.period)} rad, sum_k c_k cos(2 pi k (q - q0) / P)"
                     " + s_k sin(...)")
        for i in range(1, ident.bias.terms + 1):
            lines.append(f"#   fourier_cos{i} = {_value(ident.params[f'fourier_cos{i}'])}, "
                         f"fourier_sin{i} = {_value(ident.params[f'fourier_sin{i}'])}  # N*m")
    return "\n".join(lines) + "\n"


def read_friction_block(text: str, joint_index: int = 0) -> tuple[str, dict[str, float]]:
    """(model, plant parameters of one joint) from a ``[friction]`` block's TOML text."""
    block = dict(tomllib.loads(text)["friction"])
    model = str(block.pop("model", ""))
    block.pop("source", None)
    vals = {k: float(v[joint_index] if isinstance(v, list) else v) for k, v in block.items()}
    if not model:
        model = "stribeck" if "static" in vals else "coulomb_viscous"
    return model, vals


def replay(ident: Identification, data: FrictionData, robot: Any = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """Drive the plant's friction object, built from the written block, along the logged
    velocity of ``data``: (friction the plant applies, that plus the bias terms), N*m.

    The second equals :meth:`Identification.predict` bit for bit when the block is right.
    """
    j = robot.joint_index(ident.joint) if robot is not None and robot.n > 1 and \
        ident.joint is not None and ident.model != "lugre" else 0
    model, vals = read_friction_block(friction_toml(ident, robot), j)
    law = plant_model(model, vals)
    v = data.v[:, None]
    if isinstance(law, LuGre):
        law.z = law.steady_state(v[0])
        plant = law.simulate(v, data.dt)[:, 0]
    else:
        plant = law.kinetic(v)[:, 0]
    names = ident.bias.names()
    bias = ident.bias.basis(data.q) @ np.array([ident.params[n] for n in names])
    return plant, plant + bias
