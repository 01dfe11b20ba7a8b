"""Exact minimum-time jerk-limited segments with zero boundary accelerations, compiled.

The release search (:mod:`.release`) asks ~5000 times per cycle for the duration of two
time-synchronised 3-axis segments and for how far they leave the path box. This module
answers without ruckig, in closed form plus safeguarded Newton iterations, for the case the
search needs: zero acceleration at both ends and, on every axis, boundary velocities that do
not share a strict sign (``v0·vf ≤ 0``: the throw starts at rest, the brake ends at rest).

**One axis** (limits ``V``, ``A``, ``J``; distance ``d`` from velocity ``v0`` to ``vf``).
A velocity change ``Δ`` from rest acceleration to rest acceleration takes at least
``τ(Δ) = Δ/A + A/J`` (``Δ ≥ A²/J``) or ``2√(Δ/J)``, and covers the mean of its end velocities
times its duration. By Pontryagin's principle the time-optimal profile has no singular arc
except a cruise at ``±V``, so it is two such changes through a peak velocity ``x``, with a
cruise at ``±V`` only: over ``x ∈ [max(v0, vf), V]`` the distance
``D(x) = ½(v0 + x)τ(x − v0) + ½(x + vf)τ(x − vf)`` increases (``v0·vf ≤ 0``), so the minimum
time is unique and every longer duration is feasible (no blocked interval).

**Synchronisation.** The segment lasts ``t`` = the largest axis minimum. Another axis then
follows the unique *cruise* profile of duration ``t``: a minimum-time change to ``vc``, a cruise
at ``vc``, a minimum-time change to ``vf``. Its distance ``G(vc) = vc·t − ½h(vc − v0) − ½h(vc − vf)``,
``h(u) = u·τ(|u|)``, increases strictly wherever the cruise time is ``≥ 0``, so ``vc`` is unique
where that set is an interval. ruckig's second step tries exactly these profiles first
(its ``*_VEL`` families), so its trajectory is this one. When the set has a hole (``t`` below
``2τ(|vf − v0|/2)``) and ``d`` falls in it, ruckig uses a profile without a cruise; this module
then bounds the excursion instead: a velocity of the wrong sign ``w`` costs at least
``τ(w) + τ(|vf − v0| + w)``, so the position stays within ``w_max·t`` of the segment's ends.
If that bound is not inside the path box the call reports it (``status`` 1) and the caller
asks ruckig.

Position extrema are exact here (the velocity's zeros inside each change). ruckig 0.19's
``Trajectory.position_extrema`` under-reports some of them (pantor/ruckig#215): the brake after
a throw overshoots by up to 0.14 m more than it says.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["axis_minimum_time", "cruise_profile", "segment_time"]

_KW = dict(cache=True, error_model="numpy")

#: Status codes of :func:`segment_time`.
OK, UNCERTIFIED, UNSUPPORTED = 0, 1, 2


@njit(**_KW)
def _tau(dv, A, J, dA):
    """Minimum time [s] of a velocity change ``dv ≥ 0`` [m/s] between zero accelerations (``dA = A²/J``)."""
    if dv >= dA:
        return dv / A + A / J
    return 2.0 * math.sqrt(dv / J)


@njit(**_KW)
def _tau_s(c, s, A, J, dA):
    """``(τ(c + s²), dτ/ds)`` for ``c ≥ 0``: the change parametrised by ``s`` stays smooth at ``c + s² = 0``."""
    D = c + s * s
    if D >= dA:
        return D / A + A / J, 2.0 * s / A
    if D > 0.0:
        return 2.0 * math.sqrt(D / J), 2.0 * s / math.sqrt(D * J)
    return 0.0, 2.0 / math.sqrt(J)


@njit(**_KW)
def _up(s, v0, vf, vm, A, J, dA, which):
    """On the branch through the peak ``x = vm + s²`` (``vm = max(v0, vf)``): ``which`` 0 → ``(D, dD/ds)``
    [m], 1 → ``(T, dT/ds)`` [s], the distance and duration of the two minimum-time changes."""
    x = vm + s * s
    t1, d1 = _tau_s(vm - v0, s, A, J, dA)
    t2, d2 = _tau_s(vm - vf, s, A, J, dA)
    if which == 1:
        return t1 + t2, d1 + d2
    return (0.5 * (v0 + x) * t1 + 0.5 * (x + vf) * t2,
            s * t1 + 0.5 * (v0 + x) * d1 + s * t2 + 0.5 * (x + vf) * d2)


@njit(**_KW)
def _hole(s, lo, width, A, J, dA):
    """``(τ(s²) + τ(width − s²), derivative)``: the duration through ``vc = lo + s²`` between the two velocities."""
    t1, d1 = _tau_s(0.0, s, A, J, dA)
    u = width - s * s
    if u < 0.0:
        u = 0.0
    if u >= dA:
        return t1 + u / A + A / J, d1 - 2.0 * s / A
    if u > 0.0:
        return t1 + 2.0 * math.sqrt(u / J), d1 - 2.0 * s / math.sqrt(u * J)
    return t1, d1  # the derivative is -inf there: the solver bisects


@njit(**_KW)
def _g(c, t, v0, vf, A, J, dA):
    """``(G(vc), G'(vc))`` [m, m/(m/s)]: the distance of the cruise profile of duration ``t`` through ``vc``."""
    val = c * t
    der = t
    for w in (v0, vf):
        u = c - w
        a = abs(u)
        if a >= dA:
            val -= 0.5 * u * (a / A + A / J)
            der -= 0.5 * (2.0 * a / A + A / J)
        else:
            r = math.sqrt(a / J)
            val -= u * r
            der -= 1.5 * r
    return val, der


@njit(**_KW)
def _solve(kind, target, lo, hi, y, p0, p1, p2, A, J, dA):
    """The root in ``[lo, hi]`` of an increasing function ``f(y) = target`` (``f(lo) ≤ target ≤ f(hi)``),
    from the guess ``y``, by Newton steps kept inside a shrinking bracket (bisection when a step
    leaves it); it stops when a step changes ``y`` by less than 4 ulp.

    ``kind`` 0/1: ``_up`` D / T with ``(v0, vf, vm) = (p0, p1, p2)``; 2: ``_hole`` with ``(lo0, width) = (p0, p1)``;
    3: ``_g`` with ``(t, v0, vf) = (p0, p1, p2)``.
    """
    if not (lo < y < hi):
        y = 0.5 * (lo + hi)
    for _ in range(200):
        if kind <= 1:
            f, df = _up(y, p0, p1, p2, A, J, dA, kind)
        elif kind == 2:
            f, df = _hole(y, p0, p1, A, J, dA)
        else:
            f, df = _g(y, p0, p1, p2, A, J, dA)
        r = f - target
        if r == 0.0:
            return y
        if r < 0.0:
            lo = y
        else:
            hi = y
        tiny = 8.9e-16 * max(abs(y), 1e-300)
        if hi - lo <= tiny:
            return y
        yn = y - r / df if df > 0.0 and math.isfinite(df) else 0.5 * (lo + hi)
        if not (lo < yn < hi):
            yn = 0.5 * (lo + hi)
        elif abs(yn - y) <= tiny:
            return yn
        y = yn
    return y


@njit(**_KW)
def axis_minimum_time(d, v0, vf, V, A, J):
    """Time-optimal profile of one axis: ``(duration [s], peak velocity [m/s], cruise time at it [s])``.

    From velocity ``v0`` to ``vf`` [m/s] over the distance ``d`` [m], zero accelerations at both
    ends, limits ``V`` [m/s], ``A`` [m/s²], ``J`` [m/s³]. Requires ``v0·vf ≤ 0`` and ``|v0|, |vf| ≤ V``.
    The profile is the change to the peak, the cruise (non-zero only at ``±V``), the change to ``vf``.
    """
    dA = A * A / J
    t0 = _tau(abs(vf - v0), A, J, dA)
    sg = 1.0
    if d < 0.5 * (v0 + vf) * t0:
        sg, v0, vf, d = -1.0, -v0, -vf, -d
    vm = max(v0, vf)
    smax = math.sqrt(max(V - vm, 0.0))
    DV = _up(smax, v0, vf, vm, A, J, dA, 0)[0]
    if d >= DV:
        cruise = (d - DV) / V
        return _up(smax, v0, vf, vm, A, J, dA, 1)[0] + cruise, sg * V, cruise
    D0 = _up(0.0, v0, vf, vm, A, J, dA, 0)[0]
    if D0 >= d:
        s = 0.0
    else:  # from the secant guess
        s = _solve(0, d, 0.0, smax, smax * (d - D0) / (DV - D0), v0, vf, vm, A, J, dA)
    return _up(s, v0, vf, vm, A, J, dA, 1)[0], sg * (vm + s * s), 0.0


@njit(**_KW)
def _edge(t, v0, vf, V, A, J, dA):
    """The largest ``vc ≥ max(v0, vf)`` (at most ``V``) whose two changes fit in ``t`` [s]."""
    vm = max(v0, vf)
    smax = math.sqrt(max(V - vm, 0.0))
    TV = _up(smax, v0, vf, vm, A, J, dA, 1)[0]
    if TV <= t:
        return V
    T0 = _up(0.0, v0, vf, vm, A, J, dA, 1)[0]
    if T0 >= t:
        return vm
    s = _solve(1, t, 0.0, smax, smax * (t - T0) / (TV - T0), v0, vf, vm, A, J, dA)
    return vm + s * s


@njit(**_KW)
def cruise_profile(t, d, v0, vf, V, A, J):
    """The cruise profile of duration ``t`` [s] over ``d`` [m]: ``(vc [m/s], cruise time [s], found)``.

    A minimum-time change from ``v0`` to ``vc``, a cruise at ``vc``, a minimum-time change to
    ``vf`` (zero accelerations at the ends and at the cruise). ``found`` is False when no such
    profile exists (``d`` falls in the hole the module docstring describes). Requires ``v0·vf ≤ 0``
    and ``t`` at least the axis' minimum time.
    """
    dA = A * A / J
    vm, vn = max(v0, vf), min(v0, vf)
    R = _edge(t, v0, vf, V, A, J, dA)
    L = -_edge(t, -v0, -vf, V, A, J, dA)
    width = vm - vn
    lo1, hi1, lo2, hi2 = L, R, 1.0, 0.0  # second piece empty unless there is a hole
    sh = math.sqrt(0.5 * width)
    if _hole(sh, vn, width, A, J, dA)[0] > t:  # 2τ(width/2) > t: the changes do not fit around the middle
        sa = _solve(2, t, 0.0, sh, 0.5 * sh, vn, width, 0.0, A, J, dA)
        hi1, lo2, hi2 = vn + sa * sa, vm - sa * sa, R  # by symmetry of τ(c − vn) + τ(vm − c)
    for k in range(2):
        lo, hi = (lo1, hi1) if k == 0 else (lo2, hi2)
        if lo > hi:
            continue
        glo, ghi = _g(lo, t, v0, vf, A, J, dA)[0], _g(hi, t, v0, vf, A, J, dA)[0]
        if glo <= d <= ghi:
            guess = lo + (hi - lo) * (d - glo) / (ghi - glo) if ghi > glo else lo
            c = lo if d == glo else (hi if d == ghi else _solve(3, d, lo, hi, guess, t, v0, vf, A, J, dA))
            tc = t - _tau(abs(c - v0), A, J, dA) - _tau(abs(vf - c), A, J, dA)
            return c, max(tc, 0.0), True
    return 0.0, 0.0, False


@njit(**_KW)
def _crossing(pa, va, vb, A, J, dA):
    """Position [m] where the velocity passes zero inside the minimum-time change ``va → vb`` (``va·vb < 0``)."""
    sg = 1.0
    if vb < va:
        sg, pa, va, vb = -1.0, -pa, -va, -vb
    dv = vb - va
    if dv >= dA:
        tj, ta, ap = A / J, dv / A - A / J, A
    else:
        tj = math.sqrt(dv / J)
        ta, ap = 0.0, J * tj
    v1 = va + 0.5 * J * tj * tj
    if v1 >= 0.0:
        s = math.sqrt(-2.0 * va / J)
        return sg * (pa + va * s + J * s * s * s / 6.0)
    p1 = pa + va * tj + J * tj * tj * tj / 6.0
    v2 = v1 + A * ta
    if v2 >= 0.0:
        s = -v1 / A
        return sg * (p1 + v1 * s + 0.5 * A * s * s)
    p2 = p1 + v1 * ta + 0.5 * A * ta * ta
    s = (ap - math.sqrt(max(ap * ap + 2.0 * J * v2, 0.0))) / J
    return sg * (p2 + v2 * s + 0.5 * ap * s * s - J * s * s * s / 6.0)


@njit(**_KW)
def _extrema(p0, v0, vc, tc, vf, A, J, dA):
    """``(min, max)`` position [m] of the profile change → cruise at ``vc`` for ``tc`` → change, from ``p0``."""
    t1, t2 = _tau(abs(vc - v0), A, J, dA), _tau(abs(vf - vc), A, J, dA)
    p1 = p0 + 0.5 * (v0 + vc) * t1
    p2 = p1 + vc * tc
    p3 = p2 + 0.5 * (vc + vf) * t2
    lo, hi = min(p0, p3), max(p0, p3)
    if v0 * vc < 0.0:
        c = _crossing(p0, v0, vc, A, J, dA)
        lo, hi = min(lo, c), max(hi, c)
    if vc * vf < 0.0:
        c = _crossing(p2, vc, vf, A, J, dA)
        lo, hi = min(lo, c), max(hi, c)
    if vc == 0.0:
        lo, hi = min(lo, p1), max(hi, p1)
    return lo, hi


@njit(**_KW)
def _reverse_bound(t, v0, vf, A, J, dA):
    """Largest velocity [m/s] of the wrong sign a profile of duration ``t`` can reach (one end at rest)."""
    dv = abs(vf - v0)
    # τ(w) + τ(dv + w) increases with w; bracket its root from above by doubling
    hi = 1e-3
    while _tau(hi, A, J, dA) + _tau(dv + hi, A, J, dA) < t:
        hi *= 2.0
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _tau(mid, A, J, dA) + _tau(dv + mid, A, J, dA) < t:
            lo = mid
        else:
            hi = mid
    return hi


@njit(**_KW)
def segment_time(p0, v0, pf, vf, V, A, J, plo, phi):
    """Duration [s] of ruckig's time-synchronised segment and its excursion [m] outside a box.

    Args:
        p0, v0, pf, vf: Start and end positions [m] and velocities [m/s], arrays (3,), zero
            accelerations at both ends, ``v0[k]·vf[k] ≤ 0`` and ``|v| ≤ V`` on every axis.
        V, A, J: Per-axis velocity [m/s], acceleration [m/s²] and jerk [m/s³] limits.
        plo, phi: The box (3,) [m] the segment should stay in.

    Returns:
        ``(duration, excursion, status)``: the sum over axes of how far the position goes below
        ``plo`` and above ``phi``; ``status`` :data:`OK`, :data:`UNCERTIFIED` (an axis follows a
        profile without cruise whose excursion this module only bounds, and the bound leaves the
        box) or :data:`UNSUPPORTED` (boundary velocities of one strict sign on an axis).
    """
    dA = A * A / J
    for k in range(3):
        if v0[k] * vf[k] > 0.0:
            return 0.0, 0.0, UNSUPPORTED
    # the three axes' minimum times, in scalars (no allocation on this hot path)
    t0, x0, c0 = axis_minimum_time(pf[0] - p0[0], v0[0], vf[0], V, A, J)
    t1, x1, c1 = axis_minimum_time(pf[1] - p0[1], v0[1], vf[1], V, A, J)
    t2, x2, c2 = axis_minimum_time(pf[2] - p0[2], v0[2], vf[2], V, A, J)
    t, lim, peak, cruise = t0, 0, x0, c0
    if t1 > t:
        t, lim, peak, cruise = t1, 1, x1, c1
    if t2 > t:
        t, lim, peak, cruise = t2, 2, x2, c2
    ext = 0.0
    for k in range(3):
        if k == lim:
            lo, hi = _extrema(p0[k], v0[k], peak, cruise, vf[k], A, J, dA)
        else:
            c, tc, found = cruise_profile(t, pf[k] - p0[k], v0[k], vf[k], V, A, J)
            if found:
                lo, hi = _extrema(p0[k], v0[k], c, tc, vf[k], A, J, dA)
            else:
                w = _reverse_bound(t, v0[k], vf[k], A, J, dA) * t
                lo, hi = min(p0[k], pf[k]) - w, max(p0[k], pf[k]) + w
                if lo < plo[k] or hi > phi[k]:
                    return t, 0.0, UNCERTIFIED
        below, above = plo[k] - lo, hi - phi[k]
        ext += (below if below > 0.0 else 0.0) + (above if above > 0.0 else 0.0)
    return t, ext, OK
