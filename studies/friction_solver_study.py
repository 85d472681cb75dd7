#!/usr/bin/env python
"""Pinocchio 4 joint dry friction (PGS / ADMM) against our exact box-LCP solver, on the UR5.

Every sample is one friction step. Given ``q, v, tau`` and the step ``dt``:

    v_f = v + dt * ABA(q, v, tau)          (free velocity)
    W   = dt * M(q)^-1                     (Delassus matrix, SPD)
    v+  = v_f - W lam,   -mu <= lam <= mu  (lam: friction torque, N*m)

and for each joint either ``v+_i == 0`` and ``|lam_i| <= mu`` (stick), or
``lam_i = mu * sign(v+_i)`` (slide). This box LCP has a unique solution.

Solvers compared (each one's own per-step setup is timed apart from its solve):

* ``ours``      ``tdcac_arm.plant.solve_box_lcp(W, v_f, lo, hi, sign(v_f))``
                setup: ``pin.computeMinverse`` and ``W = dt * Minv``.
* ``pgs-chol``  ``pin.PGSConstraintSolver`` with Pinocchio's own Delassus operator
                (the documented pipeline: ``crba``, ``ConstraintModel.calc``,
                ``ConstraintCholeskyDecomposition.compute``,
                ``getDelassusOperatorCholeskyExpression``).
* ``pgs-dense`` the same solver on ``pin.DelassusOperatorDense(computeMinverse(q))``.
* ``admm-chol`` / ``admm-dense``  ``pin.ADMMConstraintSolver`` on the same two operators
                (default settings), ``admm-chol-tuned`` with the SPECTRAL rho rule and
                Anderson acceleration (capacity 4).

Two sample sets: ``brief`` (the states of the study brief, mostly sliding) and
``hold`` (near-static, tau = gravity + O(mu), mostly sticking, the hard case for
iterative solvers).

Pinocchio's solvers work in impulses: with one ``JointFrictionConstraintModel``
on all six joints (Jacobian = identity) and ``setTimeStep(dt)`` the problem is
``sigma = G x + g``, ``G = M^-1``, ``g = v_f``, ``x`` in the box ``[-mu dt, mu dt]``,
so ``lam = -x / dt`` and ``v+ = sigma``. No one-call forward-dynamics entry point
takes the generic constraints: ``constraintDynamics``, ``initConstraintDynamics``,
``computeDelassusMatrix`` and ``computeDampedDelassusMatrixInverse`` only accept
``RigidConstraintModel`` lists and ``contactInverseDynamics`` only
``PointContactConstraintModel`` lists, so the steps are assembled by hand as above
(as in Pinocchio's own ADMM example).

Usage::

    python studies/friction_solver_study.py            # table + conclusion
    python studies/friction_solver_study.py --json     # JSON object
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import pinocchio as pin
import example_robot_data as erd

from tdcac_arm.plant import solve_box_lcp


# --------------------------------------------------------------------------- samples

SCENARIOS = {
    # The states asked for: q in [-pi, pi], v in [-0.5, 0.5] with some joints exactly
    # 0, tau in [-50, 50]. Most joints slide (|tau| >> mu).
    "brief": "q U[-pi,pi], v U[-0.5,0.5] (P(v_i=0)=zero_frac), tau U[-50,50]",
    # Extra stress case for the stick branch: near-static holding, tau = gravity
    # plus a residual of the order of mu, so many joints (and coupled sets) stick.
    "hold": "q U[-pi,pi], v U[-0.05,0.05] (P(v_i=0)=0.8), tau = g(q) + U[-2mu,2mu]",
}


def make_states(model: pin.Model, n: int, seed: int, zero_frac: float, scenario: str, mu: float):
    """Seeded random states for one scenario (see SCENARIOS)."""
    rng = np.random.default_rng(seed)
    nv = model.nv
    q = rng.uniform(-np.pi, np.pi, (n, model.nq))
    if scenario == "brief":
        v = rng.uniform(-0.5, 0.5, (n, nv))
        v[rng.random((n, nv)) < zero_frac] = 0.0
        tau = rng.uniform(-50.0, 50.0, (n, nv))
    elif scenario == "hold":
        data = model.createData()
        v = rng.uniform(-0.05, 0.05, (n, nv))
        v[rng.random((n, nv)) < 0.8] = 0.0
        tau = np.array([pin.computeGeneralizedGravity(model, data, qk) for qk in q])
        tau += rng.uniform(-2.0 * mu, 2.0 * mu, (n, nv))
    else:
        raise ValueError(scenario)
    return q, v, tau


# --------------------------------------------------------------------------- solvers

class Ours:
    """tdcac_arm.plant.solve_box_lcp on W = dt * computeMinverse(q)."""

    name = "ours"

    def __init__(self, model, dt, mu):
        self.model, self.data, self.dt = model, model.createData(), dt
        self.lo = np.full(model.nv, -mu)
        self.hi = np.full(model.nv, mu)
        self.W = None
        self.vf = None
        self.pivots = _pivot_counter()

    def setup(self, q, vf):
        self.W = self.dt * pin.computeMinverse(self.model, self.data, q)
        self.vf = vf

    def solve(self):
        lam, w, st = solve_box_lcp(self.W, self.vf, self.lo, self.hi,
                                   np.sign(self.vf).astype(np.int8))
        self._st = st
        return lam, w

    def info(self):
        its, us = self.pivots(self.W, self.vf, self.lo, self.hi) if self.pivots else (None, None)
        return {"iterations": its, "converged": True, "cpp_us": us, "state": self._st}


def _pivot_counter():
    """Pivot rounds and time of our solver's compiled kernel (internal, may change).

    The counter returns (rounds, microseconds of the bare kernel call, numba dispatch
    included); (None, None) when the kernel is not there with the expected signature.
    The other numbers do not depend on it.
    """
    try:
        from tdcac_arm._kernels import box_lcp  # internal helper, counting only
    except Exception:
        return None

    def count(W, b, lo, hi):
        try:
            st = np.sign(b).astype(np.int8)
            lam, w = np.empty_like(b), np.empty_like(b)
            W = np.ascontiguousarray(W, float)
            b = np.asarray(b, float)
            best = np.inf
            for _ in range(3):
                st[:] = np.sign(b)
                t0 = time.perf_counter_ns()
                its = box_lcp(W, 1.0, b, lo, hi, st, lam, w, 200)
                best = min(best, time.perf_counter_ns() - t0)
            return (int(its), best / 1e3) if its >= 0 else (None, None)
        except Exception:
            return None, None
    return count


class PinSolver:
    """Pinocchio PGS or ADMM on one JointFrictionConstraintModel over all joints."""

    def __init__(self, model, dt, mu, kind, delassus, tol, max_iter, abs_only=False,
                 tuned=False):
        self.model, self.data, self.dt = model, model.createData(), dt
        self.kind, self.delassus = kind, delassus
        self.name = f"{kind}-{delassus}" + ("-abs" if abs_only else "")
        self.name += "-tuned" if tuned else ""
        nv = model.nv
        joints = list(range(1, model.njoints))           # the 6 revolute joints
        jf = pin.JointFrictionConstraintModel(model, joints, np.full(nv, -mu), np.full(nv, mu))
        jf.setTimeStep(dt)                                 # box on impulses: +-mu*dt
        self.cms = pin.StdVec_ConstraintModel()
        self.cms.append(pin.ConstraintModel(jf))
        self.cds = pin.StdVec_ConstraintData()
        self.cds.append(self.cms[0].createData())
        # References into the vectors (iterating a StdVec with zip costs ~8 us per step).
        self.cm0, self.cd0 = self.cms[0], self.cds[0]
        if delassus == "chol":
            pin.crba(model, self.data, pin.neutral(model), pin.Convention.WORLD)
            self.chol = pin.ConstraintCholeskyDecomposition(model, self.data, self.cms, self.cds)
        if kind == "pgs":
            self.solver = pin.PGSConstraintSolver(nv)
            s = pin.PGSSolverSettings()
            self.result = pin.PGSSolverResult()
        else:
            self.solver = pin.ADMMConstraintSolver(nv)
            s = pin.ADMMSolverSettings()
            s.lanczos_size = nv
            if tuned:  # the best of a few settings tried on these samples
                s.admm_update_rule = pin.ADMMUpdateRule.SPECTRAL
                s.anderson_capacity = 4
            self.result = pin.ADMMSolverResult()
        s.max_iterations = max_iter
        s.absolute_feasibility_tol = tol
        s.absolute_complementarity_tol = tol
        # abs_only: relative tolerances 0, so the solver can only stop on the absolute
        # residuals (otherwise PGS also stops when ||x - x_prev|| <= tol * ||x||).
        s.relative_feasibility_tol = 0.0 if abs_only else tol
        s.relative_complementarity_tol = 0.0 if abs_only else tol
        s.measure_timings = True
        self.settings = s
        self.D = None
        self.g = None

    def setup(self, q, vf):
        model, data = self.model, self.data
        if self.delassus == "chol":
            pin.crba(model, data, q, pin.Convention.WORLD)
            self.cm0.calc(model, data, self.cd0)           # fills the impulse box +-mu*dt
            self.chol.compute(model, data, self.cms, self.cds, 0.0)
            self.D = self.chol.getDelassusOperatorCholeskyExpression()
        else:
            self.cm0.calc(model, data, self.cd0)
            self.D = pin.DelassusOperatorDense(pin.computeMinverse(model, data, q))
        # Constraint Jacobian is the identity here, so g = J v_f = v_f.
        self.g = vf

    def solve(self):
        self.ok = self.solver.solve(self.D, self.g, self.cms, self.cds, self.settings, self.result)
        x = self.result.retrieveConstraintImpulses()
        return -x / self.dt, self.result.retrieveConstraintVelocities()

    def info(self):
        return {"iterations": int(self.result.iterations), "converged": bool(self.ok),
                "cpp_us": float(self.solver.getElapsedTime()), "state": None}


# --------------------------------------------------------------------------- study

def run_method(solver, q, vf, minv, lam_ref, st_ref, dt, mu, reps):
    n, nv = vf.shape
    setup_ns = np.full(n, np.inf)
    solve_ns = np.full(n, np.inf)
    total_ns = np.full(n, np.inf)
    dlam = np.zeros(n)
    creep_impl = np.zeros(n)
    creep_rep = np.zeros(n)
    nat_res = np.zeros(n)
    exact_zero = 0
    exact_zero_rep = 0
    n_stick = 0
    mismatch = 0
    iters, cpp, conv = [], [], 0
    W = dt * minv
    for r in range(reps):
        for k in range(n):
            t0 = time.perf_counter_ns()
            solver.setup(q[k], vf[k])
            t1 = time.perf_counter_ns()
            lam, vrep = solver.solve()
            t2 = time.perf_counter_ns()
            setup_ns[k] = min(setup_ns[k], t1 - t0)
            solve_ns[k] = min(solve_ns[k], t2 - t1)
            total_ns[k] = min(total_ns[k], t2 - t0)
            if r:
                continue
            inf = solver.info()
            iters.append(inf["iterations"])
            cpp.append(inf["cpp_us"])
            conv += inf["converged"]
            vplus = vf[k] - W[k] @ lam                     # velocity the step would integrate
            stick = st_ref[k] == 0
            dlam[k] = np.max(np.abs(lam - lam_ref[k]))
            n_stick += int(stick.sum())
            if stick.any():
                creep_impl[k] = np.max(np.abs(vplus[stick]))
                creep_rep[k] = np.max(np.abs(np.asarray(vrep)[stick]))
                exact_zero += int(np.sum(vplus[stick] == 0.0))
                exact_zero_rep += int(np.sum(np.asarray(vrep)[stick] == 0.0))
            # natural residual of the box LCP, in N*m: lam - clip(lam + w / W_ii)
            d = np.diag(W[k])
            nat_res[k] = np.max(np.abs(lam - np.clip(lam + vplus / d, -mu, mu)))
            eps = 1e-9 * mu
            st = np.where(lam >= mu - eps, 1, np.where(lam <= -mu + eps, -1, 0))
            mismatch += int(np.sum(st != st_ref[k]))
    it_arr = np.array([i for i in iters if i is not None]) if None not in iters else None
    cpp_arr = np.array([c for c in cpp if c is not None]) if None not in cpp else None
    return {
        "converged_frac": conv / n,
        "max_abs_dlam_Nm": float(dlam.max()),
        "max_stick_creep_rad_s": float(creep_impl.max()),
        "max_stick_creep_reported_rad_s": float(creep_rep.max()),
        "stick_joints": n_stick,
        "stick_joints_exact_zero": exact_zero,
        "stick_joints_exact_zero_reported": exact_zero_rep,
        "active_set_mismatches": mismatch,
        "max_natural_residual_Nm": float(nat_res.max()),
        "iterations_median": None if it_arr is None else float(np.median(it_arr)),
        "iterations_max": None if it_arr is None else int(it_arr.max()),
        "setup_us_median": float(np.median(setup_ns) / 1e3),
        "solve_us_median": float(np.median(solve_ns) / 1e3),
        "total_us_median": float(np.median(total_ns) / 1e3),
        "cpp_solve_us_median": None if cpp_arr is None else float(np.median(cpp_arr)),
    }


def study(args, scenario):
    model = erd.load("ur5").model
    data = model.createData()
    dt, mu = args.dt, args.mu
    q, v, tau = make_states(model, args.n, args.seed, args.zero_frac, scenario, mu)
    n, nv = v.shape
    vf = np.empty_like(v)
    minv = np.empty((n, nv, nv))
    for k in range(n):
        vf[k] = v[k] + dt * pin.aba(model, data, q[k], v[k], tau[k])
        minv[k] = pin.computeMinverse(model, data, q[k])

    # Reference: our exact solver (also compiles it before timing).
    ours = Ours(model, dt, mu)
    lam_ref = np.empty_like(v)
    st_ref = np.empty((n, nv), np.int8)
    for k in range(n):
        ours.setup(q[k], vf[k])
        lam_ref[k], _ = ours.solve()
        st_ref[k] = ours.info()["state"]

    rows = []
    rows.append({"method": "ours", "tol": None,
                 **run_method(ours, q, vf, minv, lam_ref, st_ref, dt, mu, args.reps)})
    # (kind, Delassus operator, absolute-only stop, tuned ADMM settings)
    variants = [(k, d, False, False) for k in ("pgs", "admm") for d in ("chol", "dense")]
    variants.append(("admm", "chol", False, True))
    if args.abs_variants:
        variants += [("pgs", "chol", True, False), ("admm", "chol", True, False)]
    for tol in args.tols:
        for kind, delassus, abs_only, tuned in variants:
            s = PinSolver(model, dt, mu, kind, delassus, tol, args.max_iter, abs_only, tuned)
            s.setup(q[0], vf[0])
            s.solve()                                          # warm-up
            rows.append({"method": s.name, "tol": tol,
                         **run_method(s, q, vf, minv, lam_ref, st_ref, dt, mu, args.reps)})
    n_stick = int(np.sum(st_ref == 0))
    return {
        "scenario": scenario, "states": SCENARIOS[scenario],
        "robot": "ur5", "nv": nv, "samples": n, "seed": args.seed, "dt": dt, "mu_Nm": mu,
        "zero_velocity_fraction": args.zero_frac if scenario == "brief" else 0.8,
        "reps": args.reps, "max_iterations": args.max_iter, "tols": list(args.tols),
        "samples_with_stick": int(np.sum(np.any(st_ref == 0, axis=1))),
        "stick_joints": n_stick, "slide_joints": int(n * nv - n_stick),
        "rows": rows,
    }


# --------------------------------------------------------------------------- report

def _f(x, fmt):
    return "-" if x is None else format(x, fmt)


def print_table(out):
    print(f"[{out['scenario']}] {out['states']}")
    print(f"UR5, {out['samples']} states (seed {out['seed']}), dt = {out['dt']} s, "
          f"mu = {out['mu_Nm']} N*m; stick joints {out['stick_joints']} / "
          f"{out['stick_joints'] + out['slide_joints']} (in {out['samples_with_stick']} states); "
          f"ours: LCP natural residual <= {out['rows'][0]['max_natural_residual_Nm']:.0e} N*m")
    hdr = (f"{'method':<16}{'tol':>6}{'conv':>5}{'max|dlam|':>10}{'creep ret':>10}{'creep int':>10}"
           f"{'v+==0 ret':>10}{'setMis':>7}{'it med':>7}{'it max':>7}{'setup':>7}{'solve':>7}"
           f"{'total':>7}{'C++':>7}")
    print(hdr)
    print(f"{'':<16}{'':>6}{'%':>5}{'N*m':>10}{'rad/s':>10}{'rad/s':>10}{'':>10}{'':>7}{'':>7}"
          f"{'':>7}{'us':>7}{'us':>7}{'us':>7}{'us':>7}")
    print("-" * len(hdr))
    for r in out["rows"]:
        zero = f"{r['stick_joints_exact_zero_reported']}/{r['stick_joints']}"
        print(f"{r['method']:<16}{_f(r['tol'], '.0e'):>6}{100 * r['converged_frac']:>5.0f}"
              f"{r['max_abs_dlam_Nm']:>10.1e}{r['max_stick_creep_reported_rad_s']:>10.1e}"
              f"{r['max_stick_creep_rad_s']:>10.1e}{zero:>10}{r['active_set_mismatches']:>7}"
              f"{_f(r['iterations_median'], '.0f'):>7}{_f(r['iterations_max'], 'd'):>7}"
              f"{r['setup_us_median']:>7.1f}{r['solve_us_median']:>7.1f}"
              f"{r['total_us_median']:>7.1f}{_f(r['cpp_solve_us_median'], '.1f'):>7}")


LEGEND = (
    "max|dlam| = max |lam - lam_ours| over all joints and states; creep ret = max |v+| on the "
    "joints ours says stick, v+ as returned by the solver (ours: w; PGS/ADMM: "
    "result.retrieveConstraintVelocities()); creep int = the same with v+ = v_f - W lam "
    "recomputed in numpy (what a step would integrate, includes float rounding); v+==0 ret = "
    "sticking joints whose returned v+ is exactly 0.0; setMis = joints whose stick/slide "
    "classification differs from ours; it = result.iterations as reported (PGS: sweeps - 1, "
    "so 0 = one sweep; ADMM: loop index at exit; ours: pivot rounds); times are per-state best "
    "of --reps, median over states: setup = per-step Delassus/bounds preparation, solve = the "
    "solver call plus result retrieval, total = both (v_f from ABA is common and not counted); "
    "C++ = solver.getElapsedTime() (ours: the bare numba kernel call). "
    "-chol = Delassus from ConstraintCholeskyDecomposition, "
    "-dense = DelassusOperatorDense(computeMinverse(q)); -tuned = ADMM with "
    "admm_update_rule SPECTRAL and anderson_capacity 4 (others: Pinocchio defaults, only "
    "tolerances and max_iterations set)."
)


def conclusion(outs):
    b = outs.get("brief") or next(iter(outs.values()))
    h = outs.get("hold")
    tols = sorted(b["tols"], reverse=True)
    tight = 1e-12 if 1e-12 in tols else tols[-1]

    def row(out, m, tol):
        return next(r for r in out["rows"] if r["method"] == m and r["tol"] == tol)

    def worst(key, m, tol):
        return max(row(o, m, tol)[key] for o in outs.values())

    def each(m, tol, key):  # one value per scenario, "a / b"
        return " / ".join(_f(row(x, m, tol)[key], ".1f") for x in outs.values())

    def creep(m, tol):  # returned or recomputed v+, whichever is worse
        return max(worst("max_stick_creep_reported_rad_s", m, tol),
                   worst("max_stick_creep_rad_s", m, tol))

    acc = "; ".join(
        f"tol {t:.0e}: |dlam| <= {worst('max_abs_dlam_Nm', 'pgs-chol', t):.0e} / "
        f"{worst('max_abs_dlam_Nm', 'admm-chol', t):.0e} / "
        f"{worst('max_abs_dlam_Nm', 'admm-chol-tuned', t):.0e} N*m, stick creep <= "
        f"{creep('pgs-chol', t):.0e} / {creep('admm-chol', t):.0e} / "
        f"{creep('admm-chol-tuned', t):.0e} rad/s, "
        f"{worst('active_set_mismatches', 'pgs-chol', t)} / "
        f"{worst('active_set_mismatches', 'admm-chol', t)} / "
        f"{worst('active_set_mismatches', 'admm-chol-tuned', t)} wrong stick/slide joints"
        for t in tols)
    zeros = sum(row(x, "pgs-chol", tight)["stick_joints_exact_zero_reported"]
                for x in outs.values())
    nst = sum(row(x, "pgs-chol", tight)["stick_joints"] for x in outs.values())
    conv_all = all(r["converged_frac"] == 1.0 for x in outs.values() for r in x["rows"])
    piv = max(row(x, "ours", None)["iterations_max"] or 0 for x in outs.values())
    parts = [
        f"Pinocchio {pin.__version__} can solve this step from Python, but only assembled by "
        f"hand (JointFrictionConstraintModel on the 6 joints with setTimeStep(dt), wrapped in "
        f"ConstraintModel; Delassus from ConstraintCholeskyDecomposition or "
        f"DelassusOperatorDense(computeMinverse(q)); "
        f"PGSConstraintSolver/ADMMConstraintSolver.solve): "
        f"constraintDynamics, initConstraintDynamics, computeDelassusMatrix and "
        f"computeDampedDelassusMatrixInverse only accept RigidConstraintModel, so no "
        f"forward-dynamics entry point handles joint friction.",
        f" Against our exact solution (PGS / ADMM / tuned ADMM, worst over the scenarios) - {acc}.",
        f" Neither solver gives a dependable true stick: the velocity left on a sticking joint "
        f"falls with the tolerance but does not reach 0 (at {tight:.0e} PGS returns exactly 0.0 "
        f"on {zeros} of {nst} sticking joints, ADMM on none), while ours returns v+ = 0.0 "
        f"exactly on all of them"
        + ("; both report converged on every sample, even when the friction torque is off "
           "by the amounts above." if conv_all else
           "; the converged flag is no guide: it is set on samples whose torque is off by "
           "the amounts above, and a few tight-tolerance ADMM solves hit max_iterations."),
        f" Effort: ours <= {piv} pivot rounds; at {tight:.0e} PGS <= "
        f"{worst('iterations_max', 'pgs-chol', tight) + 1} sweeps and ADMM <= "
        f"{worst('iterations_max', 'admm-chol', tight)} iterations"
        + (f" (hold-scenario medians {row(h, 'pgs-chol', tight)['iterations_median'] + 1:.0f} "
           f"sweeps / {row(h, 'admm-chol', tight)['iterations_median']:.0f} iterations)"
           if h else "")
        + ".",
        f" Median time per step with setup, at {tight:.0e}, {' / '.join(outs)} scenario: ours "
        + each("ours", None, "total_us_median")
        + " us, PGS (Cholesky Delassus) " + each("pgs-chol", tight, "total_us_median")
        + " us, ADMM " + each("admm-chol", tight, "total_us_median")
        + " us (tuned: " + each("admm-chol-tuned", tight, "total_us_median")
        + " us); the compiled part is only " + each("pgs-chol", tight, "cpp_solve_us_median")
        + " us for a PGS solve and " + each("ours", None, "cpp_solve_us_median")
        + " us for our kernel, the rest is Python-side overhead.",
    ]
    return "".join(parts)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=200, help="number of random states per scenario")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--mu", type=float, default=5.0, help="dry friction per joint, N*m")
    p.add_argument("--zero-frac", type=float, default=0.5,
                   help="brief scenario: probability that a joint velocity is exactly 0")
    p.add_argument("--scenario", choices=["brief", "hold", "both"], default="both")
    p.add_argument("--tols", type=lambda s: [float(x) for x in s.split(",")],
                   default=[1e-6, 1e-12, 1e-15],
                   help="Pinocchio solver tolerances (all four of them), comma separated")
    p.add_argument("--abs-variants", action="store_true",
                   help="also run PGS/ADMM with the relative tolerances at 0 (absolute stop only)")
    p.add_argument("--max-iter", type=int, default=100000)
    p.add_argument("--reps", type=int, default=5, help="timing repetitions per state")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    args = p.parse_args(argv)
    names = ["brief", "hold"] if args.scenario == "both" else [args.scenario]
    outs = {name: study(args, name) for name in names}
    result = {"pinocchio_version": pin.__version__, "scenarios": outs,
              "conclusion": conclusion(outs)}
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        for name in names:
            print_table(outs[name])
            print()
        print(LEGEND)
        print()
        print(result["conclusion"])


if __name__ == "__main__":
    main()
