"""Compiled 4×4 linear algebra for one configuration, without allocation.

At this size LAPACK's per-call overhead dominates (0.46–0.55 µs against 0.16 µs for the
Gauss–Jordan elimination below), and the simulator solves several 4×4 systems per
integration stage. Every routine writes into arrays the caller owns: ``scratch`` is a
``(4, 8)`` array.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from t3kr_pin.jit import FASTMATH

__all__ = ["solve4", "inv4"]



@njit(cache=True, error_model="numpy", fastmath=FASTMATH, _nrt=False, no_cpython_wrapper=True)
def _eliminate(aug, m):
    """Gauss–Jordan with partial pivoting on ``aug[:, :4 + m]`` in place; the solution ends in ``aug[:, 4:4 + m]``.

    Returns False when a pivot is exactly zero or not finite (singular or non-finite matrix).
    """
    w = 4 + m
    for c in range(4):
        p = c
        big = abs(aug[c, c])
        for r in range(c + 1, 4):
            if abs(aug[r, c]) > big:
                big = abs(aug[r, c])
                p = r
        if not big > 0.0 or not np.isfinite(big):
            return False
        if p != c:
            for k in range(w):
                tmp = aug[c, k]
                aug[c, k] = aug[p, k]
                aug[p, k] = tmp
        inv = 1.0 / aug[c, c]
        for k in range(c, w):
            aug[c, k] *= inv
        for r in range(4):
            if r != c:
                f = aug[r, c]
                if f != 0.0:
                    for k in range(c, w):
                        aug[r, k] -= f * aug[c, k]
    return True


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, _nrt=False, no_cpython_wrapper=True)
def solve4(A, b, x, work):
    """``x = A⁻¹ b`` for a 4×4 ``A`` and a 4-vector ``b``; returns False if ``A`` is singular."""
    for i in range(4):
        for j in range(4):
            work[i, j] = A[i, j]
        work[i, 4] = b[i]
    ok = _eliminate(work, 1)
    for i in range(4):
        x[i] = work[i, 4]
    return ok


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, _nrt=False, no_cpython_wrapper=True)
def inv4(A, out, work):
    """``out = A⁻¹`` for a 4×4 ``A``; returns False if ``A`` is singular."""
    for i in range(4):
        for j in range(4):
            work[i, j] = A[i, j]
            work[i, 4 + j] = 1.0 if i == j else 0.0
    ok = _eliminate(work, 4)
    for i in range(4):
        for j in range(4):
            out[i, j] = work[i, 4 + j]
    return ok
