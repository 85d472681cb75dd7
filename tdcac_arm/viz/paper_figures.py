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

    from ..paper_result import PaperResult, SensitivityPoint

__all__ = ["plot_tracking_errors", "plot_compensator_magnitude", "plot_power_spectra",
           "plot_error_dynamics", "plot_sensitivity", "paper_figures"]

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
                       ax: Axes | None = None, unit: str = "m", title: str | None = None
                       ) -> Figure:
    """Fig. 7: power spectra ((unit/s^2)^2 per FFT bin, over Hz; ``unit`` m or rad) of the
    TDE error ``eps`` and of the compensated ``eps_tilde``, one value per sample of
    ``period`` s; the cut-off ``gamma`` (rad/s) dashed at gamma / 2 pi Hz."""
    fig, a = _axes(ax, (7, 4))
    f = np.fft.rfftfreq(eps.size, period)
    for k, (x, lab) in enumerate(((eps, "$\\varepsilon$ (TDE error, filter input)"),
                                  (eps_tilde, "$\\tilde\\varepsilon$ (filter output)"))):
        a.loglog(f[1:], (np.abs(np.fft.rfft(x - x.mean())) ** 2)[1:] / x.size, lw=0.7,
                 label=lab, **line_style(k))
    a.axvline(gamma / (2 * np.pi), color="k", ls="--", lw=0.8,
              label=f"cut-off $\\gamma / 2\\pi$ = {gamma / (2 * np.pi):.3g} Hz")
    a.set_xlabel("frequency (Hz)")
    a.set_ylabel(f"power (({unit}/s$^2$)$^2$ per bin)")
    if title:
        a.set_title(title, fontsize=10)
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


def plot_sensitivity(points: Sequence[SensitivityPoint], baseline_mm: float | None,
                     target_mm: float, axes: Sequence[Axes] | None = None,
                     neutral: dict[str, float] | None = None) -> Figure:
    """The sensitivity study: TDCAC's max |error| (mm, F_c recalibrated on TDC each time)
    over each effect's values, one axes per effect, with the model's prediction without any
    effect (``baseline_mm``) and the measured ``target_mm`` as horizontal lines; an effect
    with a ``neutral`` value (where it is absent) starts its curve at the baseline there."""
    effects = list(dict.fromkeys(p.effect for p in points))
    if axes is None:
        cols = min(3, max(1, len(effects)))
        rows = -(-len(effects) // cols)
        fig = new_figure((3.2 * cols, 2.6 * rows + 0.5))
        axs = list(fig.subplots(rows, cols, squeeze=False).ravel())
        for extra in axs[len(effects):]:
            extra.set_visible(False)
    else:
        axs = list(axes)
        fig = figure_of(axs[0])
    for ax, effect in zip(axs, effects):
        pts = [p for p in points if p.effect == effect]
        xs = [p.value for p in pts if p.tdcac_mm is not None]
        ys = [p.tdcac_mm for p in pts if p.tdcac_mm is not None]
        if neutral and effect in neutral and baseline_mm is not None:
            xs, ys = [neutral[effect]] + xs, [baseline_mm] + ys
        ax.plot(xs, ys, marker="o", **line_style(1))
        for p in pts:
            if p.tdcac_mm is None:  # not calibrated or unstable: marked on the axis
                ax.plot(p.value, target_mm, "x", color="C3")
        ax.axhline(target_mm, color="C3", lw=0.8, ls="--", label="paper (Table 2)")
        if baseline_mm is not None:
            ax.axhline(baseline_mm, color="0.5", lw=0.8, ls=":", label="model, no effect")
        ax.set_title(effect, fontsize=10)
        ax.set_xlabel(pts[0].unit)
        ax.set_ylabel("TDCAC max $|e|$ (mm)")
        ax.set_ylim(bottom=0)
    if effects:
        axs[0].legend(loc="best", fontsize=7, framealpha=0.85)
    return fig


def paper_figures(result: PaperResult) -> dict[str, Figure]:
    """The figures of the report, keyed by the file name they are saved under (the
    sensitivity figure only when the result has the study)."""
    s = result.setup
    eps, eps_tilde = result.tde_errors
    runs = [("TDC", result.tdc_run),
            (f"TDCAC, $\\gamma$ = {result.gamma_rad_s:g} rad/s", result.tdcac_run)]
    figs = {
        "fig10_tracking_error.png": plot_tracking_errors(runs, result.coulomb_friction_N),
        "fig4_compensator_magnitude.png": plot_compensator_magnitude(),
        "fig7_power_spectra.png": plot_power_spectra(eps, eps_tilde, s.period, s.gamma_per_sample),
        "fig8_error_dynamics.png": plot_error_dynamics(result.impulse_responses),
    }
    if result.link_tde_errors is not None:
        le, lt = result.link_tde_errors
        figs["fig7_power_spectra_link.png"] = plot_power_spectra(
            le, lt, s.period, s.gamma_per_sample, unit="rad",
            title="1-DOF link of Fig. 5 (l = 1 m, m = 1 kg, Coulomb friction)")
    if result.sensitivity:
        from ..paper_sensitivity import NEUTRAL

        figs["sensitivity.png"] = plot_sensitivity(result.sensitivity, result.tdcac_max_error_mm,
                                                   s.table2_tdcac_mm, neutral=NEUTRAL)
    return figs
