"""Compiled inner-loop kernels of the plant (numba when available, plain Python otherwise).

Owns the per-step arithmetic of :class:`tdcac_arm.plant.Plant` and
:class:`tdcac_arm.batch.BatchPlant` (friction bounds, fast path, friction and hard-stop LCP,
state update, continuous joints' configuration) and the layout of the packed arrays they
share with it (the ``PARAM_*`` and ``WORK_*`` rows below); batch.py loops these per-run
kernels over its runs. Written with explicit loops so numba can compile them to machine
code; there is one implementation: without numba the same functions run as ordinary,
slower Python.
"""

from __future__ import annotations

import numpy as np

from ._jit import CACHE_NUMBA_DEFAULT, _compiled, cache_location
from ._lcp import box_lcp

__all__ = ["CACHE_NUMBA_DEFAULT", "cache_location", "box_lcp", "step_begin", "step_end_fast",
           "step_end_lcp", "step_free", "joint_configuration"]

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
#   PARAM_LOWER         lower hard stop (-inf: none)                         rad
#   PARAM_UPPER         upper hard stop (+inf: none)                         rad
#
# work, (N_WORK_ROWS, n) per Plant or (N_WORK_ROWS, B, n) per BatchPlant, float64, the
# kernels' state between calls (all N*m except WORK_SUM_V):
#   WORK_LO             lower friction bound lo <= 0 at the current velocity
#   WORK_HI             upper friction bound hi >= 0 at the current velocity
#   WORK_LAM_GUESS      sliding guess lam_g: the bound opposing v (0 at rest)
#   WORK_TAU_E          tau - D v, the drive torque after implicit damping
#   WORK_TAU_TRY        tau_e - lam_g, the torque given to the next ABA call
#   WORK_STOP_KIND      step_end_lcp's scratch: each joint's STOP_* (below) in this step
#   WORK_STOP_SHIFT     step_end_lcp's scratch: its stop's velocity bound, rad/s
#   WORK_FRICTION       friction torque over the last step (dry + viscous, positive
#                       when opposing positive motion)
#   WORK_STOP           hard-stop torque over the last step (impulse / dt, same sign
#                       convention: an upper stop's is >= 0, a lower stop's <= 0)
#   WORK_SUM_FRICTION   sum of WORK_FRICTION over the steps of one hold
#   WORK_SUM_V          sum of the end-of-step velocities over one hold, rad/s
#   WORK_SUM_STOP       sum of WORK_STOP over the steps of one hold
# The stop scratch, the friction and stop rows and their sums come last, so
# ``work[WORK_STOP_KIND:]`` clears all of them and ``work[WORK_SUM_FRICTION:]`` the sums.
#
# stick_state, (n,) or (B, n), int8: the LCP's active set per joint, kept as the next
# LCP's warm start: 0 sticking (v+ = 0, lo <= lam <= hi; at a stop: resting on it),
# +1 friction at hi, -1 at lo.
(PARAM_DAMPING, PARAM_VISCOUS, PARAM_COULOMB, PARAM_COULOMB_NEG, PARAM_STATIC,
 PARAM_STRIBECK_V, PARAM_STRIBECK_EXP, PARAM_LOWER, PARAM_UPPER) = range(9)
N_PARAM_ROWS = 9
(WORK_LO, WORK_HI, WORK_LAM_GUESS, WORK_TAU_E, WORK_TAU_TRY, WORK_STOP_KIND, WORK_STOP_SHIFT,
 WORK_FRICTION, WORK_STOP, WORK_SUM_FRICTION, WORK_SUM_V, WORK_SUM_STOP) = range(12)
N_WORK_ROWS = 12

# Hard stops in the LCP (step_end_lcp): the role of each joint's stop in this step.
# AT_*: the joint starts at its stop (q on the limit), so its velocity may not point into it:
# v+ >= 0 at the lower stop, the total torque (friction + stop) in (-inf, hi]. TO_*: the
# joint would pass its stop within the step, so v+ >= (lower - q) / dt, with kinetic
# friction towards it: the total torque in (-inf, lo]. Mirrored for the upper stop.
STOP_NONE, STOP_AT_LOWER, STOP_TO_LOWER, STOP_AT_UPPER, STOP_TO_UPPER = range(5)

STOPPED = 2  # added to step_end_lcp's result when a stop was in play in the step

