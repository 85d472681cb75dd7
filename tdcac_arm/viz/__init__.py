"""Visual outputs: matplotlib plots of results (:mod:`.plots`), controllers compared
(:mod:`.comparison`), the paper's figures (:mod:`.paper_figures`) and meshcat 3-D views
(:mod:`.animation` static HTML, :mod:`.live` live viewer).

Submodules are imported lazily so that plotting does not load meshcat and vice versa.
Plot functions return figures and never switch matplotlib's backend; writing PNGs is
:func:`save_figure`'s job, called by the runners.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {
    "export_animation_html": "animation",
    "serve_live": "live",
    "plot_tracking_error": "plots",
    "plot_command_torque": "plots",
    "plot_friction": "plots",
    "plot_friction_velocity": "plots",
    "plot_sweep": "sweeps",
    "plot_result": "plots",
    "plot_comparison": "comparison",
    "save_figure": "plots",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
