"""Compiled inner-loop kernels of the plant (numba when available, plain Python otherwise).

Owns the per-step arithmetic of :class:`tdcac_arm.plant.Plant` and
:class:`tdcac_arm.batch.BatchPlant` (friction bounds, fast path, friction LCP, state
update) and the layout of the packed arrays they share with it (the ``PARAM_*`` and
``WORK_*`` rows below). Written with explicit loops so numba can compile them to machine
code; there is one implementation: without numba the same functions run as ordinary,
slower Python.
"""

from __future__ import annotations

import numpy as np

from ._jit import CACHE_NUMBA_DEFAULT, _compiled, cache_location

__all__ = ["CACHE_NUMBA_DEFAULT", "cache_location", "box_lcp", "step_begin", "step_end_fast",
           "step_end_lcp", "step_free", "batch_begin", "batch_end", "batch_lcp"]

# Packed per-joint arrays: two 2-D arrays instead of fifteen 1-D ones, because numba's
# dispatch cost grows with the argument count. Their rows are named here; numba reads
# module-level integers as compile-time constants, so the names cost nothing. Units are
# for a revolute joint (prismatic: N for N*m, m for rad).
#
# joint_params, (N_PARAM_ROWS, n), float64, built once by Plant, read only:
#   PARAM_DAMPING       D = viscous + actuator back-EMF, stepped implicitly  N*m*s/rad
#   PARAM_VISCOUS       viscous friction coefficient (part of the friction)  N*m*s/rad
#   PARAM_COULOMB       kinetic bound F_c for v > 0                          N*m
#   PARAM_COULOMB_NEG   kinetic bound magnitude for v < 0                    N*m
#   PARAM_STATIC        static (breakaway) bound F_s at rest                 N*m
#   PARAM_STRIBECK_V    Stribeck velocity v_s; 0 means no Stribeck curve     rad/s
#   PARAM_STRIBECK_EXP  Stribeck exponent delta                              1
#
# work, (N_WORK_ROWS, n) per Plant or (N_WORK_ROWS, B, n) per BatchPlant, float64, the
# kernels' state between calls (all N*m except WORK_SUM_V):
#   WORK_LO             lower friction bound lo <= 0 at the current velocity
#   WORK_HI             upper friction bound hi >= 0 at the current velocity
#   WORK_LAM_GUESS      sliding guess lam_g: the bound opposing v (0 at rest)
#   WORK_TAU_E          tau - D v, the drive torque after implicit damping
#   WORK_TAU_TRY        tau_e - lam_g, the torque given to the next ABA call
#   WORK_FRICTION       friction torque over the last step (dry + viscous, positive
#                       when opposing positive motion)
#   WORK_SUM_FRICTION   sum of WORK_FRICTION over the steps of one hold
#   WORK_SUM_V          sum of the end-of-step velocities over one hold, rad/s
# The friction row and its two sums come last, so ``work[WORK_FRICTION:]`` clears all three
# and ``work[WORK_SUM_FRICTION:]`` the sums.
#
# stick_state, (n,) or (B, n), int8: the LCP's active set per joint, kept as the next
# LCP's warm start: 0 sticking (v+ = 0, lo <= lam <= hi), +1 friction at hi, -1 at lo.
(PARAM_DAMPING, PARAM_VISCOUS, PARAM_COULOMB, PARAM_COULOMB_NEG, PARAM_STATIC,
 PARAM_STRIBECK_V, PARAM_STRIBECK_EXP) = range(7)
N_PARAM_ROWS = 7
(WORK_LO, WORK_HI, WORK_LAM_GUESS, WORK_TAU_E, WORK_TAU_TRY, WORK_FRICTION,
 WORK_SUM_FRICTION, WORK_SUM_V) = range(8)
N_WORK_ROWS = 8

BLOCK_PIVOT_ROUNDS = 8  # box_lcp: block pivoting (fast, may cycle), then Murty's rule
LCP_MAX_ROUNDS = 200    # pivot rounds the plant allows per LCP before giving up


