"""The release search compiled: the objective of :mod:`.release` on :func:`.segment_time.segment_time`,
minimised by the same Nelder–Mead from the same starts.

The constraints are :func:`release_state`, which the search on ruckig calls too; the Nelder–Mead
and the search loop are one source each, compiled here with the closed-form objective and run in
Python on ruckig's (:func:`python_search`), in the same arithmetic. So the two searches walk the
same simplices wherever their segment durations agree (to 1e-9 s, mostly to rounding, except in
ruckig's position-tolerance band, see :mod:`.segment_time`).
A search that meets a segment the compiled oracle cannot certify stops and says so; the
caller then runs the ruckig search instead.
"""

from __future__ import annotations

import math
import types
from pathlib import Path

import numpy as np
from numba import njit

from t3kr_pin.jit import CompileMarker, sources_digest
from t3kr_pin.trajectories.segment_time import OK, segment_time

__all__ = ["COMPILE_ESTIMATE_S", "compiled_cached", "mark_compiled", "problem_vector", "python_search", "release_state", "search"]

_KW = dict(cache=True, error_model="numpy")

# layout of the problem vector
_P, _N, _F, _RLO, _RHI, _PLO, _PHI = 0, 3, 6, 9, 12, 15, 18
_V, _A, _J, _G, _W = 21, 22, 23, 24, 25


def problem_vector(P, N, F, limits, rlo, rhi, plo, phi, gravity, speed_weight) -> np.ndarray:
    """The search's inputs packed into one float array (positions [m], limits, gravity [m/s²], weight [s per m/s])."""
    return np.concatenate([P, N, F, rlo, rhi, plo, phi,
                           [limits.velocity, limits.acceleration, limits.jerk, gravity, speed_weight]]).astype(float)


@njit(**_KW)
def release_state(y, pr, point, velocity):
    """The constraints of the release ``y = (x, y, z, T)`` [m, s]: 0.0 when it is admissible, else its
    penalty (``1e3 + …`` for a flight time under 1 ms, ``100 + 10 × violation`` otherwise).

    Writes the release point [m] and the ballistic release velocity [m/s] (base frame) into
    ``point`` and ``velocity`` (3,). The one definition of the constraints, for the compiled
    search and for the search on ruckig.
    """
    x, yy, z, T = y[0], y[1], y[2], y[3]
    if not T > 1e-3:
        return 1e3 + (1e-3 - T)
    vmax = pr[_V] * 0.999
    gz = 0.5 * -pr[_G]
    T2 = T**2
    vx, vy = ((pr[_F] - x) - 0.0 * T2) / T, ((pr[_F + 1] - yy) - 0.0 * T2) / T
    vz = ((pr[_F + 2] - z) - gz * T2) / T
    point[0], point[1], point[2] = x, yy, z
    velocity[0], velocity[1], velocity[2] = vx, vy, vz
    pen = 0.0
    for k in range(3):
        dd = pr[_RLO + k] - point[k]
        if dd > 0.0:
            pen += dd
    for k in range(3):
        dd = point[k] - pr[_RHI + k]
        if dd > 0.0:
            pen += dd
    over = 0.0
    for k in range(3):
        dd = abs(velocity[k]) - vmax
        if dd > 0.0:
            over += dd
    pen += over
    dd = 1e-3 - (vx * (x - pr[_P]) + vy * (yy - pr[_P + 1]) + vz * (z - pr[_P + 2]))
    if dd > 0.0:
        pen += dd
    if pen > 0:
        return 100.0 + 10.0 * pen
    return 0.0


@njit(**_KW)
def _evaluate(y, pr, a, b, c, d):
    """``(value, feasible, status)`` of ``y = (x, y, z, T)``: the objective of ``release._ruckig_objective``.
    ``a``–``d`` are (3,) scratch arrays (the two segments' boundary states)."""
    pen = release_state(y, pr, a, b)
    if pen != 0.0:
        return pen, False, OK
    for k in range(3):
        c[k], d[k] = pr[_P + k], 0.0
    V, A, J = pr[_V], pr[_A], pr[_J]
    plo, phi = pr[_PLO:_PLO + 3], pr[_PHI:_PHI + 3]
    ta, ext, st = segment_time(c, d, a, b, V, A, J, plo, phi)
    if st != OK:
        return 0.0, False, st
    for k in range(3):
        c[k] = pr[_N + k]
    tb, ext2, st = segment_time(a, b, c, d, V, A, J, plo, phi)
    if st != OK:
        return 0.0, False, st
    ext = ext + ext2
    if ext > 0:
        return 50.0 + 10.0 * ext, False, OK
    return ta + tb + pr[_W] * math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]), True, OK


