"""Compiled (numba) single-configuration kernels of the T3KR closed-form model.

These are the hot paths of simulation: forward kinematics, J and J̇q̇, the closed-form
dynamics (:mod:`t3kr_pin.dynamics.closed_form`) and the plant's RK4 steps. They repeat
the NumPy formulas of :mod:`t3kr_pin.kinematics` for one configuration; the tests check
both against each other and against Pinocchio. Geometry comes in as a flat array ``geo``
built by :func:`geometry_vector`:

    geo = [L, l, psi0, sh_0..sh_3, ox_0, oy_0, ... (offset − A, 4×3), e (4×3)]
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["geometry_vector", "dynamics_vector"]


def geometry_vector(kin) -> np.ndarray:
    """Pack a :class:`~t3kr_pin.kinematics.T3KRKinematics` into the kernels' ``geo`` array."""
    return np.concatenate(
        [[kin._L, kin._l, kin.params.psi_link_angle], kin._side_half, kin._offset_minus_A.ravel(), kin.e.ravel()]
    ).astype(np.float64)


def dynamics_vector(Mtp, m_mid, i_arm, g, gm_req, gm_tp) -> np.ndarray:
    """Pack the closed-form model's constants into the kernels' ``dyn`` array."""
    return np.array([Mtp[0], Mtp[1], Mtp[2], Mtp[3], m_mid, i_arm, g, gm_req, gm_tp], dtype=np.float64)


@njit(cache=True)
def _unpack(geo):
    L, l, psi0 = geo[0], geo[1], geo[2]
    sh = geo[3:7]
    om = geo[7:19].reshape(4, 3)
    e = geo[19:31].reshape(4, 3)
    return L, l, psi0, sh, om, e


@njit(cache=True)
def _eliminate(aug):
    """Gauss–Jordan with partial pivoting on a (4, 4 + m) augmented matrix, in place; returns the (4, m) solution."""
    m = aug.shape[1]
    for c in range(4):
        p = c
        big = abs(aug[c, c])
        for r in range(c + 1, 4):
            if abs(aug[r, c]) > big:
                big = abs(aug[r, c])
                p = r
        if p != c:
            for k in range(m):
                aug[c, k], aug[p, k] = aug[p, k], aug[c, k]
        piv = aug[c, c]
        for k in range(c, m):
            aug[c, k] /= piv
        for r in range(4):
            if r != c:
                f = aug[r, c]
                if f != 0.0:
                    for k in range(c, m):
                        aug[r, k] -= f * aug[c, k]
    return aug[:, 4:]


@njit(cache=True)
def solve4(A, b):
    """``A⁻¹ b`` for a 4×4 ``A`` and a 4-vector ``b`` (LAPACK's per-call overhead dominates at this size)."""
    aug = np.empty((4, 5))
    aug[:, :4] = A
    aug[:, 4] = b
    return _eliminate(aug)[:, 0].copy()


@njit(cache=True)
def inv4(A):
    """``A⁻¹`` for a 4×4 ``A``."""
    aug = np.zeros((4, 8))
    aug[:, :4] = A
    for i in range(4):
        aug[i, 4 + i] = 1.0
    return _eliminate(aug).copy()


@njit(cache=True)
def fk(q, X0, geo, tol, max_iter):
    """Newton on the 4 loop equations; returns (X, converged)."""
    L, l, psi0, sh, om, e = _unpack(geo)
    X = X0.copy()
    base = np.empty((4, 3))
    for i in range(4):
        c, s = math.cos(q[i]), math.sin(q[i])
        base[i, 0] = om[i, 0] - L * c * e[i, 0]
        base[i, 1] = om[i, 1] - L * c * e[i, 1]
        base[i, 2] = om[i, 2] - L * c * e[i, 2] - L * s
    AX = np.empty((4, 4))
    r = np.empty(4)
    l2 = l * l
    for _ in range(max_iter):
        ang = psi0 + X[3]
        ca, sa = math.cos(ang), math.sin(ang)
        err = 0.0
        for i in range(4):
            w0 = base[i, 0] + X[0] + sh[i] * ca
            w1 = base[i, 1] + X[1] + sh[i] * sa
            w2 = base[i, 2] + X[2]
            r[i] = w0 * w0 + w1 * w1 + w2 * w2 - l2
            err = max(err, abs(r[i]))
            AX[i, 0], AX[i, 1], AX[i, 2] = w0, w1, w2
            AX[i, 3] = sh[i] * (ca * w1 - sa * w0)
        if not err < 1e3:
            return X, False
        dx = solve4(AX, r)
        for k in range(4):
            X[k] -= 0.5 * dx[k]
        if err < tol:  # converged: the step just taken (quadratic convergence) leaves rounding only
            return X, True
    return X, False


