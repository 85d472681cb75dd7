"""Reproduce the paper's 1-DOF linear-motor experiment (Section 4, Tables 1-2, Figs. 4, 7, 8, 10).

This module owns the computation (:func:`compute_paper`: setup in, one frozen
:class:`PaperResult` out, types in :mod:`.paper_result`), writing its outputs
(:func:`run_paper`) and the calibrated robot file (:func:`write_calibrated_robot`). The
report text is built from the result alone in :mod:`.paper_report`; the figures are
drawn in :mod:`.viz.paper_figures`.

What is computed, in order:

1. friction calibration: the Coulomb level F_c of the motor such that TDC (Table 1:
   M_bar = 0.0003 V s^2/mm, K_D = 20, K_P = 100, L = 1 ms) has Table 2's max |error|
   (0.60 mm) on eq. 28, by the Illinois variant of regula falsi on F_c in a bracket
   (the error grows monotonically with F_c);
2. Table 2 by prediction: TDCAC's max |error| at that friction;
3. the gamma convention: TDCAC at gamma = 1.333 rad/s (Table 1 literally), at
   1.333 per sample (1333 rad/s) and on a log sweep;
4. the figures' data and the stability checks (eq. 20, Hsia).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .controllers import TDC, TDCAC
from .errors import ConfigError, TdcacError
from .io import atomic_write_text
from .paper_result import MM, GammaPoint, PaperResult, PaperSetup, SensitivityPoint, Stability
from .result import Result
from .robot import Robot
from .simulation import simulate
from .trajectory import DecayingSine, Trajectory, load_trajectory

__all__ = ["PaperSetup", "PaperResult", "GammaPoint", "Stability", "compute_paper", "run_paper",
           "calibrate_friction", "tdc_max_error", "impulse_response_closed_loop", "tde_errors",
           "link_run",
           "write_calibrated_robot"]


# a variant of the motor (one effect of the sensitivity study): (motor, F_c N) -> robot
Variant = Callable[[Robot, float], Robot]


def _motor(setup: PaperSetup, coulomb: float | None = None, variant: Variant | None = None
           ) -> Robot:
    m = Robot.load(setup.robot)
    m = m if coulomb is None else m.with_params(friction={"coulomb": coulomb})
    return m if variant is None else variant(m, float(m.friction.coulomb[0]))


def _run(setup: PaperSetup, coulomb: float, gamma: float | None,
         variant: Variant | None = None) -> Result:
    ctl = (TDC(1, mbar=setup.mbar, kp=setup.kp, kd=setup.kd) if gamma is None else
           TDCAC(1, mbar=setup.mbar, kp=setup.kp, kd=setup.kd, gamma=gamma))
    return simulate(_motor(setup, coulomb, variant), ctl, load_trajectory(setup.trajectory, 1),
                    setup.duration, period=setup.period, substeps=setup.substeps,
                    on_divergence="return", error_bound=setup.error_bound)


def tdc_max_error(setup: PaperSetup, coulomb: float, variant: Variant | None = None) -> float:
    """TDC's max |error| (m) on eq. 28 with Coulomb friction ``coulomb`` (N) on the motor
    (or on ``variant(motor, coulomb)``); inf when the run leaves the error bound."""
    r = _run(setup, coulomb, None, variant)
    return float(np.abs(r.error).max()) if r.diverged is None else float("inf")


def calibrate_friction(setup: PaperSetup, target: float | None = None,
                       bracket: tuple[float, float] | None = None, tol: float | None = None,
                       progress: Callable[[], None] | None = None,
                       variant: Variant | None = None) -> tuple[float, float, int]:
    """F_c (N) with tdc_max_error = ``target`` (m; default Table 2's TDC), to ``tol``
    relative, searched in ``bracket`` (N); defaults from ``setup``; ``variant`` as in
    :func:`tdc_max_error`. Returns (F_c N, error m, simulations)."""
    target = setup.table2_tdc_mm / MM if target is None else target
    a, b = setup.bracket if bracket is None else bracket
    tol = setup.tol if tol is None else tol
    fa = tdc_max_error(setup, a, variant) - target
    fb = tdc_max_error(setup, b, variant) - target
    evals, side = 2, 0
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:  # or an end diverged
        raise TdcacError(f"calibration: TDC max error {target} m is not reached for F_c in "
                         f"{(a, b)} N")
    c, fc = a, fa
    for _ in range(40):
        c = (a * fb - b * fa) / (fb - fa)
        fc = tdc_max_error(setup, c, variant) - target
        evals += 1
        if progress:
            progress()
        if abs(fc) <= tol * target:
            break
        # Illinois: halve the kept end's residual when the same end survives twice
        if fc * fb > 0:
            b, fb = c, fc
            if side == -1:
                fa /= 2
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb /= 2
            side = 1
    else:  # not within tol after 40 steps: an F_c that misses the target is no calibration
        raise TdcacError(f"calibration: TDC max error {target} m not reached to {tol:g} "
                         f"relative in 40 steps (last F_c {c:.6g} N, error {fc + target:.6g} m)")
    return c, fc + target, evals


def _sweep_point(args: tuple[PaperSetup, float, float]) -> GammaPoint:
    setup, coulomb, gamma = args
    r = _run(setup, coulomb, gamma)
    err = float(np.abs(r.error).max())
    stable = r.diverged is None and err < setup.error_bound
    return GammaPoint(gamma, err * MM if stable else None, bool(stable))


def _stability(setup: PaperSetup, gamma: float) -> Stability:
    from .tuning import eq20_bound, hsia_margin

    motor = _motor(setup)
    a = float(motor.mass_matrix(motor.home)[0, 0] / motor.actuator.gain[0])
    m = hsia_margin(motor, setup.mbar, samples=4)
    return Stability(a, m.norm, m.stable, float(eq20_bound(motor, setup.period, 0.0, 4)[0]),
                     float(eq20_bound(motor, setup.period, gamma, 4)[0]), gamma, setup.mbar)


def tde_errors(r: Result, setup: PaperSetup, trajectory: Trajectory | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """eps = u + eps_hat - xddot (eq. 13 with the compensator) and eps_tilde = eps_hat - eps,
    m/s^2 (rad/s^2) per sample, from the true logged velocities (xddot averaged over each
    period); the reference is ``trajectory`` (default the setup's)."""
    L = setup.period
    e, edot = r.error[:-1, 0], (r.qdot_ref - r.qdot)[:-1, 0]
    traj = load_trajectory(setup.trajectory, 1) if trajectory is None else trajectory
    qdd_d = traj.sample(r.t[:-1, None])[2][:, 0]
    u = qdd_d + setup.kd * edot + setup.kp * e
    xddot = np.diff(r.qdot[:, 0]) / L
    eps_hat = r.eps_hat[:-1, 0] if r.eps_hat is not None else np.zeros_like(u)
    eps = u + eps_hat - xddot
    return eps, eps_hat - eps


def link_run(setup: PaperSetup) -> tuple[Result, tuple[np.ndarray, np.ndarray]]:
    """Fig. 7 on the paper's own simulation plant (Fig. 5, robots/paper_link): TDCAC at
    Table 1's per-sample gamma with the link's M_bar (setup.link_mbar, kg m^2) and
    Table 1's K_D, K_P, L on eq. 28's shape at setup.link_amplitude rad; returns the run and
    its (eps, eps_tilde), rad/s^2 per sample."""
    ref = DecayingSine.create(1, setup.link_amplitude, setup.link_frequency_hz)
    ctl = TDCAC(1, mbar=setup.link_mbar, kp=setup.kp, kd=setup.kd, gamma=setup.gamma_per_sample)
    r = simulate(Robot.load(setup.link_robot), ctl, ref, setup.duration, period=setup.period,
                 substeps=setup.substeps, on_divergence="return", error_bound=setup.error_bound)
    return r, tde_errors(r, setup, ref)


def impulse_response_closed_loop(gamma: float, setup: PaperSetup,
                                 duration: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """(t s, error m) of the simulated loop (frictionless motor, ideal sensor, M_bar = true
    a, no voltage limit) for ``duration`` s when H steps by 1/L V at t = 1 s, i.e.
    Delta_H = 1.0 delta(t - 1) V s; ``gamma`` in rad/s."""
    from .sensors import Encoder

    motor = _motor(setup, 0.0).with_params(encoder=Encoder.create(1),
                                           actuator={"voltage_limit": np.inf})
    gain = float(motor.actuator.gain[0])
    a = float(motor.mass_matrix(motor.home)[0, 0]) / gain
    zero = DecayingSine.create(1, 0.0, 0.25)
    w = -gain / setup.period  # H = ... - w / gain jumps by +1/L
    r = simulate(motor, TDCAC(1, mbar=a, kp=setup.kp, kd=setup.kd, gamma=gamma), zero, duration,
                 period=setup.period, disturbance=lambda t: np.array([w if t >= 1.0 else 0.0]),
                 error_bound=10.0)
    return r.t, r.error[:, 0]


def compute_paper(setup: PaperSetup | None = None, *, workers: int = 2,
                  stage: Callable[[str], None] | None = None,
                  sensitivity: bool | dict[str, Sequence[float]] = False) -> PaperResult:
    """Calibrate, predict, sweep gamma (on ``workers`` processes), check stability and
    compute the figures' data; ``stage(name)`` is called as each of the four stages starts
    (five with ``sensitivity``: True runs tdcac_arm.paper_sensitivity's default grid, a
    dict {effect: values} that grid). Writes nothing."""
    setup = setup or PaperSetup()
    stage = stage or (lambda name: None)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("workers", workers, "an integer >= 1 (processes)")
    workers = min(workers, os.cpu_count() or 1)
    if sensitivity is not False and sensitivity is not True:
        from .paper_sensitivity import check_grid

        check_grid(setup, sensitivity)  # before the minutes of calibration and sweep
    ref = load_trajectory(setup.trajectory, 1)
    if not isinstance(ref, DecayingSine):
        raise TdcacError(f"the paper's reference is eq. 28, a decaying_sine trajectory; "
                         f"{setup.trajectory!r} is a {type(ref).__name__}")

    stage("calibrating F_c")
    fc, tdc_err, evals = calibrate_friction(setup)

    stage("gamma sweep")
    gammas = [setup.gamma_table1, setup.gamma_per_sample] + setup.sweep_gammas
    with ProcessPoolExecutor(max_workers=workers) as pool:
        link_job = pool.submit(link_run, setup)  # Fig. 7 on the link, beside the sweep
        points = list(pool.map(_sweep_point, [(setup, fc, g) for g in gammas]))
        link, link_eps = link_job.result()

    stage("figure runs")
    tdc_run = _run(setup, fc, None)
    ac_run = _run(setup, fc, setup.gamma_per_sample)
    impulses = tuple((g, *impulse_response_closed_loop(g, setup)) for g in setup.impulse_gammas)

    study: tuple[SensitivityPoint, ...] = ()
    findings: tuple[dict, ...] = ()
    if sensitivity is not False:
        from .paper_sensitivity import compute_sensitivity, sensitivity_findings

        stage("sensitivity")
        grid = None if sensitivity is True else sensitivity
        study = compute_sensitivity(setup, grid, workers=workers)
        base = points[1]  # TDCAC at the per-sample gamma on the motor as bundled
        baseline = SensitivityPoint("none", 0.0, "", tdc_err * MM, base.max_error_mm, fc)
        findings = tuple(sensitivity_findings(study, setup.table2_tdcac_mm, baseline))

    stage("stability")
    return PaperResult(
        setup=setup, coulomb_friction_N=fc, tdc_max_error_mm=tdc_err * MM,
        calibration_evaluations=evals, gamma_literal=points[0], gamma_per_sample=points[1],
        gamma_sweep=tuple(points[2:]), stability=_stability(setup, setup.gamma_per_sample),
        encoder_resolution_m=float(_motor(setup).encoder.resolution[0]),
        reference_amplitude_m=float(ref.amplitude[0]),
        reference_frequency_hz=float(ref.frequency_hz[0]),
        reversals=len(tdc_run.reversal_times()[0]), tdc_run=tdc_run, tdcac_run=ac_run,
        tde_errors=tde_errors(ac_run, setup), impulse_responses=impulses,
        sensitivity=study, sensitivity_findings=findings, link_run=link,
        link_tde_errors=link_eps)


PAPER_OUTPUTS = ("report.md", "paper.json", "*.png")  # what run_paper owns in its folder


def run_paper(out: str | Path = "paper_out", *, quiet: bool = False, workers: int = 2,
              write_robot_toml: bool = False, setup: PaperSetup | None = None,
              sensitivity: bool | dict[str, Sequence[float]] = False) -> PaperResult:
    """Compute (:func:`compute_paper`, ``sensitivity`` as there), then write DIR/report.md,
    DIR/paper.json and the figures (PNG); with ``write_robot_toml`` also the calibrated F_c
    into the bundled robot file. Returns the result, ``figures`` naming the files written.

    DIR is replaced as a whole (:func:`tdcac_arm.outdir.output_transaction`): it holds the
    complete old or the complete new set whatever interrupts the run, and is locked
    against a second writer from the start."""
    from tqdm import tqdm

    from .io import strict_json
    from .outdir import output_transaction
    from .paper_report import render_report
    from .viz.paper_figures import paper_figures
    from .viz.plots import save_figure

    with output_transaction(out, PAPER_OUTPUTS) as stage:
        bar = tqdm(total=7 if sensitivity is not False else 6, desc="paper", disable=quiet,
                   unit="stage")
        started: list[str] = []

        def stage_started(name: str) -> None:
            if started:  # a stage is done when the next one starts
                bar.update()
            started.append(name)
            bar.set_postfix_str(name)

        try:
            result = compute_paper(setup, workers=workers, stage=stage_started,
                                   sensitivity=sensitivity)
            stage_started("writing")
            figs = paper_figures(result)
            for name, fig in figs.items():
                save_figure(fig, stage / name)
            result = replace(result, figures=tuple(figs))
            atomic_write_text(stage / "paper.json", strict_json(result.to_dict(), indent=2))
            atomic_write_text(stage / "report.md", render_report(result))
            bar.update(bar.total - bar.n)
        finally:
            bar.close()
    if write_robot_toml:
        write_calibrated_robot(result.coulomb_friction_N, setup=result.setup)
    return result


def write_calibrated_robot(coulomb: float, path: str | Path | None = None,
                           setup: PaperSetup | None = None) -> Path:
    """Set ``[friction] coulomb`` to ``coulomb`` (N, 4 decimals) in the robot file ``path``
    (default: the bundled file of ``setup.robot``), atomically, keeping its comments and
    layout; returns the path."""
    import tomlkit

    from ._data import data_dir

    setup = setup or PaperSetup()
    path = Path(path) if path is not None else data_dir("robots") / f"{setup.robot}.toml"
    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    if "friction" not in doc:
        doc["friction"] = tomlkit.table()
    doc["friction"]["coulomb"] = float(f"{coulomb:.4f}")
    item = doc["friction"]["coulomb"]
    # set the text but keep the existing comment's column
    item.trivia.comment = (f"# N, calibrated by `tdcac-arm paper` (TDC max error = "
                           f"{setup.table2_tdc_mm:#.2g} mm)")
    item.trivia.comment_ws = item.trivia.comment_ws or "  "
    return atomic_write_text(path, tomlkit.dumps(doc))
