"""Closed-form T3KR dynamics with point-mass forearms: the Codourey model and the exact model.

A forearm rod of mass m_f without axial inertia is dynamically equivalent to three point
masses on its axis: ``a·m_f`` at each end and ``(1 − 2a)·m_f`` at its middle, whenever
``2a·(l/2)² = I/m_f`` (its inertia about the centre). Two cases matter:

* ``a = 1/2`` (no middle mass) is the paper's assumption 2 — the **Codourey** model
  (equations 1–4), exact for a dumbbell forearm;
* ``a = 1/6`` (2/3 of the mass in the middle) is exact for the **uniform rod**
  (I = m_f l²/12): the exact closed-chain dynamics in closed form.

With the end masses lumped into the elbow (``I_arm``, ``m_req``) and the nacelle
(``m_tp``, ``i_tp``) exactly as in the paper, and ``J_M,i = ½(J_B,i + J_C,i)`` the
Jacobian of chain ``i``'s rod middle:

    M = I_arm·Id + Jᵀ M_tp J + m_M Σ J_M,iᵀ J_M,i
    C = Jᵀ M_tp J̇ + m_M Σ J_M,iᵀ J̇_M,i                 (Ṁ − 2C skew)
    G = g·m_req·cos q + Jᵀ M_tp g ẑ + m_M g Σ J_M,iᵀ ẑ

Joint side, SI units; ``I_arm`` includes the reflected rotor N²·I_act.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ..errors import ParameterError
from ..kinematics import T3KRKinematics
from ..params import T3KRParams
from .base import Dynamics

__all__ = ["ClosedFormDynamics", "CodoureyDynamics"]

_SPLIT = {"rod": 1.0 / 6.0, "dumbbell": 0.5}


class ClosedFormDynamics(Dynamics):
    """Exact T3KR dynamics in closed form (forearms as their equivalent point masses).

    Equal to the Pinocchio model (``robot.dynamics("exact")``) to rounding for the
    forearm model of ``params`` (tested), and several times faster.

    Args:
        params: Robot parameters.
        payload: Point mass [kg] at the TCP.
        arm_inertia_error: Relative error on I_arm (the model uses ``I_arm·(1 + error)``,
            I_arm being the paper's N²·I_act + I_r + L²m_f/2).
        end_fraction: Fraction ``a`` of m_f at each forearm end; ``None`` takes the value
            that is exact for ``params.forearm_model`` (1/6 rod, 1/2 dumbbell).
    """

    name = "exact"

    def __init__(self, params: T3KRParams, payload: float = 0.0, arm_inertia_error: float = 0.0, end_fraction=None):
        if not (np.isfinite(payload) and payload >= 0):
            raise ParameterError(f"payload = {payload!r} kg; expected a finite mass >= 0")
        if not np.isfinite(arm_inertia_error) or arm_inertia_error <= -1:
            raise ParameterError(f"arm_inertia_error = {arm_inertia_error!r}; expected a finite number > -1")
        a = _SPLIT[params.forearm_model] if end_fraction is None else float(end_fraction)
        if not 0.0 <= a <= 0.5:
            raise ParameterError(f"end_fraction = {end_fraction!r}; expected 0 <= a <= 0.5")
        self.params = params
        self.payload = float(payload)
        self.arm_inertia_error = float(arm_inertia_error)
        self.end_fraction = a
        self.kin = T3KRKinematics(params)
        p = params
        mf, L = p.forearm_mass, p.rear_arm_length
        m_tp = p.nacelle_mass + 4 * a * mf + self.payload
        i_tp = (2 * p.plate_mass + 4 * a * mf) * (0.5 * p.psi_link_length) ** 2 + p.psi_link_inertia
        self.Mtp = np.array([m_tp, m_tp, m_tp, i_tp])
        self.m_mid = (1.0 - 2.0 * a) * mf
        # the inertia error is relative to the paper's I_arm, whichever split is used
        self.i_arm = p.reflected_rotor_inertia + p.rear_arm_inertia + L * L * a * mf + self.arm_inertia_error * p.i_arm
        self._g = p.gravity
        self._gm_req = p.gravity * (p.rear_arm_mass * p.rear_arm_com + L * a * mf)
        self._gm_tp = p.gravity * m_tp
        self.dyn = _kernels.dynamics_vector(self.Mtp, self.m_mid, self.i_arm, self._g, self._gm_req, self._gm_tp)

    @property
    def n(self) -> int:
        return 4

    def _args(self, payload: float) -> tuple:
        """Constructor arguments of this model with another payload."""
        return (self.params, payload, self.arm_inertia_error, self.end_fraction)

    def __reduce__(self):
        return (type(self), self._args(self.payload))

    def with_payload(self, payload: float) -> "ClosedFormDynamics":
        return type(self)(*self._args(float(payload)))

    def _pose(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (4,):
            raise ParameterError(f"closed-form dynamics take one configuration q of shape (4,), got shape {q.shape}")
        return q, self.kin.forward_kinematics(q)

    # ---- interface ------------------------------------------------------------------------
    def mass_and_bias(self, q, qd, X=None):
        """``(M, C q̇ + G)``; ``X`` [m, rad] skips forward kinematics when the pose is known."""
        if X is None:
            q, X = self._pose(q)
        return _kernels.mass_and_bias(q, np.asarray(qd, dtype=float), np.asarray(X, dtype=float), self.kin.geo, self.dyn)

    def terms(self, q, qd):
        q, X = self._pose(q)
        return _kernels.terms(q, np.asarray(qd, dtype=float), X, self.kin.geo, self.dyn)

    def gravity(self, q):
        q, X = self._pose(q)
        return _kernels.mass_and_bias(q, np.zeros(4), X, self.kin.geo, self.dyn)[1]

    def inverse_dynamics(self, q, qd, qdd, X=None):
        """Joint torque [N·m]; ``q`` may be a batch ``(n, 4)`` (compiled loop), ``X`` an optional known pose."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 2:
            qd, qdd = np.asarray(qd, dtype=float), np.asarray(qdd, dtype=float)
            if X is None:
                out = _kernels.inverse_dynamics_batch(q, qd, qdd, self.kin.forward_kinematics(q[0]), self.kin.geo, self.dyn)
                if np.isnan(out).any():
                    k = int(np.argwhere(np.isnan(out))[0, 0])
                    self.kin.forward_kinematics(q[k])  # raises the WorkspaceError naming q
                return out
            out = np.empty_like(q)
            for k in range(q.shape[0]):
                out[k] = self.inverse_dynamics(q[k], qd[k], qdd[k], X[k])
            return out
        M, h = self.mass_and_bias(q, qd, X)
        return M @ np.asarray(qdd, dtype=float) + h


class CodoureyDynamics(ClosedFormDynamics):
    """The paper's simplified model (equations 1–4): half of each forearm's mass at each end, no forearm inertia.

    Args:
        params: Robot parameters.
        payload: Point mass [kg] at the TCP (adds to ``m_tp``, not to ``i_tp``).
        arm_inertia_error: Relative error on I_arm (the model uses ``I_arm·(1 + error)``).
    """

    name = "codourey"

    def __init__(self, params: T3KRParams, payload: float = 0.0, arm_inertia_error: float = 0.0):
        super().__init__(params, payload, arm_inertia_error, end_fraction=0.5)

    def _args(self, payload: float) -> tuple:
        return (self.params, payload, self.arm_inertia_error)
