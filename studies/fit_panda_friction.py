#!/usr/bin/env python
"""Fit the exact dry-friction law of ``tdcac_arm.Friction`` to the Panda friction of Gaz et al.

Source model (per joint i, qdot in rad/s, tau in N*m):

    tau_f(qdot) = phi1 / (1 + exp(-phi2 (qdot + phi3))) - phi1 / (1 + exp(-phi2 phi3))

C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic Identification
of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based
Optimization", IEEE RA-L 4(4), 2019. The 7 x 3 numbers below are copied from the
authors' repository marcocognetti/FrankaEmikaPandaDynModel, files
``cpp/panda_dyn_model_example/include/franka_model.h`` (FI_1i, FI_2i, FI_3i) and
``matlab/dyn_model_panda/get_FrictionTorque.m`` (rows 1, 4, 3 of ``fp``); both agree.

Target law (``tdcac_arm.friction.Friction``), sliding branch for v != 0:

    v > 0:   F_c+ + (F_s - F_c+) exp(-|v/v_s|^delta) + b v
    v < 0: -(F_c- + (F_s - F_c-) exp(-|v/v_s|^delta)) + b v

with one F_s, v_s, delta, b per joint and F_s >= max(F_c+, F_c-). The two branches of the
sigmoid are fitted together (the sigmoid is asymmetric because of phi3: its magnitude
saturates at phi1 s(-phi2 phi3) for qdot -> +inf and at phi1 s(phi2 phi3) for qdot -> -inf,
s the logistic function), on |qdot| in [vmin, vmax] (default 0.005..2 rad/s, the Panda's
speed range; linear grid, ``--points`` per branch).

Two fits per joint, both by ``scipy.optimize.least_squares`` (bounded, 'trf'):

* ``cv``  (used for robots/panda.toml): F_c+, F_c-, b; F_s = max(F_c+, F_c-) at rest
  only (no Stribeck curve).
* ``str`` (check): adds F_s >= max(F_c+, F_c-) and v_s (delta fixed, ``--delta``, or
  fitted with ``--fit-delta``). The sigmoid rises monotonically from 0 on each branch, so
  a Stribeck dip (a bound that *falls* from F_s to F_c) cannot follow it: this fit either
  collapses onto ``cv`` (F_s - F_c -> 0 or v_s -> its lower bound) or degenerates (F_c -> 0
  with a Gaussian as wide as the speed range imitating the saturation, a few % lower RMS,
  not physical); the script reports which. Note that the sigmoid is continuous with tau_f(0) = 0, so its limit for
  qdot -> 0+ is 0: it carries no breakaway (static) level at all -- F_s cannot be read
  off it; it is set to max(F_c+, F_c-), the loader's default.

Also printed (diagnostics): ``free``, the same law without F_s >= F_c (not loadable),
whose F_s is the curve's low-speed intercept and comes out near 0, as it must; ``sat``,
pure Coulomb at the sigmoid's saturation levels (b = 0).

Prints tables and TOML-ready lists on stdout; writes no file.

Usage::

    python studies/fit_panda_friction.py
    python studies/fit_panda_friction.py --points 800 --vmin 0.005 --vmax 2 --delta 2
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import least_squares

from tdcac_arm.friction import Friction, gaz_sigmoid_friction

# Gaz et al. 2019, joints 1..7 (see the module docstring for the source files).
PHI1 = np.array([0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489])  # N*m
PHI2 = np.array([5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336])  # s/rad
PHI3 = np.array([0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526])  # rad/s

VS_MIN = 1e-3  # rad/s, lower bound of v_s in the Stribeck fit


def law(v: np.ndarray, fc_p: float, fc_n: float, fs: float, vs: float, delta: float,
        b: float) -> np.ndarray:
    """Sliding friction torque of the exact law at v != 0 (signed, N*m)."""
    e = np.exp(-np.abs(v / vs) ** delta) if vs > 0 else np.zeros_like(v)
    mag = np.where(v > 0, fc_p + (fs - fc_p) * e, fc_n + (fs - fc_n) * e)
    return np.sign(v) * mag + b * v


def fit_cv(v: np.ndarray, tau: np.ndarray) -> dict:
    """F_c+, F_c-, b >= 0; F_s = max(F_c+, F_c-) only at rest."""
    def res(x):
        return law(v, x[0], x[1], max(x[0], x[1]), 0.0, 2.0, x[2]) - tau
    r = least_squares(res, [0.5, 0.5, 0.0], bounds=([0, 0, 0], [np.inf, np.inf, np.inf]),
                      x_scale=[0.1, 0.1, 0.1], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    fc_p, fc_n, b = r.x
    return dict(fc_p=fc_p, fc_n=fc_n, fs=max(fc_p, fc_n), vs=0.0, delta=2.0, b=b)


def fit_stribeck(v: np.ndarray, tau: np.ndarray, start: dict, delta: float,
                 fit_delta: bool, constrained: bool = True) -> dict:
    """F_c+, F_c-, s, v_s, b (, delta); F_s = max(F_c+, F_c-) + s with s >= 0 (or free)."""
    def unpack(x):
        fc_p, fc_n, s, vs, b = x[:5]
        return fc_p, fc_n, max(fc_p, fc_n) + s, vs, (x[5] if fit_delta else delta), b

    def res(x):
        fc_p, fc_n, fs, vs, d, b = unpack(x)
        return law(v, fc_p, fc_n, fs, vs, d, b) - tau

    s_lo = 0.0 if constrained else -np.inf
    lo, hi = [0, 0, s_lo, VS_MIN, 0], [np.inf, np.inf, np.inf, 10.0, np.inf]
    best = None
    for s0 in (1e-3, 0.05, 0.2) if constrained else (-0.2, -0.05, 1e-3):
        for vs0 in (0.02, 0.1, 0.3):
            x0 = [start["fc_p"], start["fc_n"], s0, vs0, start["b"]]
            if fit_delta:
                x0, lo2, hi2 = x0 + [delta], lo + [0.5], hi + [5.0]
            else:
                lo2, hi2 = lo, hi
            r = least_squares(res, x0, bounds=(lo2, hi2), xtol=1e-14, ftol=1e-14, gtol=1e-14)
            if best is None or r.cost < best.cost:
                best = r
    fc_p, fc_n, fs, vs, d, b = unpack(best.x)
    return dict(fc_p=fc_p, fc_n=fc_n, fs=fs, vs=vs, delta=d, b=b)


def sigmoid_limits(j: int) -> tuple[float, float]:
    """|tau_f| of joint j for qdot -> +inf and qdot -> -inf, N*m."""
    return (float(PHI1[j] / (1 + np.exp(PHI2[j] * PHI3[j]))),
            float(PHI1[j] / (1 + np.exp(-PHI2[j] * PHI3[j]))))


def errors(p: dict, v: np.ndarray, tau: np.ndarray) -> tuple[float, float]:
    e = law(v, p["fc_p"], p["fc_n"], p["fs"], p["vs"], p["delta"], p["b"]) - tau
    return float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vmin", type=float, default=0.005, help="smallest |qdot| fitted, rad/s")
    ap.add_argument("--vmax", type=float, default=2.0, help="largest |qdot| fitted, rad/s")
    ap.add_argument("--points", type=int, default=400, help="grid points per branch")
    ap.add_argument("--delta", type=float, default=2.0, help="Stribeck exponent (fixed)")
    ap.add_argument("--fit-delta", action="store_true", help="fit delta too (Stribeck fit)")
    a = ap.parse_args()

    w = np.linspace(a.vmin, a.vmax, a.points)
    v = np.concatenate([-w[::-1], w])

    print("Panda joint friction: exact law fitted to Gaz et al. (RA-L 2019) sigmoid")
    print(f"grid: |qdot| in [{a.vmin:g}, {a.vmax:g}] rad/s, {a.points} points per branch "
          f"(linear), both branches fitted together; delta = "
          f"{'fitted' if a.fit_delta else f'{a.delta:g}'} in the Stribeck fit\n")
    print("sigmoid limits, N*m:  j  tau(+inf)=phi1 s(-phi2 phi3)  |tau(-inf)|=phi1 s(phi2 phi3)"
          "  tau(0)")
    for j in range(7):
        sp, sn = sigmoid_limits(j)
        t0 = float(gaz_sigmoid_friction(np.array(0.0), PHI1[j], PHI2[j], PHI3[j]))
        print(f"                      {j + 1}  {sp:26.4f}  {sn:29.4f}  {t0:6.1g}")
    print()

    rows = []
    hdr = (f"{'j':>2} {'fit':>4} {'F_c+':>7} {'F_c-':>7} {'F_s':>7} {'v_s':>7} {'delta':>5} "
           f"{'b':>7} {'RMS':>7} {'max|e|':>7} {'RMS/sat':>7}")
    print("fits (N*m, rad/s, N*m*s/rad); RMS and max error over both branches, N*m")
    print(hdr)
    print("-" * len(hdr))
    for j in range(7):
        tau = gaz_sigmoid_friction(v, PHI1[j], PHI2[j], PHI3[j])
        cv = fit_cv(v, tau)
        st = fit_stribeck(v, tau, cv, a.delta, a.fit_delta)
        fr = fit_stribeck(v, tau, cv, a.delta, a.fit_delta, constrained=False)
        sp, sn = sigmoid_limits(j)
        sat = dict(fc_p=sp, fc_n=sn, fs=max(sp, sn), vs=0.0, delta=2.0, b=0.0)
        for tag, p in (("cv", cv), ("str", st), ("free", fr), ("sat", sat)):
            rms, emax = errors(p, v, tau)
            vs = f"{p['vs']:7.4f}" if p["vs"] > 0 else f"{'-':>7}"
            print(f"{j + 1:>2} {tag:>4} {p['fc_p']:7.4f} {p['fc_n']:7.4f} {p['fs']:7.4f} {vs} "
                  f"{p['delta']:5.2f} {p['b']:7.4f} {rms:7.4f} {emax:7.4f} "
                  f"{rms / (0.5 * (sp + sn)):7.1%}")
        rms_cv, _ = errors(cv, v, tau)
        rms_st, _ = errors(st, v, tau)
        gain = 1 - rms_st / rms_cv
        if (st["fs"] - max(st["fc_p"], st["fc_n"]) < 1e-3 or st["vs"] <= 1.01 * VS_MIN
                or gain < 0.01):
            verdict = "collapses onto cv (no Stribeck dip)"
        elif st["vs"] > 0.5 * a.vmax or min(st["fc_p"], st["fc_n"]) < 0.1 * min(cv["fc_p"], cv["fc_n"]):
            verdict = ("degenerate: F_c -> 0 and a Gaussian as wide as the speed range imitate "
                       "the saturation; rejected")
        else:
            verdict = "finds a Stribeck dip"
        rows.append((cv, rms_cv))
        print(f"{'':>2} {'':>4} Stribeck fit: {verdict} (RMS {-gain:+.1%} vs cv)")
    print()

    # Cross-check: the fitted law evaluated by tdcac_arm.friction.Friction itself.
    fr = Friction.create(7, coulomb=[r[0]["fc_p"] for r in rows],
                         coulomb_negative=[r[0]["fc_n"] for r in rows],
                         static=[r[0]["fs"] for r in rows], viscous=[r[0]["b"] for r in rows])
    dev = 0.0
    for x in v:
        mine = np.array([law(np.array([x]), **r[0])[0] for r in rows])
        dev = max(dev, float(np.abs(fr.kinetic(np.full(7, x)) - mine).max()))
    print(f"check: Friction.kinetic of the 'cv' table matches the fitted law to {dev:.1e} N*m\n")

    # TOML-ready lists of the fit used (cv)
    def fmt(key):
        return "[" + ", ".join(f"{r[0][key]:.4f}" for r in rows) + "]"
    print("robots/panda.toml [friction] (fit 'cv'):")
    print(f"coulomb = {fmt('fc_p')}")
    print(f"coulomb_negative = {fmt('fc_n')}")
    print(f"static = {fmt('fs')}")
    print(f"viscous = {fmt('b')}")
    print("RMS error per joint, N*m: ["
          + ", ".join(f"{r[1]:.4f}" for r in rows) + "]")


if __name__ == "__main__":
    main()