LCP_MAX_ROUNDS = 200    # pivot rounds the plant allows per LCP before giving up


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
    moving then, else 0. On failure (a sign change, or a joint that would pass a hard
    stop) changes nothing and returns -1.
    """
    n = v.shape[0]
    for i in range(n):
        vn = v[i] + dt * a[i]
        if work[WORK_HI, i] > work[WORK_LO, i] and not v[i] * vn > 0.0:
            return -1
        qn = q[i] + dt * vn
        if qn < joint_params[PARAM_LOWER, i] or qn > joint_params[PARAM_UPPER, i]:
            return -1
    for i in range(n):
        vn = v[i] + dt * a[i]
        v[i] = vn
        q[i] += dt * vn
        f = work[WORK_LAM_GUESS, i] + joint_params[PARAM_VISCOUS, i] * vn
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += vn
        work[WORK_STOP, i] = 0.0
        stick_state[i] = 1 if vn > 0.0 else -1
    return 1 if step_begin(tau, v, joint_params, work, varying) else 0


@_compiled
def step_end_lcp(q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float, minv: np.ndarray,
                 joint_params: np.ndarray, work: np.ndarray, stick_state: np.ndarray,
                 max_iter: int, tau: np.ndarray, varying: bool) -> int:
    """Solve the friction and hard-stop LCP from the trial acceleration ``a`` = ABA(tau_e - lam_g).

    ``a`` in rad/s^2, ``dt`` in s, ``minv`` = (M + dt D)^-1 (upper triangle, 1/(kg*m^2)).
    The free velocity is recovered without another ABA call:
    ``v_f = v + dt a + dt M^-1 lam_g``. The bound of each joint follows the
    stick-slip law within the step:

    A. box = bounds at the start velocity (kinetic while moving, F_s at rest);
       a joint on its stop gets its stop box (see STOP_AT_*), the static one if its
       velocity points into the stop (it arrived there: at rest);
    B. a moving joint whose velocity would change sign (or, on its stop, drop to 0)
       reaches rest inside the step, so it may stick: its box becomes [-F_s, F_s];
    C. a joint that left rest (at the start or in B) slides with the kinetic
       bound at 0+ (F_c for a plain static/Coulomb law, F_s on a Stribeck curve);
    D. a joint that would pass a stop within the step gets the constraint
       ``v+ >= (lower - q) / dt`` (STOP_TO_*; mirrored for upper), re-solved until none
       passes; one that then moves away from its stop without reaching it is
       released once (its friction would act the other way).

    Each stage re-solves only if some box changed. Updates q (a joint that reaches its
    stop lands exactly on it), v, friction, stop torque, sums and stick_state in place,
    then prepares the next step (step_begin); returns 1 if every joint is moving then,
    else 0, plus STOPPED if a stop was in play (its torque may be non-zero); -1 if the LCP
    did not converge (q and v untouched).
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
    # the STOP_* of each joint and its velocity bound are the work rows WORK_STOP_KIND and
    # WORK_STOP_SHIFT: STOP_NONE and 0 on entry, restored on exit (no per-step cost without
    # a stop in reach)
    stops = False
    for i in range(n):
        rest[i] = v[i] == 0.0
        at_lower = q[i] <= joint_params[PARAM_LOWER, i]
        if at_lower or q[i] >= joint_params[PARAM_UPPER, i]:
            work[WORK_STOP_KIND, i] = STOP_AT_LOWER if at_lower else STOP_AT_UPPER
            stops = True
            if v[i] <= 0.0 if at_lower else v[i] >= 0.0:  # arrived (or resting): at rest
                rest[i] = True
                fs = joint_params[PARAM_STATIC, i]
                bhi[i] = fs
                blo[i] = -fs
    if (_stop_lcp(minv, dt, vf, blo, bhi, work, stick_state, lam, vn, max_iter) if stops
            else box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn, max_iter)) < 0:
        return -1
    changed = False  # stage B
    for i in range(n):
        if not rest[i] and (v[i] * vn[i] < 0.0
                            or (vn[i] == 0.0 and work[WORK_STOP_KIND, i] != STOP_NONE)):
            rest[i] = True
            fs = joint_params[PARAM_STATIC, i]
            if bhi[i] < fs or -blo[i] < fs:
                bhi[i] = fs
                blo[i] = -fs
                changed = True
    if changed and (_stop_lcp(minv, dt, vf, blo, bhi, work, stick_state, lam, vn, max_iter)
                    if stops else box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn,
                                          max_iter)) < 0:
        return -1
    changed = False  # stage C (plain static/Coulomb joints only: no Stribeck velocity)
    for i in range(n):
        if rest[i] and stick_state[i] != 0 and joint_params[PARAM_STRIBECK_V, i] == 0.0:
            fc, fcn = joint_params[PARAM_COULOMB, i], joint_params[PARAM_COULOMB_NEG, i]
            if bhi[i] != fc or blo[i] != -fcn:
                bhi[i] = fc
                blo[i] = -fcn
                changed = True
    if changed and (_stop_lcp(minv, dt, vf, blo, bhi, work, stick_state, lam, vn, max_iter)
                    if stops else box_lcp(minv, dt, vf, blo, bhi, stick_state, lam, vn,
                                          max_iter)) < 0:
        return -1
    if not stops:  # stage D only if some joint would pass a stop
        for i in range(n):
            qn = q[i] + dt * vn[i]
            if qn < joint_params[PARAM_LOWER, i] or qn > joint_params[PARAM_UPPER, i]:
                stops = True
                break
    if not stops:  # the plain friction step
        for i in range(n):
            v[i] = vn[i]
            q[i] += dt * vn[i]
            f = lam[i] + joint_params[PARAM_VISCOUS, i] * vn[i]
            work[WORK_FRICTION, i] = f
            work[WORK_SUM_FRICTION, i] += f
            work[WORK_SUM_V, i] += vn[i]
            work[WORK_STOP, i] = 0.0
        return 1 if step_begin(tau, v, joint_params, work, varying) else 0
    if _stage_d(q, vn, dt, minv, vf, blo, bhi, joint_params, work, stick_state, lam, rest,
                max_iter) < 0:
        return -1
    for i in range(n):
        k = work[WORK_STOP_KIND, i]
        lower, upper = joint_params[PARAM_LOWER, i], joint_params[PARAM_UPPER, i]
        v[i] = vn[i]
        st = 0.0
        if k == STOP_AT_LOWER:  # resting on it: the stop carries what pushes into it
            st = min(lam[i], 0.0)
        elif k == STOP_AT_UPPER:
            st = max(lam[i], 0.0)
        elif k == STOP_TO_LOWER:  # sliding into it: kinetic friction, the stop the rest
            st = lam[i] - blo[i]
        elif k == STOP_TO_UPPER:
            st = lam[i] - bhi[i]
        if k == STOP_NONE:
            q[i] += dt * vn[i]
        elif stick_state[i] == 0 and k == STOP_TO_LOWER:
            q[i] = lower  # reached it: exactly on it
        elif stick_state[i] == 0 and k == STOP_TO_UPPER:
            q[i] = upper
        else:  # min/max: never beyond a stop by the LCP's round-off
            q[i] = min(max(q[i] + dt * vn[i], lower), upper)
        f = lam[i] - st + joint_params[PARAM_VISCOUS, i] * vn[i]
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += vn[i]
        work[WORK_STOP, i] = st
        work[WORK_SUM_STOP, i] += st
        work[WORK_STOP_KIND, i] = STOP_NONE
        work[WORK_STOP_SHIFT, i] = 0.0
    return STOPPED + (1 if step_begin(tau, v, joint_params, work, varying) else 0)


