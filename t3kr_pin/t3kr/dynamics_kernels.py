"""Compiled closed-form T3KR dynamics for one configuration (see :mod:`.closed_form` for the model).

    M = I_arm·Id + Jᵀ M_tp J + m_M Σ J_M,iᵀ J_M,i
    C = Jᵀ M_tp J̇ + m_M Σ J_M,iᵀ J̇_M,i
    G = g·m_req·cos q + g·m_tp·Jᵀ ẑ + m_M g Σ J_M,iᵀ ẑ

with ``M_tp = diag(m_tp + payload, m_tp + payload, m_tp + payload, i_tp)`` and
``J_M,i = ½(J_B,i + J_C,i)`` the Jacobian of chain ``i``'s rod middle. The constants
travel as a :class:`MassModel`; the payload [kg] is a separate argument because it
changes during a run. Nothing here allocates: results go into arrays the caller owns.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.jit import FASTMATH as _FM
from t3kr_pin.t3kr.kinematics_kernels import KinWork, fk, kin_work, velocity

__all__ = ["MassModel", "ModelWork", "model_work", "mass_bias", "terms", "inverse_dynamics_batch", "evaluate"]


class MassModel(NamedTuple):
    """Constants of the closed-form dynamics (SI units, joint side).

    Attributes:
        m_tp: Translating mass at the TCP without payload [kg] (nacelle + forearm end shares).
        i_tp: Rotational inertia of the nacelle about z for ψ [kg·m²].
        m_mid: Point mass at each rod middle [kg] (0 for the Codourey model).
        i_arm: Joint inertia of each actuated chain [kg·m²] (rotor N²·I_act, rear arm, elbow share, model error).
        g: Gravity [m/s²].
        gm_req: ``g·m_req`` [N]: the rear arm's and elbow share's weight times their lever, per metre of L.
    """

    m_tp: float
    i_tp: float
    m_mid: float
    i_arm: float
    g: float
    gm_req: float


class ModelWork(NamedTuple):
    """Scratch of the dynamics kernels: the kinematics' and the rod middles' (3, 4) Jacobians."""

    kin: KinWork
    JM: np.ndarray
    JMd: np.ndarray
    aM: np.ndarray


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def model_work():
    """A fresh :class:`ModelWork`."""
    return ModelWork(kin_work(), np.zeros((3, 4)), np.zeros((3, 4)), np.zeros(3))


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def _middle(i, qd, sh_i, ca, sa, psid, kw, want_dot, ws):
    """``J_M,i`` (and ``J̇_M,i``) into ``ws.JM`` (``ws.JMd``) and the zero-q̈ acceleration into ``ws.aM``."""
    J, Jd, Jdqd, bp, bpp = kw.J, kw.Jd, kw.Jdqd, kw.bp, kw.bpp
    dp0, dp1 = -sa, ca
    JM, JMd, aM = ws.JM, ws.JMd, ws.aM
    for k in range(4):
        JM[0, k] = 0.5 * (J[0, k] + sh_i * dp0 * J[3, k])
        JM[1, k] = 0.5 * (J[1, k] + sh_i * dp1 * J[3, k])
        JM[2, k] = 0.5 * J[2, k]
        if want_dot:
            JMd[0, k] = 0.5 * (Jd[0, k] + sh_i * dp0 * Jd[3, k] - sh_i * ca * psid * J[3, k])
            JMd[1, k] = 0.5 * (Jd[1, k] + sh_i * dp1 * Jd[3, k] - sh_i * sa * psid * J[3, k])
            JMd[2, k] = 0.5 * Jd[2, k]
    for a in range(3):
        JM[a, i] += 0.5 * bp[i, a]
        if want_dot:
            JMd[a, i] += 0.5 * bpp[i, a] * qd[i]
    p2 = psid * psid
    aM[0] = 0.5 * (Jdqd[0] + sh_i * (dp0 * Jdqd[3] - ca * p2) + bpp[i, 0] * qd[i] * qd[i])
    aM[1] = 0.5 * (Jdqd[1] + sh_i * (dp1 * Jdqd[3] - sa * p2) + bpp[i, 1] * qd[i] * qd[i])
    aM[2] = 0.5 * (Jdqd[2] + bpp[i, 2] * qd[i] * qd[i])


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def mass_bias(q, qd, X, geo, mm, payload, ws, M, h):
    """``M`` [kg·m²] and ``h = C q̇ + G`` [N·m] at a known pose ``X``, into ``M``, ``h``; False at a singularity."""
    kw = ws.kin
    if not velocity(q, qd, X, geo, False, kw):
        return False
    J, Jdqd = kw.J, kw.Jdqd
    m = mm.m_tp + payload
    for k in range(4):
        for c in range(4):
            M[k, c] = m * (J[0, k] * J[0, c] + J[1, k] * J[1, c] + J[2, k] * J[2, c]) + mm.i_tp * J[3, k] * J[3, c]
        M[k, k] += mm.i_arm
        h[k] = (
            m * (J[0, k] * Jdqd[0] + J[1, k] * Jdqd[1] + J[2, k] * Jdqd[2])
            + mm.i_tp * J[3, k] * Jdqd[3]
            + mm.gm_req * math.cos(q[k])
            + mm.g * m * J[2, k]
        )
    if mm.m_mid != 0.0:
        ang = geo.psi0 + X[3]
        ca, sa = math.cos(ang), math.sin(ang)
        psid = J[3, 0] * qd[0] + J[3, 1] * qd[1] + J[3, 2] * qd[2] + J[3, 3] * qd[3]
        JM, aM = ws.JM, ws.aM
        for i in range(4):
            _middle(i, qd, geo.side_half[i], ca, sa, psid, kw, False, ws)
            aM[2] += mm.g
            for k in range(4):
                h[k] += mm.m_mid * (JM[0, k] * aM[0] + JM[1, k] * aM[1] + JM[2, k] * aM[2])
                for c in range(4):
                    M[k, c] += mm.m_mid * (JM[0, k] * JM[0, c] + JM[1, k] * JM[1, c] + JM[2, k] * JM[2, c])
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def terms(q, qd, X, geo, mm, payload, ws, M, C, G):
    """``M`` [kg·m²], ``C`` [N·m·s/rad] and ``G`` [N·m] at a known pose ``X``; False at a singularity."""
    kw = ws.kin
    if not velocity(q, qd, X, geo, True, kw):
        return False
    J, Jd = kw.J, kw.Jd
    m = mm.m_tp + payload
    for k in range(4):
        for c in range(4):
            M[k, c] = m * (J[0, k] * J[0, c] + J[1, k] * J[1, c] + J[2, k] * J[2, c]) + mm.i_tp * J[3, k] * J[3, c]
            C[k, c] = m * (J[0, k] * Jd[0, c] + J[1, k] * Jd[1, c] + J[2, k] * Jd[2, c]) + mm.i_tp * J[3, k] * Jd[3, c]
        M[k, k] += mm.i_arm
        G[k] = mm.gm_req * math.cos(q[k]) + mm.g * m * J[2, k]
    if mm.m_mid != 0.0:
        ang = geo.psi0 + X[3]
        ca, sa = math.cos(ang), math.sin(ang)
        psid = J[3, 0] * qd[0] + J[3, 1] * qd[1] + J[3, 2] * qd[2] + J[3, 3] * qd[3]
        JM, JMd = ws.JM, ws.JMd
        for i in range(4):
            _middle(i, qd, geo.side_half[i], ca, sa, psid, kw, True, ws)
            for k in range(4):
                G[k] += mm.m_mid * mm.g * JM[2, k]
                for c in range(4):
                    M[k, c] += mm.m_mid * (JM[0, k] * JM[0, c] + JM[1, k] * JM[1, c] + JM[2, k] * JM[2, c])
                    C[k, c] += mm.m_mid * (JM[0, k] * JMd[0, c] + JM[1, k] * JMd[1, c] + JM[2, k] * JMd[2, c])
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM)
def inverse_dynamics_batch(q, qd, qdd, X0, geo, mm, payload, out):
    """Joint torques [N·m] of ``n`` configurations into ``out`` (n, 4), poses warm-started along the batch.

    Returns -1, or the first index whose forward kinematics or Jacobian failed.
    """
    ws = model_work()
    X = X0.copy()
    M, h = np.empty((4, 4)), np.empty(4)
    for k in range(q.shape[0]):
        if fk(q[k], X, geo, X, ws.kin) < 0 or not mass_bias(q[k], qd[k], X, geo, mm, payload, ws, M, h):
            return k
        for r in range(4):
            out[k, r] = h[r] + M[r, 0] * qdd[k, 0] + M[r, 1] * qdd[k, 1] + M[r, 2] * qdd[k, 2] + M[r, 3] * qdd[k, 3]
    return -1


# ---- entry points for Python callers (see kinematics_kernels.fk_from) ----------------------------
@njit(cache=True, error_model="numpy", fastmath=_FM)
def evaluate(q, qd, X0, solve, geo, mm, payload, want_c, M, C, h, X):
    """Pose and model terms in one call, with its own scratch.

    With ``solve`` the pose is found by forward kinematics from the guess ``X0``, else ``X0``
    is the pose. Writes the pose into ``X``; with ``want_c`` writes ``M``, ``C`` and ``G``
    (into ``h``), else ``M`` and ``h = C q̇ + G``. Returns 0, 1 when forward kinematics
    failed, 2 at a parallel singularity.
    """
    ws = model_work()
    if solve:
        if fk(q, X0, geo, X, ws.kin) < 0:
            return 1
    else:
        X[:] = X0
    ok = terms(q, qd, X, geo, mm, payload, ws, M, C, h) if want_c else mass_bias(q, qd, X, geo, mm, payload, ws, M, h)
    return 0 if ok else 2
