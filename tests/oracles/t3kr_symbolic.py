"""The explicit CasADi form of the T3KR's closed-form dynamics in TCP coordinates, kept for the tests only.

The library's planner uses :func:`t3kr_pin.t3kr.symbolic.loop_form`; this nests automatic differentiation
through the closed-form inverse kinematics instead (see that module's docstring), an independent route
to the same torques.
"""

from __future__ import annotations

import casadi as ca

from t3kr_pin.t3kr.closed_form import ClosedFormDynamics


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