@_compiled
def box_lcp(minv: np.ndarray, dt: float, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            stick_state: np.ndarray, lam: np.ndarray, w: np.ndarray, max_iter: int) -> int:
    """Solve ``w = b - W lam``, ``lo <= lam <= hi`` with complementarity, ``W = dt * minv``.

    ``minv`` holds M^-1 in its upper triangle (as pin.computeMinverse returns it).
    Per index: ``stick_state 0`` stick (w = 0, lam inside the box), ``+1`` lam = hi
    and w >= 0, ``-1`` lam = lo and w <= 0; ``lo == hi`` indices are fixed.
    ``stick_state`` is the warm start on entry and the active set on exit; ``lam``
    and ``w`` are outputs (w exactly 0 where sticking). Block principal pivoting for
    BLOCK_PIVOT_ROUNDS rounds, then Murty's least-index rule (finite for SPD W).

    In the plant: minv in 1/(kg*m^2), dt in s, b = free velocity and w = v+ in rad/s,
    lo, hi and lam = friction torque in N*m. Any consistent units work.

    Returns the number of pivoting rounds, or -1 if it did not converge in ``max_iter``.
    """
    n = b.shape[0]
    W = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            x = dt * minv[i, j]
            W[i, j] = x
            W[j, i] = x
    big_l = 0.0
    big_b = 0.0
    for i in range(n):
        big_l = max(big_l, abs(hi[i]), abs(lo[i]))
        big_b = max(big_b, abs(b[i]))
        if hi[i] <= lo[i]:
            stick_state[i] = 1
    tol_l = 1e-12 * (1.0 + big_l)
    tol_w = 1e-13 * (1.0 + big_b)
    idx = np.empty(n, np.int64)
    A = np.empty((n, n))
    r = np.empty(n)
    for it in range(max_iter):
        nf = 0
        for i in range(n):
            if stick_state[i] > 0:
                lam[i] = hi[i]
            elif stick_state[i] < 0:
                lam[i] = lo[i]
            else:
                lam[i] = 0.0
                idx[nf] = i
                nf += 1
        if nf > 0:
            # r = b_F - W_{F,rest} lam_rest  (lam_F is 0 here)
            for a in range(nf):
                i = idx[a]
                s = b[i]
                for j in range(n):
                    s -= W[i, j] * lam[j]
                r[a] = s
                for c in range(nf):
                    A[a, c] = W[i, idx[c]]
            # Cholesky A = L L^T in place (lower), then two triangular solves
            for a in range(nf):
                s = A[a, a]
                for k in range(a):
                    s -= A[a, k] * A[a, k]
                d = np.sqrt(s)
                A[a, a] = d
                for c in range(a + 1, nf):
                    s2 = A[c, a]
                    for k in range(a):
                        s2 -= A[c, k] * A[a, k]
                    A[c, a] = s2 / d
            for a in range(nf):
                s = r[a]
                for k in range(a):
                    s -= A[a, k] * r[k]
                r[a] = s / A[a, a]
            for a in range(nf - 1, -1, -1):
                s = r[a]
                for k in range(a + 1, nf):
                    s -= A[k, a] * r[k]
                r[a] = s / A[a, a]
            for a in range(nf):
                lam[idx[a]] = r[a]
        nviol = 0
        first = -1
        for i in range(n):
            s = b[i]
            for j in range(n):
                s -= W[i, j] * lam[j]
            w[i] = s
        for i in range(n):
            fixed = hi[i] <= lo[i]
            v = 0
            if stick_state[i] == 0:
                if lam[i] > hi[i] + tol_l:
                    v = 1
                elif lam[i] < lo[i] - tol_l:
                    v = -1
            elif not fixed and ((stick_state[i] > 0 and w[i] < -tol_w)
                                or (stick_state[i] < 0 and w[i] > tol_w)):
                v = 2
            if v != 0:
                nviol += 1
                if first < 0:
                    first = i
                if it < BLOCK_PIVOT_ROUNDS:
                    stick_state[i] = 0 if v == 2 else v
        if nviol == 0:
            for i in range(n):
                if stick_state[i] == 0:
                    w[i] = 0.0
                    lam[i] = min(max(lam[i], lo[i]), hi[i])
            return it + 1
        if it >= BLOCK_PIVOT_ROUNDS:
            i = first
            if stick_state[i] == 0:
                stick_state[i] = 1 if lam[i] > hi[i] else -1
            else:
                stick_state[i] = 0
    return -1