@njit(**_KW)
def _sort(sim, fsim, n):
    """Order the simplex by value, ties kept in place (numpy's argsort on n + 1 ≤ 16 points does the same)."""
    for i in range(1, n + 1):
        j = i
        while j > 0 and fsim[j] < fsim[j - 1]:
            fsim[j], fsim[j - 1] = fsim[j - 1], fsim[j]
            for k in range(n):
                sim[j, k], sim[j - 1, k] = sim[j - 1, k], sim[j, k]
            j -= 1


EVALUATE = SORT = NELDER_MEAD = None  # frozen per copy: the objective, the simplex sort, the Nelder-Mead


def _nelder_mead_source(sim, pr, xatol, fatol, maxiter, scratch):
    """Nelder–Mead on ``sim`` (n + 1, n) in place, minimising ``EVALUATE(y, pr, a, b, c, d) -> (value,
    feasible, status)``: the status of the first evaluation that was not OK, else OK; the best point
    ends in ``sim[0]``.

    scipy's ``minimize(method="Nelder-Mead")`` with an initial simplex (ρ = 1, χ = 2, ψ = σ = 1/2,
    the same reflection, expansion, contraction and shrink formulas in the same order, the same
    stopping test), ties kept in their order (``SORT``: scipy's ``np.argsort`` leaves the order of
    ties to SIMD kernels chosen by the CPU, so the search would depend on the machine). One source:
    compiled with the closed-form objective (:func:`search`), run in Python with ruckig's
    (:func:`python_search`).
    """
    n = sim.shape[1]
    a, b, c, d = scratch[0], scratch[1], scratch[2], scratch[3]
    fsim = np.empty(n + 1)
    xbar, xr, xe, xc = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(n + 1):
        f, _, st = EVALUATE(sim[i], pr, a, b, c, d)
        if st != OK:
            return st
        fsim[i] = f
    SORT(sim, fsim, n)
    iterations = 1
    while iterations < maxiter:
        done = True
        for i in range(1, n + 1):
            for k in range(n):
                if not abs(sim[i, k] - sim[0, k]) <= xatol:
                    done = False
        if done:
            for i in range(1, n + 1):
                if not abs(fsim[0] - fsim[i]) <= fatol:
                    done = False
        if done:
            break
        for k in range(n):
            xbar[k] = 0.0
        for i in range(n):
            for k in range(n):
                xbar[k] = xbar[k] + sim[i, k]
        for k in range(n):
            xbar[k] = xbar[k] / n
            xr[k] = 2.0 * xbar[k] - sim[n, k]
        fxr, _, st = EVALUATE(xr, pr, a, b, c, d)
        if st != OK:
            return st
        shrink = False
        if fxr < fsim[0]:
            for k in range(n):
                xe[k] = 3.0 * xbar[k] - 2.0 * sim[n, k]
            fxe, _, st = EVALUATE(xe, pr, a, b, c, d)
            if st != OK:
                return st
            if fxe < fxr:
                sim[n, :] = xe
                fsim[n] = fxe
            else:
                sim[n, :] = xr
                fsim[n] = fxr
        elif fxr < fsim[n - 1]:
            sim[n, :] = xr
            fsim[n] = fxr
        elif fxr < fsim[n]:  # outside contraction
            for k in range(n):
                xc[k] = 1.5 * xbar[k] - 0.5 * sim[n, k]
            fxc, _, st = EVALUATE(xc, pr, a, b, c, d)
            if st != OK:
                return st
            if fxc <= fxr:
                sim[n, :] = xc
                fsim[n] = fxc
            else:
                shrink = True
        else:  # inside contraction
            for k in range(n):
                xc[k] = 0.5 * xbar[k] + 0.5 * sim[n, k]
            fxcc, _, st = EVALUATE(xc, pr, a, b, c, d)
            if st != OK:
                return st
            if fxcc < fsim[n]:
                sim[n, :] = xc
                fsim[n] = fxcc
            else:
                shrink = True
        if shrink:
            for j in range(1, n + 1):
                for k in range(n):
                    sim[j, k] = sim[0, k] + 0.5 * (sim[j, k] - sim[0, k])
                f, _, st = EVALUATE(sim[j], pr, a, b, c, d)
                if st != OK:
                    return st
                fsim[j] = f
        iterations += 1
        SORT(sim, fsim, n)
    return OK


