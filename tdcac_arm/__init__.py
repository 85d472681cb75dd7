"""tdcac_arm: Time Delay Control with Adaptive Compensator for robot arms with hard friction.

The public names below are imported on first use (PEP 562), so ``import tdcac_arm`` and
``tdcac-arm --version`` load neither Pinocchio nor numba: a command that needs no
simulation cannot fail on the compiled-code cache or a heavy import.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from .errors import ConfigError, DivergenceError, FormatError, ShapeError, TdcacError, UnknownNameError

__version__ = "0.1.0"

# public name -> submodule that defines it
_LAZY = {
    "Actuator": "actuators",
    "Friction": "friction", "LuGre": "friction",
    "DifferenceEstimator": "sensors", "Encoder": "sensors",
    "Robot": "robot",
    "Plant": "plant", "PlantState": "plant",
    "SimOptions": "simulation", "simulate": "simulation",
    "load_trajectory": "trajectory",
    "load_scenario": "scenario",
}

if TYPE_CHECKING:  # static analysers see the eager imports
    from .actuators import Actuator
    from .friction import Friction, LuGre
    from .plant import Plant, PlantState
    from .robot import Robot
    from .scenario import load_scenario
    from .sensors import DifferenceEstimator, Encoder
    from .simulation import SimOptions, simulate
    from .trajectory import load_trajectory

__all__ = [
    "__version__", "TdcacError", "ConfigError", "UnknownNameError", "ShapeError", "FormatError",
    "DivergenceError", "Actuator", "Friction", "LuGre", "Encoder", "DifferenceEstimator", "Robot",
    "Plant", "PlantState", "SimOptions", "simulate", "load_trajectory", "load_scenario",
]


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first access and keep the name here."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