@_compiled
def step_begin(tau: np.ndarray, v: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
               varying: bool) -> bool:
    """First half of a plant step, for drive torque ``tau`` (N*m) at velocity ``v`` (rad/s).

    Computes ``tau_e = tau - damping * v`` (implicit damping), the friction box
    ``[lo, hi]`` at velocity ``v`` when ``varying`` (see Friction.bounds), the sliding
    guess ``lam_g`` (the bound opposing v; 0 for joints at rest) and
    ``tau_try = tau_e - lam_g``, all into their ``work`` rows. Returns True if every
    joint with friction is moving, i.e. the guess may be the solution.
    """
    all_moving = True
    for i in range(v.shape[0]):
        vi = v[i]
        work[WORK_TAU_E, i] = tau[i] - joint_params[PARAM_DAMPING, i] * vi
        if varying:
            vs = joint_params[PARAM_STRIBECK_V, i]
            if vs > 0.0:
                e = np.exp(-abs(vi / vs) ** joint_params[PARAM_STRIBECK_EXP, i])
            else:
                e = 1.0 if vi == 0.0 else 0.0
            fc, fcn = joint_params[PARAM_COULOMB, i], joint_params[PARAM_COULOMB_NEG, i]
            fs = joint_params[PARAM_STATIC, i]
            work[WORK_HI, i] = fc + (fs - fc) * e
            work[WORK_LO, i] = -(fcn + (fs - fcn) * e)
        if vi > 0.0:
            work[WORK_LAM_GUESS, i] = work[WORK_HI, i]
        elif vi < 0.0:
            work[WORK_LAM_GUESS, i] = work[WORK_LO, i]
        else:
            work[WORK_LAM_GUESS, i] = 0.0
            if work[WORK_HI, i] > work[WORK_LO, i]:
                all_moving = False
        work[WORK_TAU_TRY, i] = work[WORK_TAU_E, i] - work[WORK_LAM_GUESS, i]
    return all_moving


@_compiled
def step_end_fast(q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
                  joint_params: np.ndarray, work: np.ndarray, stick_state: np.ndarray,
                  tau: np.ndarray, varying: bool) -> int:
    """Accept the sliding guess if every joint with friction keeps its sign.

    ``a`` is ABA's acceleration under ``work[WORK_TAU_TRY]`` (rad/s^2), ``dt`` the step (s).
    On success updates q, v in place (``v += dt a``, ``q += dt v``), the friction
    torque ``lam_g + viscous * v``, the period sums and the active set, then prepares
    the next step under the same ``tau`` (step_begin); returns 1 if every joint is
    moving then, else 0. On failure changes nothing and returns -1.
    """
    n = v.shape[0]
    for i in range(n):
        if work[WORK_HI, i] > work[WORK_LO, i] and not v[i] * (v[i] + dt * a[i]) > 0.0:
            return -1
    for i in range(n):
        vn = v[i] + dt * a[i]
        v[i] = vn
        q[i] += dt * vn
        f = work[WORK_LAM_GUESS, i] + joint_params[PARAM_VISCOUS, i] * vn
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += vn
        stick_state[i] = 1 if vn > 0.0 else -1
    return 1 if step_begin(tau, v, joint_params, work, varying) else 0


@_compiled
def step_end_lcp(q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float, minv: np.ndarray,
                 joint_params: np.ndarray, work: np.ndarray, stick_state: np.ndarray,
                 max_iter: int, tau: np.ndarray, varying: bool) -> int:
    """Solve the friction LCP from the trial acceleration ``a`` = ABA(tau_e - lam_g).

    ``a`` in rad/s^2, ``dt`` in s, ``minv`` = (M + dt D)^-1 (upper triangle, 1/(kg*m^2)).
    The free velocity is recovered without another ABA call:
    ``v_f = v + dt a + dt M^-1 lam_g``. The bound of each joint follows the
    stick-slip law within the step:

    A. box = bounds at the start velocity (kinetic while moving, F_s at rest);
    B. a moving joint whose velocity would change sign reaches rest inside the
       step, so it may stick: its box becomes the static one [-F_s, F_s];
    C. a joint that left rest (at the start or in B) slides with the kinetic
       bound at 0+ (F_c for a plain static/Coulomb law, F_s on a Stribeck curve).

    Each stage re-solves only if some box changed. Updates q, v, friction, sums and
    stick_state in place, then prepares the next step (step_begin); returns 1 if every
    joint is moving then, else 0; -1 if the LCP did not converge (q and v untouched).
    """
    n = v.shape[0]
    vf = np.empty(n)
    for i in range(n):
        s = v[i] + dt * a[i]
        for j in range(n):
            m = minv[i, j] if j >= i else minv[j, i]
            s += dt * m * work[WORK_LAM_GUESS, j]
        vf[i] = s
    lam = np.empty(n)
    vn = np.empty(n)
    blo = work[WORK_LO].copy()
    bhi = work[WORK_HI].copy()
    rest = np.empty(n, np.bool_)
    if box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn, max_iter) < 0:
        return -1
    changed = False  # stage B
    for i in range(n):
        rest[i] = v[i] == 0.0
        if not rest[i] and v[i] * vn[i] < 0.0:
            rest[i] = True
            fs = joint_params[PARAM_STATIC, i]
            if bhi[i] < fs or -blo[i] < fs:
                bhi[i] = fs
                blo[i] = -fs
                changed = True
    if changed and box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn, max_iter) < 0:
        return -1
    changed = False  # stage C (plain static/Coulomb joints only: no Stribeck velocity)
    for i in range(n):
        if rest[i] and stick_state[i] != 0 and joint_params[PARAM_STRIBECK_V, i] == 0.0:
            fc, fcn = joint_params[PARAM_COULOMB, i], joint_params[PARAM_COULOMB_NEG, i]
            if bhi[i] != fc or blo[i] != -fcn:
                bhi[i] = fc
                blo[i] = -fcn
                changed = True
    if changed and box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn, max_iter) < 0:
        return -1
    for i in range(n):
        v[i] = vn[i]
        q[i] += dt * vn[i]
        f = lam[i] + joint_params[PARAM_VISCOUS, i] * vn[i]
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += vn[i]
    return 1 if step_begin(tau, v, joint_params, work, varying) else 0


