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

``m = m_tp + payload`` and ``r_M,i`` the middle of chain ``i``'s rod. A test holds it against
Pinocchio's closed-chain model on random states.
"""

from __future__ import annotations

import casadi as ca

from .closed_form import ClosedFormDynamics

__all__ = ["tcp_inverse_dynamics"]


def tcp_inverse_dynamics(model: ClosedFormDynamics) -> ca.Function:
    """CasADi function ``(X, Xd, Xdd, payload) -> (tau, q, qd, qdd, c)`` of the closed-form model.

    Args:
        model: The closed-form model (its geometry, mass constants and I_arm error are used;
            its payload is not: the payload [kg] is an input of the function).

    Returns:
        A ``casadi.Function`` of ``X`` (4,) [m, rad], ``Xd`` (4,) [m/s, rad/s], ``Xdd`` (4,)
        [m/s², rad/s²] (base frame) and ``payload`` [kg], giving the joint torques ``tau``
        (4,) [N·m, joint side], the actuated angles ``q``, rates ``qd`` and accelerations
        ``qdd`` (4,) [rad, rad/s, rad/s²] and each chain's ``c`` (4,), the cosine inside the
        inverse kinematics: the pose is reachable with the serial margin ``μ`` where
        ``|c_i| ≤ 1 − μ``.
    """
    geo, mm = model.kin.geometry, model.mass_model
    X, Xd, Xdd = ca.SX.sym("X", 4), ca.SX.sym("Xd", 4), ca.SX.sym("Xdd", 4)
    payload = ca.SX.sym("payload")
    L, l = geo.L, geo.l
    ang = geo.psi0 + X[3]
    d = ca.vertcat(ca.cos(ang), ca.sin(ang), 0)
    z = ca.DM([0.0, 0.0, 1.0])
    q, c, middles = [], [], []
    for i in range(4):
        e = ca.DM(geo.e[i].tolist())
        D = X[:3] + geo.side_half[i] * d + ca.DM(geo.offset_minus_A[i].tolist())
        de = D[0] * e[0] + D[1] * e[1]
        rho = ca.sqrt(de**2 + D[2] ** 2)
        ci = (L * L + ca.sumsqr(D) - l * l) / (2.0 * L * rho)
        qi = ca.atan2(D[2], de) + ca.acos(ci)
        q.append(qi)
        c.append(ci)
        # the rod middle, up to a constant: ½ (elbow B_i + attachment C_i)
        middles.append(0.5 * (L * (ca.cos(qi) * e + ca.sin(qi) * z) + X[:3] + geo.side_half[i] * d))
    q, c = ca.vertcat(*q), ca.vertcat(*c)
    Jq = ca.jacobian(q, X)
    qd = Jq @ Xd
    qdd = Jq @ Xdd + ca.jacobian(qd, X) @ Xd
    m = mm.m_tp + payload
    F = ca.vertcat(m * Xdd[0], m * Xdd[1], m * (Xdd[2] + mm.g), mm.i_tp * Xdd[3])
    if mm.m_mid != 0.0:
        for r in middles:
            Jr = ca.jacobian(r, X)
            rd = Jr @ Xd
            rdd = Jr @ Xdd + ca.jacobian(rd, X) @ Xd
            F += mm.m_mid * (Jr.T @ (rdd + mm.g * z))
    tau = mm.i_arm * qdd + mm.gm_req * ca.cos(q) + ca.solve(Jq.T, F)
    return ca.Function(
        "t3kr_tcp_inverse_dynamics", [X, Xd, Xdd, payload], [tau, q, qd, qdd, c],
        ["X", "Xd", "Xdd", "payload"], ["tau", "q", "qd", "qdd", "c"],
    )
