"""Gain tuning aids: the Hsia stability margin, the paper's eq. 20 bound, an M_bar
suggestion, and the adaptive compensator's frequency response (eq. 22).

Inertias are expressed in *command units*: for a drive with gain g (torque per
command unit) the controller's M_bar multiplies accelerations to give commands, so
the plant inertia it must be compared with is ``M_u(q) = diag(1/g) M(q)``
(for the voltage-driven motor, ``M R / K_T`` of eq. 25).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._params import per_joint, positive_float, positive_int
from .errors import ConfigError
from .robot import Robot

__all__ = ["HsiaMargin", "hsia_margin", "eq20_bound", "suggest_mbar", "suggest_armature",
           "compensator_response", "sample_configurations", "command_inertia"]

_C_GRID = np.geomspace(1e-3, 1e2, 51)  # M_bar = c * D: the scales suggest_mbar brackets on


@dataclass(frozen=True)
class HsiaMargin:
    """Worst case over sampled configurations of ``A(q) = I - M_u(q)^-1 M_bar``.

    Attributes:
        norm: max_q ||A(q)||_2 (sufficient condition: < 1).
        spectral_radius: max_q rho(A(q)) (necessary for the discrete TDE loop: < 1).
        worst_q: configuration (rad or m) where the norm is largest.
        samples: number of configurations checked.
    """

    norm: float
    spectral_radius: float
    worst_q: list[float]
    samples: int

    @property
    def stable(self) -> bool:
        """Hsia's sufficient condition ||I - M^-1 M_bar|| < 1 holds everywhere sampled."""
        return self.norm < 1.0

    def to_dict(self) -> dict:
        """Plain data, with ``stable``."""
        return {**self.__dict__, "stable": self.stable}


def sample_configurations(robot: Robot, samples: int = 200, seed: int = 0) -> np.ndarray:
    """Uniform samples within the joint limits (infinite or > pi limits clipped to +-pi),
    plus the home configuration first."""
    samples = positive_int("samples", samples)
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    rng = np.random.default_rng(seed)
    qs = rng.uniform(lo, hi, size=(samples, robot.n))
    qs[0] = robot.home
    return qs


def joint_inertia(robot: Robot, q: np.ndarray, data: Any = None) -> np.ndarray:
    """M(q) as the drive sees it at low frequency, kg*m^2 (kg): the rigid-body mass matrix
    plus, on a geared joint (tdcac_arm.gears), the rotor behind the gear, N^2 J_m."""
    M = robot.mass_matrix(q, data)
    gears = robot.actuator.gears
    return M if gears is None else M + np.diag(gears.reflected_inertia)


def command_inertia(robot: Robot, q: np.ndarray, data: Any = None) -> np.ndarray:
    """M_u(q) = diag(1/gain) M(q), the inertia seen by the command (symmetric part of M;
    :func:`joint_inertia`, so a geared joint's rotor is included)."""
    return joint_inertia(robot, q, data) / robot.actuator.gain[:, None]


def hsia_margin(robot: Robot, mbar: Any, samples: int = 200, seed: int = 0) -> HsiaMargin:
    """Check Hsia's TDC condition ||I - M_u^-1(q) M_bar|| < 1 over the workspace."""
    mb = per_joint("mbar", mbar, robot.n, min_value=0.0, strict=True)
    data = robot.model.createData()
    qs = sample_configurations(robot, samples, seed)
    worst, rho_max, worst_q = -1.0, 0.0, qs[0]
    eye = np.eye(robot.n)
    for q in qs:
        A = eye - np.linalg.solve(command_inertia(robot, q, data), np.diag(mb))
        nrm = float(np.linalg.norm(A, 2))
        rho_max = max(rho_max, float(np.abs(np.linalg.eigvals(A)).max()))
        if nrm > worst:
            worst, worst_q = nrm, q
    return HsiaMargin(worst, rho_max, [float(x) for x in worst_q], len(qs))


def eq20_bound(robot: Robot, period: float, gamma: Any, samples: int = 200,
               seed: int = 0) -> np.ndarray:
    """The paper's eq. 20, read dimensionally: alpha_i < (2 + L gamma_i) / ((1 + L gamma_i) rho),
    rho the smallest eigenvalue of M_u^-1 over the sampled workspace. Returns the bound per joint.

    As printed, eq. 20 multiplies by rho (an inverse inertia) and so compares an inertia
    with an inverse inertia; dividing is the reading that gives back Hsia's 1-DOF TDC
    condition alpha < 2 M at gamma = 0 (see docs/paper.md)."""
    L = positive_float("L", period)
    g = per_joint("gamma", gamma, robot.n, min_value=0.0)
    data = robot.model.createData()
    rho = min(float(np.linalg.eigvalsh(np.linalg.inv(command_inertia(robot, q, data))).min())
              for q in sample_configurations(robot, samples, seed))
    return (2 + L * g) / ((1 + L * g) * rho)