@_compiled
def step_free(q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
              joint_params: np.ndarray, work: np.ndarray, tau: np.ndarray,
              varying: bool) -> int:
    """Semi-implicit Euler update without dry friction (in place), then step_begin.

    ``a`` is ABA's acceleration (rad/s^2), ``dt`` the step (s); returns as step_end_fast."""
    for i in range(v.shape[0]):
        v[i] += dt * a[i]
        q[i] += dt * v[i]
        f = joint_params[PARAM_VISCOUS, i] * v[i]
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += v[i]
    return 1 if step_begin(tau, v, joint_params, work, varying) else 0


# Batched plant: B runs side by side. Capitals are (B, n) stacks, one row per run (Q, V, A,
# TAU; MINV is (k, n, n)); stick_state is (B, n) and work (N_WORK_ROWS, B, n), so that
# work[WORK_TAU_TRY] (the trial torques) is one (B, n) block for pin.abaInParallel. Each run
# goes through the same per-run kernels above, on views.
@_compiled
def batch_begin(TAU: np.ndarray, V: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
                varying: bool, moving: np.ndarray) -> None:
    """step_begin for every run (row b); ``moving[b]`` gets its result (1 or 0)."""
    for b in range(V.shape[0]):
        moving[b] = 1 if step_begin(TAU[b], V[b], joint_params, work[:, b, :], varying) else 0


@_compiled
def batch_end(Q: np.ndarray, V: np.ndarray, A: np.ndarray, dt: float, joint_params: np.ndarray,
              work: np.ndarray, stick_state: np.ndarray, TAU: np.ndarray, varying: bool,
              dry: bool, moving: np.ndarray, need_lcp: np.ndarray) -> int:
    """step_free / step_end_fast for every run; marks the runs that need the LCP and
    returns how many do (the caller solves those with step_end_lcp)."""
    count = 0
    for b in range(Q.shape[0]):
        need_lcp[b] = False
        if not dry:
            moving[b] = step_free(Q[b], V[b], A[b], dt, joint_params, work[:, b, :], TAU[b],
                                  varying)
            continue
        r = -1
        if moving[b] == 1:
            r = step_end_fast(Q[b], V[b], A[b], dt, joint_params, work[:, b, :], stick_state[b],
                              TAU[b], varying)
        if r >= 0:
            moving[b] = r
        else:
            need_lcp[b] = True
            count += 1
    return count


@_compiled
def batch_lcp(Q: np.ndarray, V: np.ndarray, A: np.ndarray, dt: float, MINV: np.ndarray,
              idx: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
              stick_state: np.ndarray, TAU: np.ndarray, varying: bool, moving: np.ndarray) -> int:
    """step_end_lcp for the runs ``idx`` (MINV[k] is run idx[k]'s M^-1); returns the first
    run whose LCP failed, or -1."""
    for k in range(idx.shape[0]):
        b = idx[k]
        r = step_end_lcp(Q[b], V[b], A[b], dt, MINV[k], joint_params, work[:, b, :],
                         stick_state[b], LCP_MAX_ROUNDS, TAU[b], varying)
        if r < 0:
            return b
        moving[b] = r
    return -1