@njit(cache=True)
def velocity_terms(q, qd, X, geo, want_jd):
    """(J, J̇q̇, J̇) for one configuration; J̇ is only filled when ``want_jd``."""
    L, l, psi0, sh, om, e = _unpack(geo)
    ang = psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    w = np.empty((4, 3))
    bp = np.empty((4, 3))
    bpp = np.empty((4, 3))
    AX = np.empty((4, 4))
    b = np.empty(4)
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
        AX[i, 0], AX[i, 1], AX[i, 2] = w[i, 0], w[i, 1], w[i, 2]
        AX[i, 3] = sh[i] * (ca * w[i, 1] - sa * w[i, 0])
        b[i] = w[i, 0] * bp[i, 0] + w[i, 1] * bp[i, 1] + w[i, 2] * bp[i, 2]
    AXinv = inv4(AX)
    J = np.empty((4, 4))
    for r_ in range(4):
        for c_ in range(4):
            J[r_, c_] = AXinv[r_, c_] * b[c_]
    Xd = J @ qd
    psid = Xd[3]
    wd = np.empty((4, 3))
    rhs = np.empty(4)
    for i in range(4):
        wd[i, 0] = Xd[0] - sh[i] * psid * sa - bp[i, 0] * qd[i]
        wd[i, 1] = Xd[1] + sh[i] * psid * ca - bp[i, 1] * qd[i]
        wd[i, 2] = Xd[2] - bp[i, 2] * qd[i]
        wdotd = ca * w[i, 0] + sa * w[i, 1]
        wb2 = w[i, 0] * bpp[i, 0] + w[i, 1] * bpp[i, 1] + w[i, 2] * bpp[i, 2]
        rhs[i] = -(wd[i, 0] ** 2 + wd[i, 1] ** 2 + wd[i, 2] ** 2) + sh[i] * psid * psid * wdotd + qd[i] * qd[i] * wb2
    Jdqd = AXinv @ rhs
    Jd = np.zeros((4, 4))
    if want_jd:
        AXd = np.empty((4, 4))
        bd = np.empty(4)
        for i in range(4):
            AXd[i, 0], AXd[i, 1], AXd[i, 2] = wd[i, 0], wd[i, 1], wd[i, 2]
            wd_dp = ca * wd[i, 1] - sa * wd[i, 0]
            w_d = ca * w[i, 0] + sa * w[i, 1]
            AXd[i, 3] = sh[i] * (wd_dp - psid * w_d)
            bd[i] = (wd[i, 0] * bp[i, 0] + wd[i, 1] * bp[i, 1] + wd[i, 2] * bp[i, 2]) + (
                w[i, 0] * bpp[i, 0] + w[i, 1] * bpp[i, 1] + w[i, 2] * bpp[i, 2]
            ) * qd[i]
        T = -(AXd @ J)
        for i in range(4):
            T[i, i] += bd[i]
        Jd = AXinv @ T
    return J, Jdqd, Jd, bp, bpp


@njit(cache=True)
def _middle(J, Jdqd, Jd, bp, bpp, qd, X, geo, want_dot):
    """Jacobians (4, 3, 4) of the rod middles, their zero-q̈ accelerations (4, 3), and J̇_M."""
    L, l, psi0, sh, om, e = _unpack(geo)
    ang = psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    dp = np.array([-sa, ca, 0.0])
    d = np.array([ca, sa, 0.0])
    psid = J[3] @ qd
    JM = np.empty((4, 3, 4))
    aM0 = np.empty((4, 3))
    JMd = np.zeros((4, 3, 4))
    for i in range(4):
        for a in range(3):
            for k in range(4):
                JM[i, a, k] = 0.5 * (J[a, k] + sh[i] * dp[a] * J[3, k])
                if want_dot:
                    JMd[i, a, k] = 0.5 * (Jd[a, k] + sh[i] * dp[a] * Jd[3, k] - sh[i] * d[a] * psid * J[3, k])
            JM[i, a, i] += 0.5 * bp[i, a]
            if want_dot:
                JMd[i, a, i] += 0.5 * bpp[i, a] * qd[i]
            aC0 = Jdqd[a] + sh[i] * (dp[a] * Jdqd[3] - d[a] * psid * psid)
            aM0[i, a] = 0.5 * (aC0 + bpp[i, a] * qd[i] * qd[i])
    return JM, aM0, JMd


