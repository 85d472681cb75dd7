"""Figures of a friction identification (tdcac_arm.identify): friction against velocity
(measured samples and the fitted model) and measured vs fitted friction over time, one
panel per file. Figures are :class:`matplotlib.figure.Figure` objects outside pyplot
(:func:`tdcac_arm.viz.plots.new_figure`); saving is the caller's
(:func:`tdcac_arm.viz.plots.save_figure`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from .plots import COLORS, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..identify import Identification
    from ..identify_data import FrictionData

__all__ = ["plot_identified_velocity", "plot_identified_time"]

_MAX_POINTS = 20_000  # scatter points per panel (every k-th sample beyond)


def _panels(n: int, height: float) -> tuple["Figure", list]:
    fig = new_figure((7.0, 0.6 + height * n))
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    return fig, list(axes)


def _role(ident: "Identification", d: "FrictionData") -> str:
    return "fitted" if d.name in ident.sources else "validation"


def plot_identified_velocity(ident: "Identification", data: Sequence["FrictionData"]
                             ) -> "Figure":
    """Measured friction against velocity (grey: stick samples, |v| < v_stick) and the
    model along the same samples (N*m or N over rad/s or m/s), one panel per file."""
    fig, axes = _panels(len(data), 2.6)
    rows = {f.file: f for f in ident.fit + ident.validation}
    for ax, d in zip(axes, data):
        k = max(1, len(d.t) // _MAX_POINTS)
        pred = ident.predict(d)
        row = rows.get(d.name)
        stick = np.abs(d.v) < (row.v_stick if row else 0.0)
        ax.scatter(d.v[::k][~stick[::k]], d.tau[::k][~stick[::k]], s=1, color=COLORS[0],
                   alpha=0.3, label="measured (sliding)", rasterized=True)
        ax.scatter(d.v[::k][stick[::k]], d.tau[::k][stick[::k]], s=1, color="0.6",
                   alpha=0.4, label="measured (stick)", rasterized=True)
        ax.scatter(d.v[::k], pred[::k], s=1, color=COLORS[1], label=f"{ident.model} fit",
                   rasterized=True)
        rms = f", RMS {row.rms_Nm:.3g} N*m" if row else ""
        ax.set_title(f"{d.name} ({_role(ident, d)}{rms})", fontsize=9)
        ax.set_ylabel("friction [N*m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("velocity [rad/s]")
    axes[0].legend(loc="best", fontsize=7, markerscale=6)
    return fig


def plot_identified_time(ident: "Identification", data: Sequence["FrictionData"]) -> "Figure":
    """Measured and fitted friction over time (N*m or N over s), one panel per file."""
    fig, axes = _panels(len(data), 2.2)
    for ax, d in zip(axes, data):
        ax.plot(d.t, d.tau, color=COLORS[0], lw=0.6, label="measured")
        ax.plot(d.t, ident.predict(d), color=COLORS[1], lw=0.8, ls="--",
                label=f"{ident.model} fit")
        ax.set_title(f"{d.name} ({_role(ident, d)})", fontsize=9)
        ax.set_ylabel("friction [N*m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=7)
    return fig