@_compiled
def _stage_d(q: np.ndarray, vn: np.ndarray, dt: float, minv: np.ndarray, vf: np.ndarray,
             blo: np.ndarray, bhi: np.ndarray, joint_params: np.ndarray, work: np.ndarray,
             stick_state: np.ndarray, lam: np.ndarray, released: np.ndarray,
             max_iter: int) -> int:
    """Stage D of step_end_lcp: give each joint that would pass a stop (q + dt vn beyond it)
    the constraint v+ >= (lower - q) / dt (STOP_TO_LOWER; mirrored for upper) and re-solve,
    until none passes; one that then moves away from its stop without reaching it is
    released once (its friction would act the other way). ``released`` is scratch (n,).
    Returns as box_lcp (-1: no convergence)."""
    n = q.shape[0]
    released[:] = False
    its = 0
    for _ in range(4 * n + 2):  # each joint: passes, is released, passes (either stop) at most
        changed = False
        for i in range(n):
            k = work[WORK_STOP_KIND, i]
            lower, upper = joint_params[PARAM_LOWER, i], joint_params[PARAM_UPPER, i]
            qn = q[i] + dt * vn[i]
            to_lower = qn < lower and k != STOP_AT_LOWER and k != STOP_TO_LOWER
            if to_lower or (qn > upper and k != STOP_AT_UPPER and k != STOP_TO_UPPER):
                # (from the other stop too: a range shorter than one step's travel)
                work[WORK_STOP_KIND, i] = STOP_TO_LOWER if to_lower else STOP_TO_UPPER
                work[WORK_STOP_SHIFT, i] = ((lower if to_lower else upper) - q[i]) / dt
                changed = True
            elif not released[i] and ((k == STOP_TO_LOWER and stick_state[i] > 0 and vn[i] > 0.0)
                                      or (k == STOP_TO_UPPER and stick_state[i] < 0
                                          and vn[i] < 0.0)):
                work[WORK_STOP_KIND, i] = STOP_NONE  # it does not reach the stop, moves away
                work[WORK_STOP_SHIFT, i] = 0.0
                released[i] = True
                changed = True
        if not changed:
            return its
        its = _stop_lcp(minv, dt, vf, blo, bhi, work, stick_state, lam, vn, max_iter)
        if its < 0:
            return -1
    return its