@njit(cache=True)
def mass_and_bias(q, qd, X, geo, dyn):
    """(M, C q̇ + G) of the closed-form model at a known pose X."""
    J, Jdqd, Jd, bp, bpp = velocity_terms(q, qd, X, geo, False)
    Mtp, m_mid, i_arm, g, gm_req, gm_tp = dyn[0:4], dyn[4], dyn[5], dyn[6], dyn[7], dyn[8]
    M = np.zeros((4, 4))
    h = np.zeros(4)
    for k in range(4):
        for m in range(4):
            s = 0.0
            for r in range(4):
                s += J[r, k] * Mtp[r] * J[r, m]
            M[k, m] = s
        s = 0.0
        for r in range(4):
            s += J[r, k] * Mtp[r] * Jdqd[r]
        h[k] = s + gm_req * math.cos(q[k]) + gm_tp * J[2, k]
        M[k, k] += i_arm
    if m_mid != 0.0:
        JM, aM0, _ = _middle(J, Jdqd, Jd, bp, bpp, qd, X, geo, False)
        for i in range(4):
            aM0[i, 2] += g
            for k in range(4):
                acc = 0.0
                for a in range(3):
                    acc += JM[i, a, k] * aM0[i, a]
                h[k] += m_mid * acc
                for m in range(4):
                    acc = 0.0
                    for a in range(3):
                        acc += JM[i, a, k] * JM[i, a, m]
                    M[k, m] += m_mid * acc
    return M, h


@njit(cache=True)
def terms(q, qd, X, geo, dyn):
    """(M, C, G) of the closed-form model at a known pose X."""
    J, Jdqd, Jd, bp, bpp = velocity_terms(q, qd, X, geo, True)
    Mtp, m_mid, i_arm, g, gm_req, gm_tp = dyn[0:4], dyn[4], dyn[5], dyn[6], dyn[7], dyn[8]
    M = np.zeros((4, 4))
    C = np.zeros((4, 4))
    G = np.zeros(4)
    for k in range(4):
        for m in range(4):
            s, sc = 0.0, 0.0
            for r in range(4):
                s += J[r, k] * Mtp[r] * J[r, m]
                sc += J[r, k] * Mtp[r] * Jd[r, m]
            M[k, m], C[k, m] = s, sc
        G[k] = gm_req * math.cos(q[k]) + gm_tp * J[2, k]
        M[k, k] += i_arm
    if m_mid != 0.0:
        JM, aM0, JMd = _middle(J, Jdqd, Jd, bp, bpp, qd, X, geo, True)
        for i in range(4):
            for k in range(4):
                G[k] += m_mid * g * JM[i, 2, k]
                for m in range(4):
                    a1, a2 = 0.0, 0.0
                    for a in range(3):
                        a1 += JM[i, a, k] * JM[i, a, m]
                        a2 += JM[i, a, k] * JMd[i, a, m]
                    M[k, m] += m_mid * a1
                    C[k, m] += m_mid * a2
    return M, C, G


@njit(cache=True)
def _accel(q, qd, X, tau, geo, dyn, fric):
    """Joint acceleration under joint torque tau minus friction; updates the pose warm start."""
    X, ok = fk(q, X, geo, 1e-13, 30)
    M, h = mass_and_bias(q, qd, X, geo, dyn)
    f = np.empty(4)
    for k in range(4):
        f[k] = tau[k] - h[k] - fric[0] * math.tanh(qd[k] / fric[2]) - fric[1] * qd[k]
    return solve4(M, f), X, ok


@njit(cache=True)
def rk4_steps(q, qd, X, tau, h, n, geo, dyn, fric):
    """``n`` RK4 steps of size ``h`` [s] under constant joint torque ``tau`` (zero-order hold).

    ``fric = [coulomb, viscous, velocity_scale]``. Returns (q, qd, X, ok); ``ok`` is False
    when forward kinematics failed (the mechanism left its assembly).
    """
    for _ in range(n):
        a1, X, ok1 = _accel(q, qd, X, tau, geo, dyn, fric)
        a2, X2, ok2 = _accel(q + 0.5 * h * qd, qd + 0.5 * h * a1, X, tau, geo, dyn, fric)
        a3, X3, ok3 = _accel(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, X2, tau, geo, dyn, fric)
        a4, X4, ok4 = _accel(q + h * (qd + 0.5 * h * a2), qd + h * a3, X3, tau, geo, dyn, fric)
        if not (ok1 and ok2 and ok3 and ok4):
            return q, qd, X, False
        q = q + h * (qd + h / 6.0 * (a1 + a2 + a3))
        qd = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        X = X4
    return q, qd, X, True