def suggest_mbar(robot: Robot, target: float = 0.9, diagonal: Any = None, samples: int = 200,
                 seed: int = 0) -> tuple[np.ndarray, HsiaMargin]:
    """Largest c with hsia_margin(c * D) <= target, D = ``diagonal`` (default: the
    workspace minimum of each M_u,ii). Returns (M_bar, its margin).

    The margin is not monotone in c (it falls, then rises once M_bar overshoots the
    smallest inertia), so c is bracketed on a log grid and refined by bisection.
    """
    if not 0 < target < 1:
        raise ConfigError("target", target, "must be in (0, 1)")
    data = robot.model.createData()
    qs = sample_configurations(robot, samples, seed)
    if diagonal is None:
        D = np.min([np.diag(command_inertia(robot, q, data)) for q in qs], axis=0)
    else:
        D = per_joint("diagonal", diagonal, robot.n, min_value=0.0, strict=True)
    margin = lambda c: hsia_margin(robot, c * D, samples, seed).norm  # noqa: E731
    grid = _C_GRID
    values = np.array([margin(c) for c in grid])
    ok = np.flatnonzero(values <= target)
    if ok.size == 0:
        best = float(values.min())
        reachable = math.ceil(best * 100 + 1e-9) / 100  # the smallest 2-decimal target above
        fix = (f"raise the target to {reachable:g} or more (tdcac-arm tune --target "
               f"{reachable:g}; in a scenario with mbar = \"auto\" the key tuning_target = "
               f"{reachable:g}) or add armature" if reachable < 1 else
               "no target below 1 is reachable: add armature (robot file, kg*m^2 or kg)"
               + _armature_hint(robot, target, samples, seed))
        raise ConfigError("target", target, f"Hsia margin {target:g} unreachable for robot "
                          f"{robot.name}: the best margin on M_bar = c * "
                          f"{np.round(D, 4).tolist()} is {best:.3f} (c = "
                          f"{grid[values.argmin()]:.3g}); {fix}")
    lo = grid[ok[-1]]
    hi = grid[ok[-1] + 1] if ok[-1] + 1 < grid.size else lo
    for _ in range(30):  # the margin grows again past its minimum: refine the largest c
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(mid) <= target else (lo, mid)
    return lo * D, hsia_margin(robot, lo * D, samples, seed)


def suggest_armature(robot: Robot, target: float = 0.9, samples: int = 200,
                     seed: int = 0) -> np.ndarray:
    """The armature per joint (kg*m^2 or kg; the robot's own included) with which
    :func:`suggest_mbar` reaches the Hsia margin ``target``: the robot's armature plus the
    smallest ``s * w``, ``w`` each joint's largest M_ii over the sampled workspace (so every
    joint gets the same armature relative to its own inertia). The robot's armature if it
    already suffices; ConfigError if even ``s = 1000`` does not.

    Reflected rotor inertia is what real geared joints have and URDFs leave out; it makes
    M(q) diagonal-dominant, which is what Hsia's condition needs (a bigger s always helps:
    as s grows, M_u^-1 M_bar tends to a diagonal matrix a scalar c can bring near I).
    """
    if not 0 < target < 1:
        raise ConfigError("target", target, "must be in (0, 1)")
    n = robot.n
    data = robot.model.createData()
    qs = sample_configurations(robot, samples, seed)
    M = np.array([joint_inertia(robot, q, data) for q in qs])
    diag = np.arange(n)
    w = M[:, diag, diag].max(axis=0)
    gain = robot.actuator.gain[:, None]
    eye = np.eye(n)

    order = _C_GRID[np.argsort(np.abs(np.log(_C_GRID)))]  # c near 1 first: usually the best

    def reaches(s: float) -> bool:  # some M_bar = c * D of suggest_mbar's grid meets target
        Mu = (M + s * np.diag(w)) / gain
        D = Mu[:, diag, diag].min(axis=0)
        return any(float(np.linalg.norm(eye - np.linalg.solve(Mu, np.broadcast_to(
            np.diag(c * D), Mu.shape)), 2, axis=(1, 2)).max()) <= target for c in order)

    if reaches(0.0):
        return robot.armature
    lo, hi = math.log(1e-3), math.log(1e3)
    if not reaches(math.exp(hi)):
        raise ConfigError("target", target, f"Hsia margin {target:g} unreachable for robot "
                          f"{robot.name} even with armature 1000 times its joint inertias")
    for _ in range(14):  # bisection in log s: 0.1 % of s, enough for a suggestion
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if reaches(math.exp(mid)) else (mid, hi)
    hi = math.exp(hi)
    return robot.armature + hi * w


def _armature_hint(robot: Robot, target: float, samples: int, seed: int) -> str:
    """``"; e.g. armature = [...] reaches it"`` for suggest_mbar's unreachable message."""
    try:
        arm = suggest_armature(robot, target, samples, seed)
    except ConfigError:
        return ""
    shown = [float(f"{a:.3g}") for a in arm]
    return f"; armature = {shown} reaches {target:g} (tuning.suggest_armature)"


def compensator_response(gamma: float, omega: np.ndarray) -> np.ndarray:
    """G(j w) = eps_tilde / eps = -(j w / gamma) / (1 + j w / gamma), eq. 22 (complex)."""
    g = positive_float("gamma", gamma)
    jw = 1j * np.asarray(omega, float) / g
    return -jw / (1 + jw)
