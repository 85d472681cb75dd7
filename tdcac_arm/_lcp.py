"""The exact box-constrained LCP of the plant's friction and hard-stop impulses (compiled).

One solver, :func:`box_lcp`, used by the per-step kernels of :mod:`tdcac_arm._kernels`
(and, through :func:`tdcac_arm.plant.solve_box_lcp`, by tests and studies). Its own module
because it is a self-contained algorithm (block principal pivoting, then Murty's rule)
that knows nothing of the plant's packed arrays.
"""

from __future__ import annotations

import numpy as np

from ._jit import _compiled

__all__ = ["box_lcp", "BLOCK_PIVOT_ROUNDS"]

BLOCK_PIVOT_ROUNDS = 8  # block pivoting (fast, may cycle), then Murty's rule


@_compiled
def box_lcp(minv: np.ndarray, dt: float, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            stick_state: np.ndarray, lam: np.ndarray, w: np.ndarray, max_iter: int) -> int:
    """Solve ``w = b - W lam``, ``lo <= lam <= hi`` with complementarity, ``W = dt * minv``.

    ``minv`` holds M^-1 in its upper triangle (as pin.computeMinverse returns it).
    Per index: ``stick_state 0`` stick (w = 0, lam inside the box), ``+1`` lam = hi
    and w >= 0, ``-1`` lam = lo and w <= 0; ``lo == hi`` indices are fixed.
    ``stick_state`` is the warm start on entry and the active set on exit; ``lam``
    and ``w`` are outputs (w exactly 0 where sticking). One side of a box may be infinite
    (a hard stop) if the warm start does not put the index on it. Block principal pivoting for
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
        h, l_ = abs(hi[i]), abs(lo[i])
        if h < np.inf and l_ < np.inf:
            big_l = max(big_l, h, l_)
        else:  # a hard stop's infinite side sets no scale
            big_l = max(big_l, h if h < np.inf else 0.0, l_ if l_ < np.inf else 0.0)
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
