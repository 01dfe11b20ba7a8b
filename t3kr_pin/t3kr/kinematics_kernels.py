"""Compiled single-configuration kinematics of the T3KR (the simulator's hot path).

The formulas are those of :mod:`t3kr_pin.t3kr.kinematics` (which documents frames and
conventions) for one configuration, written as scalar loops that allocate nothing: every
kernel writes into arrays the caller owns, and a warm start is always an argument. The
tests hold them against the NumPy batch versions and against Pinocchio.

The geometry travels as a :class:`Geometry` (built by
:attr:`t3kr_pin.t3kr.kinematics.T3KRKinematics.geometry`), the scratch space as a
:class:`KinWork` (:func:`kin_work`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.jit import FASTMATH as _FM
from t3kr_pin.t3kr.linalg4 import inv4, solve4

__all__ = [
    "Geometry", "KinWork", "kin_work", "fk", "ik", "velocity", "tree_seed", "fk_from", "velocity_at", "FK_TOL", "FK_MAX_ITER",
]

#: Residual tolerance of forward kinematics on ``|C_i − B_i|² − l²`` [m²] (one more Newton
#: step is taken after reaching it, which leaves rounding only: quadratic convergence).
FK_TOL = 1e-13
#: Newton iterations of forward kinematics before giving up.
FK_MAX_ITER = 30


class Geometry(NamedTuple):
    """The T3KR geometry as the kernels read it (SI units, base frame).

    Attributes:
        L: Rear-arm length [m].
        l: Forearm length [m].
        psi0: Angle of the ψ link at ψ = 0 [rad].
        side_half: ``±m/2`` per chain [m]: + for half-plate A (chains 0, 1), − for B, shape (4,).
        offset_minus_A: Attachment offset on the plate minus the actuator centre [m], (4, 3).
        e: Radial unit vector of each chain, (4, 3).
    """

    L: float
    l: float
    psi0: float
    side_half: np.ndarray
    offset_minus_A: np.ndarray
    e: np.ndarray


class KinWork(NamedTuple):
    """Scratch arrays of the kinematics kernels; after :func:`velocity` it holds the results.

    Attributes:
        J: Jacobian ``Ẋ = J q̇`` (4, 4).
        Jdqd: ``J̇ q̇`` (4,).
        Jd: ``J̇`` (4, 4), filled only when asked for.
        bp, bpp: First and second derivatives of the elbow points w.r.t. their angle, (4, 3).
        w: ``C_i − B_i`` (4, 3); wd: its rate (4, 3).
        AX, AXinv: The matrix of ``A_X Ẋ = diag(b) q̇`` and its inverse (4, 4).
        b, rhs: (4,) work vectors; lin: a (4, 8) elimination scratch.
    """

    J: np.ndarray
    Jdqd: np.ndarray
    Jd: np.ndarray
    bp: np.ndarray
    bpp: np.ndarray
    w: np.ndarray
    wd: np.ndarray
    AX: np.ndarray
    AXinv: np.ndarray
    b: np.ndarray
    rhs: np.ndarray
    lin: np.ndarray


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def kin_work():
    """A fresh :class:`KinWork`."""
    return KinWork(
        np.zeros((4, 4)), np.zeros(4), np.zeros((4, 4)), np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)),
        np.zeros((4, 3)), np.zeros((4, 4)), np.zeros((4, 4)), np.zeros(4), np.zeros(4), np.zeros((4, 8)),
    )


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def fk(q, X0, geo, X, ws):
    """Forward kinematics: Newton on the four loop equations from the guess ``X0``.

    Writes the pose [m, rad] into ``X`` (which may be ``X0`` itself) and returns the number
    of Newton steps taken, or ``-1`` when it did not converge within :data:`FK_MAX_ITER`
    (no assembly near the guess, a parallel singularity, or a non-finite input).
    """
    L, l = geo.L, geo.l
    sh, om, e = geo.side_half, geo.offset_minus_A, geo.e
    base = ws.w  # the elbow-dependent part of C_i − B_i, reused below
    for i in range(4):
        c, s = math.cos(q[i]), math.sin(q[i])
        base[i, 0] = om[i, 0] - L * c * e[i, 0]
        base[i, 1] = om[i, 1] - L * c * e[i, 1]
        base[i, 2] = om[i, 2] - L * c * e[i, 2] - L * s
    for k in range(4):
        X[k] = X0[k]
    AX, r, dx = ws.AX, ws.b, ws.rhs
    l2 = l * l
    for it in range(FK_MAX_ITER):
        ang = geo.psi0 + X[3]
        ca, sa = math.cos(ang), math.sin(ang)
        err = 0.0
        for i in range(4):
            w0 = base[i, 0] + X[0] + sh[i] * ca
            w1 = base[i, 1] + X[1] + sh[i] * sa
            w2 = base[i, 2] + X[2]
            r[i] = w0 * w0 + w1 * w1 + w2 * w2 - l2
            err = max(err, abs(r[i]))
            AX[i, 0] = w0
            AX[i, 1] = w1
            AX[i, 2] = w2
            AX[i, 3] = sh[i] * (ca * w1 - sa * w0)
        if not err < 1e3:
            return -1
        if not solve4(AX, r, dx, ws.lin):
            return -1
        for k in range(4):
            X[k] -= 0.5 * dx[k]
        if err < FK_TOL:  # the step just taken (quadratic convergence) leaves rounding only
            return it + 1
    return -1


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def ik(X, geo, margin, q):
    """Elbow-out inverse kinematics of one pose into ``q`` [rad]; returns -1, or the first chain that cannot reach."""
    L, l = geo.L, geo.l
    sh, om, e = geo.side_half, geo.offset_minus_A, geo.e
    ang = geo.psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    for i in range(4):
        D0 = X[0] + sh[i] * ca + om[i, 0]
        D1 = X[1] + sh[i] * sa + om[i, 1]
        D2 = X[2] + om[i, 2]
        de = D0 * e[i, 0] + D1 * e[i, 1]
        rho = math.hypot(de, D2)
        k = (L * L + D0 * D0 + D1 * D1 + D2 * D2 - l * l) / (2.0 * L)
        c = k / rho if rho > 0 else 2.0
        if not abs(c) <= 1.0 - margin:
            return i
        q[i] = math.atan2(D2, de) + math.acos(c)
    return -1


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def velocity(q, qd, X, geo, want_jd, ws):
    """``J``, ``J̇ q̇`` (and ``J̇`` when ``want_jd``) at a known pose ``X``, into ``ws``; False at a singularity."""
    L = geo.L
    sh, om, e = geo.side_half, geo.offset_minus_A, geo.e
    ang = geo.psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    w, bp, bpp, AX, b = ws.w, ws.bp, ws.bpp, ws.AX, ws.b
    for i in range(4):
        c, s = math.cos(q[i]), math.sin(q[i])
        w[i, 0] = om[i, 0] - L * c * e[i, 0] + X[0] + sh[i] * ca
        w[i, 1] = om[i, 1] - L * c * e[i, 1] + X[1] + sh[i] * sa
        w[i, 2] = om[i, 2] - L * c * e[i, 2] - L * s + X[2]
        for k in range(3):
            bp[i, k] = -L * s * e[i, k]
            bpp[i, k] = -L * c * e[i, k]
        bp[i, 2] += L * c
        bpp[i, 2] -= L * s
        AX[i, 0] = w[i, 0]
        AX[i, 1] = w[i, 1]
        AX[i, 2] = w[i, 2]
        AX[i, 3] = sh[i] * (ca * w[i, 1] - sa * w[i, 0])
        b[i] = w[i, 0] * bp[i, 0] + w[i, 1] * bp[i, 1] + w[i, 2] * bp[i, 2]
    AXinv = ws.AXinv
    if not inv4(AX, AXinv, ws.lin):
        return False
    J = ws.J
    for r in range(4):
        for c_ in range(4):
            J[r, c_] = AXinv[r, c_] * b[c_]
    Xd0 = J[0, 0] * qd[0] + J[0, 1] * qd[1] + J[0, 2] * qd[2] + J[0, 3] * qd[3]
    Xd1 = J[1, 0] * qd[0] + J[1, 1] * qd[1] + J[1, 2] * qd[2] + J[1, 3] * qd[3]
    Xd2 = J[2, 0] * qd[0] + J[2, 1] * qd[1] + J[2, 2] * qd[2] + J[2, 3] * qd[3]
    psid = J[3, 0] * qd[0] + J[3, 1] * qd[1] + J[3, 2] * qd[2] + J[3, 3] * qd[3]
    wd, rhs = ws.wd, ws.rhs
    for i in range(4):
        wd[i, 0] = Xd0 - sh[i] * psid * sa - bp[i, 0] * qd[i]
        wd[i, 1] = Xd1 + sh[i] * psid * ca - bp[i, 1] * qd[i]
        wd[i, 2] = Xd2 - bp[i, 2] * qd[i]
        wdotd = ca * w[i, 0] + sa * w[i, 1]
        wb2 = w[i, 0] * bpp[i, 0] + w[i, 1] * bpp[i, 1] + w[i, 2] * bpp[i, 2]
        rhs[i] = -(wd[i, 0] ** 2 + wd[i, 1] ** 2 + wd[i, 2] ** 2) + sh[i] * psid * psid * wdotd + qd[i] * qd[i] * wb2
    Jdqd = ws.Jdqd
    for r in range(4):
        Jdqd[r] = AXinv[r, 0] * rhs[0] + AXinv[r, 1] * rhs[1] + AXinv[r, 2] * rhs[2] + AXinv[r, 3] * rhs[3]
    if want_jd:
        # A_X J̇ = diag(ḃ) − Ȧ_X J, column by column; Ȧ_X rows are (ẇ_i, sh_i (d'·ẇ_i − ψ̇ d·w_i))
        Jd = ws.Jd
        T = ws.AX  # A_X is no longer needed: reuse it for the right-hand side
        for i in range(4):
            a3 = sh[i] * ((ca * wd[i, 1] - sa * wd[i, 0]) - psid * (ca * w[i, 0] + sa * w[i, 1]))
            bd = (wd[i, 0] * bp[i, 0] + wd[i, 1] * bp[i, 1] + wd[i, 2] * bp[i, 2]) + (
                w[i, 0] * bpp[i, 0] + w[i, 1] * bpp[i, 1] + w[i, 2] * bpp[i, 2]
            ) * qd[i]
            for c_ in range(4):
                T[i, c_] = -(wd[i, 0] * J[0, c_] + wd[i, 1] * J[1, c_] + wd[i, 2] * J[2, c_] + a3 * J[3, c_])
            T[i, i] += bd
        for r in range(4):
            for c_ in range(4):
                Jd[r, c_] = AXinv[r, 0] * T[0, c_] + AXinv[r, 1] * T[1, c_] + AXinv[r, 2] * T[2, c_] + AXinv[r, 3] * T[3, c_]
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM)
def joint_path(X, Xd, Xdd, geo, margin, q, qd, qdd, cond_bound):
    """Joint motion along ``n`` sampled poses: :func:`ik`, then ``q̇``, ``q̈`` from the loop equations.

    Row ``i`` of ``A_X Ẋ = diag(b) q̇`` gives ``q̇_i``, and of its derivative
    ``A_X Ẍ = diag(b) q̈ + r`` gives ``q̈_i`` (``r`` from :func:`velocity`), as in
    the NumPy route of ``tests/oracles/t3kr_kinematics.py``. ``cond_bound[k] = ‖J‖_F ‖J⁻¹‖_F``
    bounds ``cond₂(J)`` from above, with ``J⁻¹ = diag(1/b) A_X`` formed without a solve.
    Writes ``q``, ``qd``, ``qdd`` (n, 4) and ``cond_bound`` (n,); returns -1, or the first
    sample whose pose is unreachable or whose ``A_X`` is singular.
    """
    ws = kin_work()
    rest = np.zeros(4)
    AX, b, rhs, J = ws.AX, ws.b, ws.rhs, ws.J
    for k in range(X.shape[0]):
        if ik(X[k], geo, margin, q[k]) >= 0:
            return k
        if not velocity(q[k], rest, X[k], geo, False, ws):  # A_X and b, at rest
            return k
        for i in range(4):
            qd[k, i] = (AX[i, 0] * Xd[k, 0] + AX[i, 1] * Xd[k, 1] + AX[i, 2] * Xd[k, 2] + AX[i, 3] * Xd[k, 3]) / b[i]
        velocity(q[k], qd[k], X[k], geo, False, ws)  # r at the rates (A_X, b, J unchanged)
        nj = 0.0
        ni = 0.0
        for i in range(4):
            ax = AX[i, 0] * Xdd[k, 0] + AX[i, 1] * Xdd[k, 1] + AX[i, 2] * Xdd[k, 2] + AX[i, 3] * Xdd[k, 3]
            qdd[k, i] = (ax - rhs[i]) / b[i]
            for j in range(4):
                nj += J[i, j] * J[i, j]
                ni += (AX[i, j] / b[i]) ** 2
        cond_bound[k] = math.sqrt(nj * ni)
    return -1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def tree_seed(q, X, geo, template, i_mot, i_ea, i_eb, i_pa, i_pb, i_psi, home_plates, axes):
    """Closed-form configuration of the T3KR spanning tree (URDF order) for actuated ``q`` at pose ``X``.

    ``template`` is the neutral tree configuration, ``i_*`` the tree indices of the motor,
    elbow (two per chain), plate and ψ joints, ``home_plates`` (2, 3) the half-plate centres
    at home [m] and ``axes`` (4, 3, 3) each arm frame's x, y, z axes at q = 0. Returns a new array.
    """
    L, l = geo.L, geo.l
    sh, om, e = geo.side_half, geo.offset_minus_A, geo.e
    ang = geo.psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    Q = template.copy()
    for i in range(4):
        c, s = math.cos(q[i]), math.sin(q[i])
        w0 = om[i, 0] - L * c * e[i, 0] + X[0] + sh[i] * ca
        w1 = om[i, 1] - L * c * e[i, 1] + X[1] + sh[i] * sa
        w2 = om[i, 2] - L * c * e[i, 2] - L * s + X[2]
        ux = uy = uz = 0.0
        for k, wk in enumerate((w0, w1, w2)):
            xk = c * axes[i, 0, k] + s * axes[i, 1, k]
            yk = -s * axes[i, 0, k] + c * axes[i, 1, k]
            ux += wk * xk
            uy += wk * yk
            uz += wk * axes[i, 2, k]
        Q[i_mot[i]] = q[i]
        Q[i_ea[i]] = math.atan2(ux, -uy)
        Q[i_eb[i]] = math.asin(max(-1.0, min(1.0, -uz / l)))
    half = abs(sh[0])
    d0, d1 = half * ca, half * sa
    Q[i_pa[0]] = X[0] + d0 - home_plates[0, 0]
    Q[i_pa[1]] = X[1] + d1 - home_plates[0, 1]
    Q[i_pa[2]] = X[2] - home_plates[0, 2]
    Q[i_pb[0]] = X[0] - d0 - home_plates[1, 0]
    Q[i_pb[1]] = X[1] - d1 - home_plates[1, 1]
    Q[i_pb[2]] = X[2] - home_plates[1, 2]
    Q[i_psi] = X[3]
    return Q


# ---- entry points for Python callers: few arguments (numba types and unboxes every argument
# of every call from Python, ~0.3 µs per array), scratch allocated here instead ------------------
@njit(cache=True, error_model="numpy", fastmath=_FM)
def fk_from(q, X0, geo, X):
    """:func:`fk` with its own scratch: pose into ``X``; returns the Newton steps or -1."""
    return fk(q, X0, geo, X, kin_work())


@njit(cache=True, error_model="numpy", fastmath=_FM)
def velocity_at(q, qd, X, geo, J, Jdqd):
    """:func:`velocity` with its own scratch: ``J`` and ``J̇ q̇`` into ``J``, ``Jdqd``; False at a singularity."""
    kw = kin_work()
    if not velocity(q, qd, X, geo, False, kw):
        return False
    J[:, :] = kw.J
    Jdqd[:] = kw.Jdqd
    return True