@njit(cache=True)
def ik(X, geo, margin):
    """Elbow-out inverse kinematics of one pose; returns (q, bad_chain) with bad_chain = -1 if reachable."""
    L, l, psi0, sh, om, e = _unpack(geo)
    ang = psi0 + X[3]
    ca, sa = math.cos(ang), math.sin(ang)
    q = np.empty(4)
    for i in range(4):
        D0 = X[0] + sh[i] * ca + om[i, 0]
        D1 = X[1] + sh[i] * sa + om[i, 1]
        D2 = X[2] + om[i, 2]
        de = D0 * e[i, 0] + D1 * e[i, 1]
        rho = math.hypot(de, D2)
        k = (L * L + D0 * D0 + D1 * D1 + D2 * D2 - l * l) / (2.0 * L)
        c = k / rho if rho > 0 else 2.0
        if not abs(c) <= 1.0 - margin:
            return q, i
        q[i] = math.atan2(D2, de) + math.acos(c)
    return q, -1


@njit(cache=True)
def tree_seed(q, X, geo, template, i_mot, i_ea, i_eb, i_pa, i_pb, i_psi, home_plates, axes):
    """Closed-form tree configuration of the T3KR spanning tree for actuated q at pose X.

    ``axes`` (4, 3, 3) holds, per chain, the arm frame's x, y, z axes at q = 0 (e, z, a).
    """
    L, l, psi0, sh, om, e = _unpack(geo)
    ang = psi0 + X[3]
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


@njit(cache=True)
def inverse_dynamics_batch(q, qd, qdd, X0, geo, dyn):
    """Joint torques of n configurations (n, 4), forward kinematics warm-started along the batch."""
    n = q.shape[0]
    out = np.empty((n, 4))
    X = X0.copy()
    for k in range(n):
        X, ok = fk(q[k], X, geo, 1e-13, 30)
        if not ok:
            for j in range(4):
                out[k, j] = np.nan
            continue
        M, h = mass_and_bias(q[k], qd[k], X, geo, dyn)
        out[k] = M @ qdd[k] + h
    return out


# ---- the whole closed loop (controllers as data) -------------------------------------------------
#: Controller kinds understood by :func:`closed_loop` (see ``control.*._compiled``).
PD, FFPD, PDPLUS, CT, RISE, ERISE = 0, 1, 2, 3, 4, 5


@njit(cache=True)
def _rise_integrand(e, e2, g):
    # g = [l1(4), l2(4), ks1(4), beta(4), delta]
    f = np.empty(4)
    ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]
    for j in range(4):
        f[j] = g[8 + j] * g[4 + j] * e2[j] + g[12 + j] * np.sign(e2[j]) + g[16] * ee * e2[j]
    return f


