"""The closed-form T3KR dynamics as a CasADi function of the TCP motion (for optimal control).

The wheel has no ``pinocchio.casadi``, so the model of :mod:`.closed_form` is written here
in CasADi symbolics, in the coordinates an optimal-control problem over the TCP path wants:
the pose ``X = (x, y, z, ψ)`` [m, rad] and its rates. Each chain's angle comes from the
closed-form inverse kinematics (elbow out),

    q_i = atan2(D_z, D·e_i) + acos(c_i),   c_i = (L² + |D|² − l²) / (2 L ρ_i),

so ``q̇ = J_q Ẋ`` and ``q̈ = J_q Ẍ + (∂(J_q Ẋ)/∂X) Ẋ`` follow by automatic differentiation
(``J_q = ∂q/∂X`` is the inverse of the robot's Jacobian ``J``). The torque follows from
virtual work with the same lumped masses as :class:`~.closed_form.ClosedFormDynamics`:

    τ = I_arm q̈ + g·m_req cos q + J_q⁻ᵀ F_X,
    F_X = [m (ẍ, ÿ, z̈ + g), i_tp ψ̈] + m_M Σ (∂r_M,i/∂X)ᵀ (r̈_M,i + g ẑ),

``m = m_tp + payload`` and ``r_M,i`` the middle of chain ``i``'s rod. The tests hold both forms
against Pinocchio's closed-chain model on random states.

That explicit form (kept as a test oracle, ``tests/oracles/t3kr_symbolic.py``) nests automatic
differentiation (the IK's second derivatives, then the optimiser's Hessian through them) and
costs IPOPT ~0.25 s per Hessian on a cycle. :func:`loop_form`, the planner's, is the same model with the joint motion and the loop multipliers as
unknowns, where every equation is a low-degree expression: the loop closure
``Φ_i = |w_i|² − l² = 0`` (``w_i = C_i − B_i`` the rod) with its first and second time
derivatives, and the equations of motion of the tree with the loops cut,

    Q_q = τ + Φ_qᵀ λ,   Q_X = Φ_Xᵀ λ,

``Q`` the inertial and gravity forces of the lumped masses in tree coordinates ``(q, X)``.
"""


from __future__ import annotations

import casadi as ca

from t3kr_pin.t3kr.closed_form import ClosedFormDynamics

__all__ = ["loop_form"]


def loop_form(model: ClosedFormDynamics) -> ca.Function:
    """CasADi function of the closed-form model in loop-closure form (see the module docstring).

    Inputs: ``X, Xd, Xdd`` (4,) [m, rad; m/s, rad/s; m/s², rad/s²] the pose and its rates,
    ``q, qd, qdd`` (4,) [rad, rad/s, rad/s²] the actuated joints, ``lam`` (4,) [N/m] the
    loop multipliers and ``payload`` [kg].

    Outputs: ``closure`` (12,): the position, velocity and acceleration loop residuals
    ``Φ, Φ̇, Φ̈`` [m², m²/s, m²/s²] (zero when the joint motion is the pose's); ``balance``
    (4,) [N, N·m] the residual ``Φ_Xᵀ λ − Q_X`` (zero when ``λ`` balances the platform);
    ``tau`` (4,) [N·m] the joint torques ``Q_q − Φ_qᵀ λ``; ``serial`` (4,) ``−w_i·b′_i / (L l)``,
    the sine of the elbow's angle to the serial singularity (signed: positive on the
    elbow-out branch that :meth:`~t3kr_pin.t3kr.kinematics.T3KRKinematics.inverse_kinematics`
    takes); ``lam_exact`` (4,) the multipliers that balance the platform for these inputs.
    """
    geo, mm = model.kin.geometry, model.mass_model
    X, Xd, Xdd = ca.SX.sym("X", 4), ca.SX.sym("Xd", 4), ca.SX.sym("Xdd", 4)
    q, qd, qdd, lam = ca.SX.sym("q", 4), ca.SX.sym("qd", 4), ca.SX.sym("qdd", 4), ca.SX.sym("lam", 4)
    payload = ca.SX.sym("payload")
    L, l = geo.L, geo.l
    ang = geo.psi0 + X[3]
    d = ca.vertcat(ca.cos(ang), ca.sin(ang), 0)
    dp = ca.vertcat(-ca.sin(ang), ca.cos(ang), 0)
    z = ca.DM([0.0, 0.0, 1.0])
    psid, psidd = Xd[3], Xdd[3]
    m = mm.m_tp + payload
    Q_X = ca.vertcat(m * Xdd[0], m * Xdd[1], m * (Xdd[2] + mm.g), mm.i_tp * psidd)
    Q_q = mm.i_arm * qdd + mm.gm_req * ca.cos(q)
    phi, phid, phidd, phi_q, phi_X, serial = [], [], [], [], [], []
    Q_q_mid = []
    for i in range(4):
        e = ca.DM(geo.e[i].tolist())
        sh = float(geo.side_half[i])
        c, s_ = ca.cos(q[i]), ca.sin(q[i])
        bp = L * (-s_ * e + c * z)  # dB_i/dq_i
        bpp = L * (-c * e - s_ * z)
        w = X[:3] + sh * d + ca.DM(geo.offset_minus_A[i].tolist()) - L * (c * e + s_ * z)
        wd = Xd[:3] + sh * dp * psid - bp * qd[i]
        wdd = Xdd[:3] + sh * (dp * psidd - d * psid**2) - bp * qdd[i] - bpp * qd[i] ** 2
        phi.append(ca.dot(w, w) - l * l)
        phid.append(2 * ca.dot(w, wd))
        phidd.append(2 * (ca.dot(w, wdd) + ca.dot(wd, wd)))
        phi_q.append(-2 * ca.dot(w, bp))
        phi_X.append(ca.horzcat(2 * w.T, 2 * sh * ca.dot(w, dp)))
        serial.append(-ca.dot(w, bp) / (L * l))
        if mm.m_mid != 0.0:
            # rod middle r = ½ (B_i + C_i): its inertial + weight force, split by virtual work
            rdd = 0.5 * (bp * qdd[i] + bpp * qd[i] ** 2 + Xdd[:3] + sh * (dp * psidd - d * psid**2))
            f = mm.m_mid * (rdd + mm.g * z)
            Q_X += ca.vertcat(0.5 * f, 0.5 * sh * ca.dot(dp, f))
            Q_q_mid.append(0.5 * ca.dot(bp, f))
        else:
            Q_q_mid.append(0)
    Q_q += ca.vertcat(*Q_q_mid)
    phi_q, phi_X = ca.vertcat(*phi_q), ca.vertcat(*phi_X)
    closure = ca.vertcat(*phi, *phid, *phidd)
    balance = phi_X.T @ lam - Q_X
    tau = Q_q - phi_q * lam
    lam_exact = ca.solve(phi_X.T, Q_X)
    return ca.Function(
        "t3kr_loop_form", [X, Xd, Xdd, q, qd, qdd, lam, payload], [closure, balance, tau, ca.vertcat(*serial), lam_exact],
        ["X", "Xd", "Xdd", "q", "qd", "qdd", "lam", "payload"], ["closure", "balance", "tau", "serial", "lam_exact"],
    )
