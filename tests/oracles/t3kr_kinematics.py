"""NumPy reference routes of the T3KR's kinematics, kept for the tests only.

They differentiate the loop equations in other ways than the library's hot paths (the compiled
:meth:`~t3kr_pin.t3kr.kinematics.T3KRKinematics.joint_path` and ``acceleration_bias``), so the
tests can hold one against the other. ``kin`` is a :class:`~t3kr_pin.t3kr.kinematics.T3KRKinematics`.
"""

import numpy as np

_Z = np.array([0.0, 0.0, 1.0])


def joint_motion(kin, q, X, Xd, Xdd):
    """``(q̇, q̈, J)`` of a batch of poses moving with ``Ẋ``, ``Ẍ`` [m/s, m/s²; rad/s, rad/s²].

    The loop equations solved directly, without forming ``J⁻¹``: row ``i`` of
    ``A_X Ẋ = diag(b) q̇`` gives ``q̇_i = (A_X Ẋ)_i / b_i``, and its time derivative
    ``A_X Ẍ = diag(b) q̈ + r(q, q̇, Ẋ)`` gives ``q̈_i = (A_X Ẍ − r)_i / b_i`` (``r`` the
    right-hand side of :meth:`acceleration_bias`). ``J`` (..., 4, 4) is returned too. Equal to
    ``J⁻¹ Ẋ`` and ``J⁻¹ (Ẍ − J̇ q̇)`` to rounding (tested). Any batch shape; for an (n, 4) path
    the planner uses the compiled :meth:`joint_path`, which this route checks in the tests.

    Args:
        q: Actuated angles (…, 4) [rad] of the poses ``X`` (…, 4) [m, rad].
        Xd, Xdd: Pose rates and accelerations (…, 4).
    """
    q, X = kin._array(q, "q", "joint_motion"), kin._array(X, "X", "joint_motion")
    Xd, Xdd = kin._array(Xd, "Xd", "joint_motion"), kin._array(Xdd, "Xdd", "joint_motion")
    AX, b, w, dp, bprime = kin._velocity_matrices(q, X)
    qd = np.einsum("...ij,...j->...i", AX, Xd) / b
    psid = Xd[..., 3]
    d = kin.link_direction(X[..., 3])
    Cd = Xd[..., None, :3] + (kin.side * kin._half)[:, None] * (psid[..., None, None] * dp[..., None, :])
    wd = Cd - bprime * qd[..., None]
    bsecond = kin._L * (-np.cos(q)[..., None] * kin.e - np.sin(q)[..., None] * _Z)
    rhs = (
        -np.einsum("...ij,...ij->...i", wd, wd)
        + kin.side * kin._half * psid[..., None] ** 2 * np.einsum("...ij,...j->...i", w, d)
        + qd**2 * np.einsum("...ij,...ij->...i", w, bsecond)
    )
    qdd = (np.einsum("...ij,...j->...i", AX, Xdd) - rhs) / b
    return qd, qdd, np.linalg.solve(AX, b[..., None, :] * np.eye(4))


def jacobian_derivative(kin, q, qd, X):
    """``(J, J̇)``: the Jacobian and its time derivative along ``q̇`` [rad/s] at the pose ``X``, each ``(..., 4, 4)``
    (``J̇`` in units of ``J`` per second), by differentiating the loop equations; ``J̇ q̇`` equals
    :meth:`~t3kr_pin.t3kr.kinematics.T3KRKinematics.acceleration_bias`."""
    AX, b, w, dp, bprime = kin._velocity_matrices(q, X)
    qd = np.asarray(qd, dtype=float)
    J = np.linalg.solve(AX, b[..., None, :] * np.eye(4))
    Xd = np.einsum("...ij,...j->...i", J, qd)
    psid = Xd[..., 3]
    d = kin.link_direction(np.asarray(X, dtype=float)[..., 3])
    sh = kin.side * kin._half
    Cd = Xd[..., None, :3] + sh[:, None] * (psid[..., None, None] * dp[..., None, :])
    wd = Cd - bprime * qd[..., None]
    qa = np.asarray(q, dtype=float)
    bsecond = kin._L * (-np.cos(qa)[..., None] * kin.e - np.sin(qa)[..., None] * _Z)
    AXd = np.concatenate(
        [
            wd,
            (sh * (np.einsum("...ij,...j->...i", wd, dp) - psid[..., None] * np.einsum("...ij,...j->...i", w, d)))[..., None],
        ],
        axis=-1,
    )
    bd = np.einsum("...ij,...ij->...i", wd, bprime) + np.einsum("...ij,...ij->...i", w, bsecond) * qd
    Jd = np.linalg.solve(AX, bd[..., None, :] * np.eye(4) - AXd @ J)
    return J, Jd