def _search_source(pr, starts, scales, restarts):
    """Nelder–Mead from each row of ``starts`` (simplex edge ``scales[0]``), then from the best point found
    with each of ``restarts`` (edges [m, s]), as ``release.plan_release`` does.

    Returns ``(status, found, value, point (4,), release velocity (3,))``: ``found`` is False when no
    start reached a feasible point; ``status`` is not OK when the oracle could not certify a segment
    (the result is then meaningless).
    """
    n = 4
    scratch = np.empty((4, 3))
    best_val, found = np.inf, False
    best = np.zeros(n)
    sim = np.empty((n + 1, n))
    vel = np.zeros(3)
    for r in range(starts.shape[0] + restarts.shape[0]):
        if r < starts.shape[0]:
            x0, scale = starts[r], scales[0]
        else:
            if not found:
                break
            x0, scale = best.copy(), restarts[r - starts.shape[0]]
        for i in range(n + 1):
            for k in range(n):
                sim[i, k] = x0[k] + (scale if i == k + 1 else 0.0)
        st = NELDER_MEAD(sim, pr, 1e-6, 1e-7, 1500, scratch)
        if st != OK:
            return st, False, np.inf, best, vel
        val, feasible, st = EVALUATE(sim[0], pr, scratch[0], scratch[1], scratch[2], scratch[3])
        if st != OK:
            return st, False, np.inf, best, vel
        if feasible and val < best_val:
            best_val, found = val, True
            best[:] = sim[0]
            vel[:] = scratch[1]
    return OK, found, best_val, best, vel


def _copy(source, name: str, **frozen):
    """``source`` with the globals ``frozen`` fixed (the compiled and the Python copies of one source)."""
    glb = dict(source.__globals__)
    glb.update(frozen)
    fn = types.FunctionType(source.__code__, glb, name, source.__defaults__)
    fn.__qualname__, fn.__doc__ = name, source.__doc__
    return fn


_nelder_mead = njit(**_KW)(_copy(_nelder_mead_source, "_nelder_mead", EVALUATE=_evaluate, SORT=_sort))
#: The compiled search (the closed-form objective of :func:`_evaluate`).
search = njit(**_KW)(_copy(_search_source, "search", EVALUATE=_evaluate, NELDER_MEAD=_nelder_mead))


def python_search(evaluate):
    """:func:`search`'s source run in Python on the objective ``evaluate(y, pr, a, b, c, d) -> (value, feasible,
    status)`` (e.g. on ruckig's segments), with the same Nelder–Mead source."""
    nm = _copy(_nelder_mead_source, "nelder_mead_python", EVALUATE=evaluate, SORT=_sort.py_func)
    return _copy(_search_source, "search_python", EVALUATE=evaluate, NELDER_MEAD=nm)


# ---- first-run compilation ---------------------------------------------------------------------
#: Measured wall time [s] of compiling what a first plan compiles (numba, empty cache, the 2-core
#: machine the README quotes): the release search and its oracle (10.3 s) and the joint reference
#: pass, ``kinematics_kernels.joint_path`` (1.2 s). The set-up's ``t3kr precompile`` does it once.
COMPILE_ESTIMATE_S = 11


_HERE = Path(__file__).resolve().parent
#: Whether this source's search is in numba's cache (:class:`~t3kr_pin.jit.CompileMarker`).
COMPILED = CompileMarker(
    "planner", sources_digest([_HERE / "segment_time.py", _HERE / "release_search.py"]), lambda: search.stats.cache_path,
    COMPILE_ESTIMATE_S,
)


def compiled_cached() -> bool:
    """Whether the release search of this source and numba version is in numba's on-disk cache."""
    return COMPILED.cached()


def mark_compiled() -> None:
    """Record that the search is cached (called after a search ran; once per process); silent if the
    cache is read-only."""
    COMPILED.mark()
