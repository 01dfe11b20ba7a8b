"""PD (eq. 9) and PD with computed feedforward, FFPD (eq. 12)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.control.base import CompiledLaw, LawController, ModelBasedController, ModelPoint, dof_count, gain
from t3kr_pin.interfaces import Dynamics

__all__ = ["PD", "FFPD", "PDGains", "pd_step", "ffpd_step"]


class PDGains(NamedTuple):
    """``kp`` [N·m/rad] and ``kd`` [N·m·s/rad] diagonals (n,), and the feedback ``scale``."""

    kp: np.ndarray
    kd: np.ndarray
    scale: float


@njit(cache=True, error_model="numpy", _nrt=False)
def pd_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """``τ = scale·(Kp e + Kd ė)`` (eq. 9); no state, no model."""
    for j in range(tau.size):
        tau[j] = g.scale * (g.kp[j] * e[j] + g.kd[j] * ed[j])


@njit(cache=True, error_model="numpy", _nrt=False)
def ffpd_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """``τ = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + scale·(Kp e + Kd ė)`` (eq. 12); model at the desired state."""
    n = tau.size
    for j in range(n):
        ff = G[j]
        for c in range(n):
            ff += M[j, c] * qdd_des[c] + C[j, c] * qd_des[c]
        tau[j] = ff + g.scale * (g.kp[j] * e[j] + g.kd[j] * ed[j])


class PD(LawController):
    """``τ = Kp e + Kd ė`` (eq. 9).

    Args:
        kp: Proportional gain [N·m/rad] (scalar or per joint); default Table 2's FFPD value.
        kd: Derivative gain [N·m·s/rad]; default Table 2's FFPD value.
        feedback_scale: Factor on the feedback torque (see :class:`~t3kr_pin.control.base.Controller`).
        dof: Number of actuated joints (4 for the T3KR; a loaded chain's ``n``).
    """

    name = "pd"
    law = CompiledLaw(pd_step)

    def __init__(self, kp=2863.0, kd=22.0, feedback_scale=1.0, dof=4):
        n = dof_count("PD", dof)
        self._g_kp = gain("PD", "kp", kp, n=n)
        self._g_kd = gain("PD", "kd", kd, n=n)
        self._set_scale("PD", feedback_scale)

    def law_gains(self) -> PDGains:
        return PDGains(self._g_kp, self._g_kd, self.scale)


class FFPD(ModelBasedController):
    """``τ = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + Kp e + Kd ė`` (eq. 12): the model on the desired trajectory.

    Args:
        model: Dynamics model (evaluated on the desired trajectory only).
        kp: [N·m/rad], default 2863 (Table 2). kd: [N·m·s/rad], default 22 (Table 2).
        feedback_scale: Factor on the feedback torque (see :class:`~t3kr_pin.control.base.Controller`).
    """

    name = "ffpd"
    law = CompiledLaw(ffpd_step, model_point=ModelPoint.DESIRED)

    def __init__(self, model: Dynamics, kp=2863.0, kd=22.0, feedback_scale=1.0):
        super().__init__(model)
        self._g_kp = gain("FFPD", "kp", kp, n=model.n)
        self._g_kd = gain("FFPD", "kd", kd, n=model.n)
        self._set_scale("FFPD", feedback_scale)

    def law_gains(self) -> PDGains:
        return PDGains(self._g_kp, self._g_kd, self.scale)
