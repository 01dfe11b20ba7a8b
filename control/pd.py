"""PD (eq. 9) and PD with computed feedforward, FFPD (eq. 12)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.control.base import (
    FEEDBACK_SCALE,
    CompiledLaw,
    GainSpec,
    LawController,
    ModelBasedController,
    ModelPoint,
    dof_count,
    resolve_gains,
)
from t3kr_pin.interfaces import Dynamics

__all__ = ["PD", "FFPD", "PDGains", "pd_step", "ffpd_step"]

#: FFPD's gains (Table 2); PD takes the same values (the paper has no plain PD).
FFPD_GAINS = (
    GainSpec.around("kp", "N·m/rad", 2863.0, table2=2863.0, doc="proportional gain"),
    GainSpec.around("kd", "N·m·s/rad", 22.0, table2=22.0, doc="derivative gain"),
    FEEDBACK_SCALE,
)
PD_GAINS = (
    GainSpec.around("kp", "N·m/rad", 2863.0, doc="proportional gain; assumed: FFPD's Table 2 value (the paper has no plain PD)"),
    GainSpec.around("kd", "N·m·s/rad", 22.0, doc="derivative gain; assumed: FFPD's Table 2 value"),
    FEEDBACK_SCALE,
)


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
        kp: Proportional gain [N·m/rad] (scalar or per joint); ``None``: the declared default (:data:`PD_GAINS`).
        kd: Derivative gain [N·m·s/rad]; ``None``: the declared default.
        feedback_scale: Factor on the feedback torque (see :class:`~t3kr_pin.control.base.Controller`).
        dof: Number of actuated joints (required: the law has no model to take it from; a robot's or
            a loaded chain's ``n``).
    """

    name = "pd"
    law = CompiledLaw(pd_step)
    GAINS = PD_GAINS

    @classmethod
    def scaled_gains(cls, inertia: float, bandwidth: float) -> dict:
        """A critically damped joint of ``inertia`` [kg·m²] at ``bandwidth`` [rad/s]: ``kp = m ω²``, ``kd = 2 m ω``."""
        return {"kp": inertia * bandwidth**2, "kd": 2.0 * inertia * bandwidth, "feedback_scale": 1.0}

    def __init__(self, kp=None, kd=None, feedback_scale=None, *, dof):
        g = resolve_gains("PD", self.GAINS, dict(kp=kp, kd=kd, feedback_scale=feedback_scale), dof_count("PD", dof))
        self._g_kp, self._g_kd, self.scale = g["kp"], g["kd"], g["feedback_scale"]

    def law_gains(self) -> PDGains:
        return PDGains(self._g_kp, self._g_kd, self.scale)


class FFPD(ModelBasedController):
    """``τ = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + Kp e + Kd ė`` (eq. 12): the model on the desired trajectory.

    Args:
        model: Dynamics model (evaluated on the desired trajectory only); it gives the joint count.
        kp: [N·m/rad]; ``None``: 2863 (Table 2). kd: [N·m·s/rad]; ``None``: 22 (Table 2).
        feedback_scale: Factor on the feedback torque (see :class:`~t3kr_pin.control.base.Controller`).
    """

    name = "ffpd"
    law = CompiledLaw(ffpd_step, model_point=ModelPoint.DESIRED)
    GAINS = FFPD_GAINS

    scaled_gains = PD.scaled_gains

    def __init__(self, model: Dynamics, kp=None, kd=None, feedback_scale=None):
        super().__init__(model)
        g = resolve_gains("FFPD", self.GAINS, dict(kp=kp, kd=kd, feedback_scale=feedback_scale), model.n)
        self._g_kp, self._g_kd, self.scale = g["kp"], g["kd"], g["feedback_scale"]

    def law_gains(self) -> PDGains:
        return PDGains(self._g_kp, self._g_kd, self.scale)
