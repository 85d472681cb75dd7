"""The paper reproduction's setup and results: :class:`PaperSetup` (Table 1 and Section 4
settings), :class:`PaperResult` (every number and curve the report, paper.json and the
figures show) and its parts, all frozen. ``to_dict`` gives paper.json's schema.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .result import Result

__all__ = ["PaperSetup", "PaperResult", "GammaPoint", "Stability", "SensitivityPoint"]

MM = 1e3  # mm per m
# paper.json's "setup" predates the other PaperSetup fields; it keeps recording only these
_JSON_SETUP_FIELDS = ("mbar", "kp", "kd", "period", "gamma_table1", "duration", "trajectory")


@dataclass(frozen=True)
class PaperSetup:
    """Table 1 and Section 4 settings, SI units (M_bar 0.0003 V s^2/mm = 0.3 V s^2/m).

    Attributes:
        mbar: M_bar, V s^2/m.
        kp, kd: K_P (1/s^2) and K_D (1/s).
        period: controller period L, s.
        gamma_table1: Table 1's gamma as printed (1.333; the unit is the question the
            "gamma convention" answers).
        duration: simulated time, s (two periods of the 0.25 Hz reference).
        trajectory: bundled reference (eq. 28).
        robot: bundled plant (eq. 25).
        substeps: plant steps per period.
        error_bound: |error| (m) beyond which a run counts as unstable.
        table2_tdc_mm, table2_tdcac_mm: Table 2, the measured max |error|s, mm.
        bracket: F_c search interval, N.
        tol: relative tolerance of the calibrated TDC max |error|.
        sweep_range: first and last gamma of the log sweep, rad/s.
        sweep_points: number of sweep points.
        impulse_gammas: gammas of Fig. 8, rad/s.
        link_robot: the paper's simulated 1-DOF link (Fig. 5), for Fig. 7 on it.
        link_mbar: its M_bar, kg m^2 (0.1 of its 1.0 kg m^2, as Table 1's 0.105 a; assumed).
        link_amplitude, link_frequency_hz: its reference, eq. 28's shape, rad and Hz
            (assumed: the paper is silent).
    """

    mbar: float = 0.3
    kp: float = 100.0
    kd: float = 20.0
    period: float = 1e-3
    gamma_table1: float = 1.333
    duration: float = 8.0
    trajectory: str = "paper_decaying_sine"
    robot: str = "linear_motor"
    substeps: int = 10
    error_bound: float = 0.05
    table2_tdc_mm: float = 0.60
    table2_tdcac_mm: float = 0.048
    bracket: tuple[float, float] = (0.5, 20.0)
    tol: float = 1e-3
    sweep_range: tuple[float, float] = (1.0, 3000.0)
    sweep_points: int = 12
    impulse_gammas: tuple[float, ...] = (10.0, 50.0, 100.0)
    link_robot: str = "paper_link"
    link_mbar: float = 0.1
    link_amplitude: float = 0.5
    link_frequency_hz: float = 0.25

    @property
    def gamma_per_sample(self) -> float:
        """Table 1's gamma read as a per-sample gain: gamma_table1 / L, rad/s."""
        return self.gamma_table1 / self.period

    @property
    def sweep_gammas(self) -> list[float]:
        """The log sweep's gammas, rad/s, rounded to 0.001."""
        return [float(g) for g in np.round(np.geomspace(*self.sweep_range, self.sweep_points), 3)]

    def to_dict(self) -> dict[str, Any]:
        """The settings paper.json records (SI units, as the attributes)."""
        return {k: getattr(self, k) for k in _JSON_SETUP_FIELDS}


@dataclass(frozen=True)
class GammaPoint:
    """TDCAC at one gamma (rad/s): max |error| in mm (None when unstable) and stability."""

    gamma_rad_s: float
    max_error_mm: float | None
    stable: bool

    def to_dict(self) -> dict[str, Any]:
        """The point as in paper.json."""
        return asdict(self)


@dataclass(frozen=True)
class SensitivityPoint:
    """One effect at one value with F_c recalibrated on TDC (tdcac_arm.paper_sensitivity).

    Attributes:
        effect: the effect's name; value: its value in ``unit``.
        tdc_mm: TDC's max |error| at the recalibrated F_c (Table 2's 0.60 mm within the
            calibration tolerance), mm; when no F_c calibrates, TDC's at the bracket's low end.
        tdcac_mm: TDCAC's predicted max |error|, mm (None: unstable or not calibrated).
        coulomb_N: the recalibrated F_c, N (None: the effect alone exceeds TDC's 0.60 mm).
    """

    effect: str
    value: float
    unit: str
    tdc_mm: float
    tdcac_mm: float | None
    coulomb_N: float | None

    def to_dict(self) -> dict[str, Any]:
        """The point as in paper.json's "sensitivity"."""
        return asdict(self)


@dataclass(frozen=True)
class Stability:
    """Stability checks for the setup's gains.

    Attributes:
        true_a: the motor's a = M R / K_T, V s^2/m.
        hsia_norm, hsia_stable: Hsia's ||1 - M_bar / a|| (dimensionless) and whether < 1.
        eq20_bound_gamma0, eq20_bound: eq. 20's bound on M_bar at gamma = 0 and at
            ``gamma``, V s^2/m.
        gamma: the gamma of ``eq20_bound``, rad/s.
        mbar: M_bar, V s^2/m.
    """

    true_a: float
    hsia_norm: float
    hsia_stable: bool
    eq20_bound_gamma0: float
    eq20_bound: float
    gamma: float
    mbar: float

    @property
    def eq20_satisfied(self) -> bool:
        """Whether M_bar is below eq. 20's bound at both gammas."""
        return self.mbar < min(self.eq20_bound_gamma0, self.eq20_bound)

    def to_dict(self) -> dict[str, Any]:
        """The checks as in paper.json."""
        return {"true_a_V_s2_per_m": self.true_a, "hsia_norm": self.hsia_norm,
                "hsia_stable": self.hsia_stable,
                "eq20_bound_V_s2_per_m": {"gamma_0": self.eq20_bound_gamma0,
                                          f"gamma_{self.gamma:g}": self.eq20_bound},
                "mbar_V_s2_per_m": self.mbar}


@dataclass(frozen=True)
class PaperResult:
    """Everything the reproduction found, with the setup it used.

    Attributes:
        setup: the settings.
        coulomb_friction_N: calibrated F_c, N.
        tdc_max_error_mm: TDC's max |error| at F_c, mm.
        calibration_evaluations: simulations the calibration took.
        gamma_literal, gamma_per_sample: TDCAC at gamma_table1 rad/s and at
            gamma_table1 / L rad/s.
        gamma_sweep: TDCAC on the log sweep of gamma.
        stability: eq. 20 and Hsia for the gains.
        encoder_resolution_m: the motor's encoder step, m.
        reference_amplitude_m, reference_frequency_hz: eq. 28's amplitude (m) and f (Hz).
        reversals: reference velocity reversals in ``duration``.
        tdc_run, tdcac_run: the TDC and TDCAC (gamma_per_sample) runs at F_c (Fig. 10).
        tde_errors: eps and eps_tilde of the TDCAC run, m/s^2 per sample (Fig. 7).
        impulse_responses: (gamma rad/s, t s, error m) of the Fig. 8 loop per impulse gamma.
        figures: the figure files written with the result (names, empty until written).
        sensitivity: the one-effect-at-a-time study (empty unless asked for).
        sensitivity_findings: per effect, whether and where TDCAC reaches Table 2's value
            (tdcac_arm.paper_sensitivity.sensitivity_findings; empty without the study).
        link_run, link_tde_errors: TDCAC on the paper's 1-DOF link (Fig. 5) and its eps,
            eps_tilde (rad/s^2 per sample) for Fig. 7 on that plant.
    """

    setup: PaperSetup
    coulomb_friction_N: float
    tdc_max_error_mm: float
    calibration_evaluations: int
    gamma_literal: GammaPoint
    gamma_per_sample: GammaPoint
    gamma_sweep: tuple[GammaPoint, ...]
    stability: Stability
    encoder_resolution_m: float
    reference_amplitude_m: float
    reference_frequency_hz: float
    reversals: int
    tdc_run: Result = field(repr=False, compare=False)
    tdcac_run: Result = field(repr=False, compare=False)
    tde_errors: tuple[np.ndarray, np.ndarray] = field(repr=False, compare=False)
    impulse_responses: tuple[tuple[float, np.ndarray, np.ndarray], ...] = field(
        repr=False, compare=False)
    figures: tuple[str, ...] = ()
    sensitivity: tuple[SensitivityPoint, ...] = ()
    sensitivity_findings: tuple[dict[str, Any], ...] = ()
    link_run: Result | None = field(default=None, repr=False, compare=False)
    link_tde_errors: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False,
                                                                   compare=False)

    @property
    def gamma_rad_s(self) -> float:
        """The gamma of the Table 2 prediction (the per-sample reading), rad/s."""
        return self.gamma_per_sample.gamma_rad_s

    @property
    def tdcac_max_error_mm(self) -> float | None:
        """Predicted TDCAC max |error|, mm (None if unstable)."""
        return self.gamma_per_sample.max_error_mm

    @property
    def reading_that_reproduces_table2(self) -> str:
        """The gamma reading whose max |error| is closest (in ratio) to Table 2's TDCAC."""
        cands = {f"literal ({self.gamma_literal.gamma_rad_s:g} rad/s)": self.gamma_literal,
                 f"per sample ({self.gamma_per_sample.gamma_rad_s:g} rad/s)": self.gamma_per_sample}
        ok = {k: p.max_error_mm for k, p in cands.items()
              if p.stable and p.max_error_mm is not None}
        if not ok:
            return "neither (both unstable)"
        return min(ok, key=lambda k: abs(math.log(ok[k] / self.setup.table2_tdcac_mm)))

    def to_dict(self) -> dict[str, Any]:
        """paper.json's content (errors in mm, friction in N, gamma in rad/s)."""
        s = self.setup
        out = {
            "tdc_max_error_mm": self.tdc_max_error_mm,
            "tdcac_max_error_mm": self.tdcac_max_error_mm,
            "coulomb_friction_N": self.coulomb_friction_N,
            "gamma_rad_s": self.gamma_rad_s,
            "gamma_literal": self.gamma_literal.to_dict(),
            "gamma_per_sample": self.gamma_per_sample.to_dict(),
            "gamma_sweep": [p.to_dict() for p in self.gamma_sweep],
            "table2_paper": {"tdc_mm": s.table2_tdc_mm, "tdcac_mm": s.table2_tdcac_mm},
            "calibration_evaluations": self.calibration_evaluations,
            "setup": s.to_dict(),
            "mbar_V_s2_per_mm": s.mbar / MM,
            "stability": self.stability.to_dict(),
            "figures": list(self.figures),
            "reading_that_reproduces_table2": self.reading_that_reproduces_table2,
        }
        if self.link_run is not None:
            s_ = self.setup
            out["paper_link"] = {
                "robot": s_.link_robot, "mbar_kg_m2": s_.link_mbar,
                "reference_amplitude_rad": s_.link_amplitude,
                "tdcac_max_error_mrad": float(np.abs(self.link_run.error).max()) * 1e3,
                "diverged": self.link_run.diverged is not None}
        if self.sensitivity:  # only with --sensitivity: the plain paper.json is unchanged
            out["sensitivity"] = [p.to_dict() for p in self.sensitivity]
            out["sensitivity_findings"] = list(self.sensitivity_findings)
            from .paper_sensitivity import assumptions  # it imports this module

            out["sensitivity_assumptions"] = assumptions(s)
        return out
