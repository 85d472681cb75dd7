"""The paper reproduction's figures (analogues of Figs. 10, 4, 7 and 8), drawn from a
:class:`~tdcac_arm.paper_result.PaperResult` or from plain arrays.

Like :mod:`.plots`: each function draws into the given ``ax``/``axes`` or a new
pyplot-free figure, returns the figure, runs no simulation and writes no file. Labels use
the paper's symbols (mathtext: gamma, eps_tilde, M_bar, Delta H).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..result import Result
from .plots import REVERSAL_LABEL, figure_of, joint_units, line_style, new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..paper_result import PaperResult

__all__ = ["plot_tracking_errors", "plot_compensator_magnitude", "plot_power_spectra",
           "plot_error_dynamics", "paper_figures"]

MM = 1e3  # mm per m


def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return figure_of(ax), ax
    fig = new_figure(figsize)
    return fig, fig.subplots()


def plot_tracking_errors(runs: Sequence[tuple[str, Result]], coulomb: float,
                         axes: Sequence[Axes] | None = None) -> Figure:
    """Fig. 10: the first joint's tracking error (mm or mrad) over t (s) of each (label,
    run), one axes per run, reference velocity reversals as grey lines (legend entry);
    ``coulomb`` (N or N·m) is shown in the titles."""
    if axes is None:
        fig = new_figure((8, 2.4 * len(runs) + 0.6))
        axs = list(fig.subplots(len(runs), 1, sharex=True, squeeze=False)[:, 0])
    else:
        axs = list(axes)
        fig = figure_of(axs[0])
    for k, (ax, (label, r)) in enumerate(zip(axs, runs)):
        u = joint_units(r)[0]
        ax.plot(r.t, r.error[:, 0] * u.scale, lw=0.8, **line_style(k))
        for j, tr in enumerate(r.reversal_times()[0]):
            ax.axvline(tr, color="0.6", lw=0.7, zorder=0, label=REVERSAL_LABEL if j == 0 else None)
        ax.set_ylabel(f"$e = q_d - q$ ({u.error})")
        ax.set_title(f"{label}: max $|e|$ = {np.abs(r.error).max() * u.scale:.3f} {u.error} "
                     f"($F_c$ = {coulomb:.3f} {u.effort})", fontsize=10)
    if runs and runs[0][1].reversal_times()[0].size:
        axs[0].legend(loc="best", framealpha=0.85, fontsize=8)
    axs[len(runs) - 1].set_xlabel("$t$ (s)")
    return fig


def plot_compensator_magnitude(gammas: Sequence[float] = (1.0, 10.0, 100.0, 1000.0),
                               ax: Axes | None = None) -> Figure:
    """Fig. 4: |G(j omega)| of eq. 22 (dimensionless) over omega = 0.1..1e4 rad/s, one curve
    per gamma (rad/s)."""
    from ..tuning import compensator_response

    fig, a = _axes(ax, (7, 4))
    w = np.geomspace(0.1, 1e4, 400)
    for k, g in enumerate(gammas):
        a.semilogx(w, np.abs(compensator_response(g, w)), label=f"$\\gamma$ = {g:g} rad/s",
                   **line_style(k))
    a.set_xlabel("$\\omega$ (rad/s)")
    a.set_ylabel("$|G(j\\omega)| = |\\tilde\\varepsilon\\, /\\, \\varepsilon|$")
    a.legend(loc="lower right", framealpha=0.85)  # the curves rise left to right
    a.grid(True, which="both", alpha=0.3)
    return fig


def plot_power_spectra(eps: np.ndarray, eps_tilde: np.ndarray, period: float, gamma: float,
                       ax: Axes | None = None) -> Figure:
    """Fig. 7: power spectra ((m/s^2)^2 per FFT bin, over Hz) of the TDE error ``eps`` and
    of the compensated ``eps_tilde``, one value per sample of ``period`` s; the cut-off
    ``gamma`` (rad/s) dashed at gamma / 2 pi Hz."""
    fig, a = _axes(ax, (7, 4))
    f = np.fft.rfftfreq(eps.size, period)
    for k, (x, lab) in enumerate(((eps, "$\\varepsilon$ (TDE error, filter input)"),
                                  (eps_tilde, "$\\tilde\\varepsilon$ (filter output)"))):
        a.loglog(f[1:], (np.abs(np.fft.rfft(x - x.mean())) ** 2)[1:] / x.size, lw=0.7,
                 label=lab, **line_style(k))
    a.axvline(gamma / (2 * np.pi), color="k", ls="--", lw=0.8,
              label=f"cut-off $\\gamma / 2\\pi$ = {gamma / (2 * np.pi):.3g} Hz")
    a.set_xlabel("frequency (Hz)")
    a.set_ylabel("power ((m/s$^2$)$^2$ per bin)")
    if ax is None:  # the spectra fill the axes: legend below them
        fig.legend(loc="outside lower center", ncols=3, frameon=False, fontsize=8)
    else:
        a.legend(loc="best", framealpha=0.85)
    return fig


def plot_error_dynamics(responses: Sequence[tuple[float, np.ndarray, np.ndarray]],
                        ax: Axes | None = None) -> Figure:
    """Fig. 8: closed-loop error (mm) over t (s) for Delta_H = delta(t - 1), one curve per
    (gamma rad/s, t s, error m)."""
    fig, a = _axes(ax, (7, 4))
    for k, (g, t, e) in enumerate(responses):
        a.plot(t, e * MM, label=f"$\\gamma$ = {g:g} rad/s", **line_style(k))
    a.set_xlabel("$t$ (s)")
    a.set_ylabel("$e$ (mm)")
    a.set_title("closed-loop error for $\\Delta H = \\delta(t - 1)$ "
                "(ideal motor, $\\bar M$ = true $a$)", fontsize=10)
    a.legend(loc="best", framealpha=0.85)
    return fig


def paper_figures(result: PaperResult) -> dict[str, Figure]:
    """The four figures of the report, keyed by the file name they are saved under."""
    s = result.setup
    eps, eps_tilde = result.tde_errors
    runs = [("TDC", result.tdc_run),
            (f"TDCAC, $\\gamma$ = {result.gamma_rad_s:g} rad/s", result.tdcac_run)]
    return {
        "fig10_tracking_error.png": plot_tracking_errors(runs, result.coulomb_friction_N),
        "fig4_compensator_magnitude.png": plot_compensator_magnitude(),
        "fig7_power_spectra.png": plot_power_spectra(eps, eps_tilde, s.period, s.gamma_per_sample),
        "fig8_error_dynamics.png": plot_error_dynamics(result.impulse_responses),
    }