@njit(cache=True)
def closed_loop(
    t, qref, qdref, qddref, Xref, noise, nsub, geo, plant_dyn, plant_idx, fric, gear, limit,
    kind, gains, scale, ctrl_dyn, ctrl_idx, filt, max_error, q0, qd0, X0,
):
    """The fixed-rate loop of ``t3kr_pin.sim.simulate`` in one compiled call.

    Same order of operations as the Python loop: measure (noise), estimate the rate
    (three-point difference, optional first-order filter ``filt`` in (0, 1], 0 = none),
    control (``kind`` with ``gains``, ``scale`` and the model constants ``ctrl_dyn[ctrl_idx[k]]``),
    saturate at ``gear*limit``, record, check, integrate (RK4, ``nsub`` steps, ZOH).
    Returns the records, a status (0 ok, 1 non-finite torque, 2 error above ``max_error``,
    3 the plant's forward kinematics failed, 4 the controller model's did) and the sample
    index where the run stopped.
    """
    n = t.size
    T = t[1] - t[0]
    rq = np.empty((n, 4)); rqd = np.empty((n, 4)); rqm = np.empty((n, 4)); rv = np.empty((n, 4))
    rX = np.empty((n, 4)); rtc = np.empty((n, 4)); rta = np.empty((n, 4))
    sat = np.zeros((n, 4), dtype=np.bool_)
    q, qd, X = q0.copy(), qd0.copy(), X0.copy()
    Xc = X0.copy()  # the controller model's warm start (measured pose)
    Xr = Xref[0].copy()  # FFPD's warm start (desired pose)
    q1 = np.empty(4); q2 = np.empty(4); v = np.empty(4)
    nu = np.zeros(4); f_prev = np.zeros(4); e2_0 = np.zeros(4)
    tau = np.empty(4); tau_app = np.empty(4)
    h = T / nsub
    for k in range(n):
        qm = q + noise[k]
        if k == 0:
            for j in range(4):
                q1[j] = qm[j]; q2[j] = qm[j] - T * qd[j]; v[j] = qd[j]
        else:
            for j in range(4):
                raw = (3.0 * qm[j] - 4.0 * q1[j] + q2[j]) / (2.0 * T)
                q2[j] = q1[j]; q1[j] = qm[j]
                v[j] = raw if filt == 0.0 else v[j] + filt * (raw - v[j])
        e = qref[k] - qm
        ed = qdref[k] - v
        cd = ctrl_dyn[ctrl_idx[k]]
        ok = True
        if kind == PD or kind == FFPD:
            for j in range(4):
                tau[j] = scale * (gains[j] * e[j] + gains[4 + j] * ed[j])
            if kind == FFPD:
                Xr, ok = fk(qref[k], Xr, geo, 1e-13, 30)
                M, hh = mass_and_bias(qref[k], qdref[k], Xr, geo, cd)
                tau += M @ qddref[k] + hh
        elif kind == PDPLUS:
            Xc, ok = fk(qm, Xc, geo, 1e-13, 30)
            M, C, G = terms(qm, v, Xc, geo, cd)
            alpha = gains[0:4] / gains[4:8]
            tau[:] = M @ (qddref[k] + alpha * ed) + C @ (qdref[k] + alpha * e) + G
            for j in range(4):
                tau[j] += scale * (gains[j] * e[j] + gains[4 + j] * ed[j])
        elif kind == CT:
            Xc, ok = fk(qm, Xc, geo, 1e-13, 30)
            M, hh = mass_and_bias(qm, v, Xc, geo, cd)
            tau[:] = M @ (qddref[k] + gains[4:8] * ed + gains[0:4] * e) + hh
        else:  # RISE, ERISE+
            e2 = ed + gains[0:4] * e
            f = _rise_integrand(e, e2, gains)
            if k == 0:
                e2_0[:] = e2
                f_prev[:] = f
            else:
                nu += 0.5 * (t[k] - t[k - 1]) * (f + f_prev)
                f_prev[:] = f
            for j in range(4):
                tau[j] = scale * (gains[8 + j] * (e2[j] - e2_0[j]) + nu[j])
            if kind == ERISE:
                Xc, ok = fk(qm, Xc, geo, 1e-13, 30)
                M, C, G = terms(qm, v, Xc, geo, cd)
                l1 = gains[0:4]
                tau += M @ (qddref[k] + l1 * ed) + C @ (qdref[k] + l1 * e) + G
        finite = True
        for j in range(4):
            if not np.isfinite(tau[j]):
                finite = False
        rq[k] = q; rqd[k] = qd; rqm[k] = qm; rv[k] = v; rX[k] = X; rtc[k] = tau
        if not ok:
            return rq, rqd, rqm, rv, rX, rtc, rta, sat, 4, k
        if not finite:
            return rq, rqd, rqm, rv, rX, rtc, rta, sat, 1, k
        for j in range(4):
            if abs(tau[j]) > gear * limit:
                sat[k, j] = True
                tau_app[j] = gear * limit if tau[j] > 0 else -gear * limit
            else:
                tau_app[j] = tau[j]
        rta[k] = tau_app
        err = 0.0
        for j in range(4):
            err = max(err, abs(qref[k, j] - q[j]))
        if not err <= max_error:
            return rq, rqd, rqm, rv, rX, rtc, rta, sat, 2, k
        if k + 1 < n:
            q, qd, X, ok = rk4_steps(q, qd, X, tau_app, h, nsub, geo, plant_dyn[plant_idx[k]], fric)
            if not ok:
                return rq, rqd, rqm, rv, rX, rtc, rta, sat, 3, k
    return rq, rqd, rqm, rv, rX, rtc, rta, sat, 0, n - 1
