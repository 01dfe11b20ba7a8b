"""The simplified dynamic model of the paper (Codourey 1998), equations 1–4.

    M(q)   = I_arm·Id + Jᵀ M_tp J
    C q̇    = Jᵀ M_tp J̇ q̇                  (C = Jᵀ M_tp J̇, so Ṁ − 2C is skew)
    G(q)   = g·m_req·cos(q) + Jᵀ M_tp [0, 0, g, 0]ᵀ

with ``M_tp = diag(m_tp, m_tp, m_tp, i_tp)``, ``m_tp = m_n + 4·m_f/2 + payload`` and
``I_arm = N²·I_act + I_r + L²·m_f/2`` (joint side; the paper's formula is N = 1). The
forearm's inertia is neglected and its mass split half to the elbow, half to the nacelle
(assumptions 1–2). Every function accepts batches ``q`` of shape ``(..., 4)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..kinematics import T3KRKinematics
from ..params import T3KRParams
from .base import Dynamics

__all__ = ["CodoureyDynamics"]


class CodoureyDynamics(Dynamics):
    """Codourey model of the T3KR in actuated coordinates.

    Args:
        params: Robot parameters.
        payload: Point mass [kg] at the TCP (adds to ``m_tp``, not to ``i_tp``).
        arm_inertia_error: Relative error on I_arm (the model uses ``I_arm·(1 + error)``).
    """

    name = "codourey"

    def __init__(self, params: T3KRParams, payload: float = 0.0, arm_inertia_error: float = 0.0):
        if not (np.isfinite(payload) and payload >= 0):
            raise ParameterError(f"payload = {payload!r} kg; expected a finite mass >= 0")
        if not np.isfinite(arm_inertia_error) or arm_inertia_error <= -1:
            raise ParameterError(f"arm_inertia_error = {arm_inertia_error!r}; expected a finite number > -1")
        self.params = params
        self.payload = float(payload)
        self.arm_inertia_error = float(arm_inertia_error)
        self.kin = T3KRKinematics(params)
        m_tp = params.m_tp + self.payload
        self.Mtp = np.array([m_tp, m_tp, m_tp, params.i_tp])
        self.i_arm = params.i_arm * (1.0 + self.arm_inertia_error)
        self._g = params.gravity
        self._gm_req = params.gravity * params.m_req
        self._gm_tp = params.gravity * m_tp

    @property
    def n(self) -> int:
        return 4

    def __reduce__(self):
        return (CodoureyDynamics, (self.params, self.payload, self.arm_inertia_error))

    def with_payload(self, payload: float) -> "CodoureyDynamics":
        return CodoureyDynamics(self.params, payload, self.arm_inertia_error)

    def _pose(self, q):
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return q, self.kin.forward_kinematics(q)
        return q, self.kin.forward_kinematics_batch(q.reshape(-1, 4)).reshape(q.shape)

    def _mass(self, J):
        M = np.einsum("...ki,k,...kj->...ij", J, self.Mtp, J)
        M[..., np.arange(4), np.arange(4)] += self.i_arm
        return M

    def _gravity(self, q, J):
        return self._gm_req * np.cos(q) + self._gm_tp * J[..., 2, :]

    def mass_and_bias(self, q, qd, X=None):
        """``(M, C q̇ + G)``; ``X`` [m, rad] skips forward kinematics when the pose is known."""
        if X is None:
            q, X = self._pose(q)
        qd = np.asarray(qd, dtype=float)
        if q.ndim == 1:  # fast path for one configuration
            J, Jdqd = self.kin.velocity_terms(q, qd, X)
            MJ = self.Mtp[:, None] * J
            M = J.T @ MJ
            M[np.diag_indices(4)] += self.i_arm
            h = MJ.T @ Jdqd + self._gm_req * np.cos(q) + self._gm_tp * J[2]
            return M, h
        J, Jd = self.kin.jacobian_derivative(q, qd, X)
        Jdqd = np.einsum("...ij,...j->...i", Jd, qd)
        h = np.einsum("...ki,...k->...i", J, self.Mtp * Jdqd) + self._gravity(q, J)
        return self._mass(J), h

    def terms(self, q, qd):
        q, X = self._pose(q)
        J, Jd = self.kin.jacobian_derivative(q, qd, X)
        C = np.einsum("...ki,k,...kj->...ij", J, self.Mtp, Jd)
        return self._mass(J), C, self._gravity(q, J)

    def gravity(self, q):
        q, X = self._pose(q)
        return self._gravity(q, self.kin.jacobian(q, X))

    def inverse_dynamics(self, q, qd, qdd, X=None):
        """Joint torque [N·m]; batched over leading axes; ``X`` optional known pose."""
        M, h = self.mass_and_bias(q, qd, X)
        return np.einsum("...ij,...j->...i", M, np.asarray(qdd, dtype=float)) + h