@_compiled
def _stop_lcp(minv: np.ndarray, dt: float, vf: np.ndarray, blo: np.ndarray, bhi: np.ndarray,
              work: np.ndarray, stick_state: np.ndarray, lam: np.ndarray, vn: np.ndarray,
              max_iter: int) -> int:
    """box_lcp on the friction boxes ``[blo, bhi]`` with the hard stops (``work`` rows
    WORK_STOP_KIND, WORK_STOP_SHIFT) folded in: a stop makes one side of the joint's box
    infinite and, for STOP_TO_*, shifts its velocity by its bound (rad/s). ``vn`` gets v+
    (rad/s), ``lam`` the total torque (friction + stop, N*m)."""
    n = vf.shape[0]
    b, lo, hi = vf.copy(), blo.copy(), bhi.copy()
    shift = work[WORK_STOP_SHIFT]
    for i in range(n):
        k = work[WORK_STOP_KIND, i]
        if k == STOP_AT_LOWER or k == STOP_TO_LOWER:
            hi[i] = bhi[i] if k == STOP_AT_LOWER else blo[i]
            lo[i] = -np.inf
            if stick_state[i] < 0:
                stick_state[i] = 0
        elif k == STOP_AT_UPPER or k == STOP_TO_UPPER:
            lo[i] = blo[i] if k == STOP_AT_UPPER else bhi[i]
            hi[i] = np.inf
            if stick_state[i] > 0:
                stick_state[i] = 0
        b[i] -= shift[i]
    its = box_lcp(minv, dt, b, lo, hi, stick_state, lam, vn, max_iter)
    for i in range(n):
        vn[i] += shift[i]
    return its


@_compiled
def step_free(q: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
              joint_params: np.ndarray, work: np.ndarray, tau: np.ndarray,
              varying: bool) -> int:
    """Semi-implicit Euler update without dry friction (in place), then step_begin.

    ``a`` is ABA's acceleration (rad/s^2), ``dt`` the step (s); returns as step_end_fast,
    -1 included: a joint that would pass a hard stop needs the LCP (step_end_lcp, whose
    friction boxes are then [0, 0])."""
    n = v.shape[0]
    for i in range(n):
        qn = q[i] + dt * (v[i] + dt * a[i])
        if qn < joint_params[PARAM_LOWER, i] or qn > joint_params[PARAM_UPPER, i]:
            return -1
    for i in range(n):
        v[i] += dt * a[i]
        q[i] += dt * v[i]
        f = joint_params[PARAM_VISCOUS, i] * v[i]
        work[WORK_FRICTION, i] = f
        work[WORK_SUM_FRICTION, i] += f
        work[WORK_SUM_V, i] += v[i]
        work[WORK_STOP, i] = 0.0
    return 1 if step_begin(tau, v, joint_params, work, varying) else 0


@_compiled
def joint_configuration(q: np.ndarray, config: np.ndarray, iq: np.ndarray,
                        continuous: np.ndarray) -> None:
    """Pinocchio configuration ``config`` (model.nq,) of joint coordinates ``q`` (n,), in
    place: coordinate i goes to ``config[iq[i]]``, as (cos, sin) at ``iq[i]``, ``iq[i] + 1``
    where ``continuous[i]`` (Robot.configuration, compiled for the plant's loop)."""
    for i in range(q.shape[0]):
        if continuous[i]:
            config[iq[i]] = np.cos(q[i])
            config[iq[i] + 1] = np.sin(q[i])
        else:
            config[iq[i]] = q[i]
