"""PD plus compensation, PD+ (eq. 10), and computed torque."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.control.base import FEEDBACK_SCALE, CompiledLaw, GainSpec, ModelBasedController, ModelPoint, resolve_gains
from t3kr_pin.control.pd import PD, PDGains
from t3kr_pin.interfaces import Dynamics

__all__ = ["PDPlus", "ComputedTorque", "PDPlusGains", "pdplus_step", "ct_step"]


class PDPlusGains(NamedTuple):
    """``kp`` [N·m/rad], ``kd`` [N·m·s/rad], ``alpha = kp/kd`` [1/s] diagonals (n,), and the feedback ``scale``."""

    kp: np.ndarray
    kd: np.ndarray
    alpha: np.ndarray
    scale: float


@njit(cache=True, error_model="numpy", _nrt=False)
def pdplus_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """``τ = M(q)(q̈_d + α ė) + C(q, q̇)(q̇_d + α e) + G(q) + scale·(Kp e + Kd ė)`` (eq. 10)."""
    n = tau.size
    for j in range(n):
        s = G[j]
        for c in range(n):
            s += M[j, c] * (qdd_des[c] + g.alpha[c] * ed[c]) + C[j, c] * (qd_des[c] + g.alpha[c] * e[c])
        tau[j] = s + g.scale * (g.kp[j] * e[j] + g.kd[j] * ed[j])


@njit(cache=True, error_model="numpy", _nrt=False)
def ct_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """``τ = M(q)(q̈_d + Kd ė + Kp e) + C(q, q̇) q̇ + G(q)`` with acceleration gains (no scale)."""
    n = tau.size
    for j in range(n):
        s = G[j]
        for c in range(n):
            s += M[j, c] * (qdd_des[c] + g.kd[c] * ed[c] + g.kp[c] * e[c]) + C[j, c] * qd_meas[c]
        tau[j] = s


class PDPlus(ModelBasedController):
    """Slotine–Li PD+ (eq. 10): ``τ = M(q)(q̈_d + α ė) + C(q, q̇)(q̇_d + α e) + G(q) + Kp e + Kd ė``, ``α = Kd⁻¹ Kp``.

    Args:
        model: Dynamics model, evaluated at the measured state; it gives the joint count.
        kp: [N·m/rad]; ``None``: 3300 = (Ks + 1)·Λ1 of ERISE+ (Table 2), the paper's tuning step (ii).
        kd: [N·m·s/rad], > 0; ``None``: 22 = Ks + 1.
        feedback_scale: Factor on the PD torque ``Kp e + Kd ė`` (α = Kd⁻¹Kp is unchanged).
    """

    name = "pd+"
    law = CompiledLaw(pdplus_step, model_point=ModelPoint.MEASURED)
    GAINS = (
        GainSpec.around("kp", "N·m/rad", 3300.0, doc="assumed: (Ks + 1)·Λ1 of ERISE+'s Table 2 gains, the paper's tuning step (ii)"),
        GainSpec.around("kd", "N·m·s/rad", 22.0, positive=True, doc="assumed: Ks + 1 of ERISE+'s Table 2 gains"),
        FEEDBACK_SCALE,
    )

    scaled_gains = PD.scaled_gains

    def __init__(self, model: Dynamics, kp=None, kd=None, feedback_scale=None):
        super().__init__(model)
        g = resolve_gains("PD+", self.GAINS, dict(kp=kp, kd=kd, feedback_scale=feedback_scale), model.n)
        self._g_kp, self._g_kd, self.scale = g["kp"], g["kd"], g["feedback_scale"]

    def law_gains(self) -> PDPlusGains:
        return PDPlusGains(self._g_kp, self._g_kd, self._g_kp / self._g_kd, self.scale)


class ComputedTorque(ModelBasedController):
    """Computed torque: ``τ = M(q)(q̈_d + Kd ė + Kp e) + C(q, q̇) q̇ + G(q)``.

    Args:
        model: Dynamics model, evaluated at the measured state; it gives the joint count.
        kp: [1/s²]; ``None``: 3600 (ω = 60 rad/s). kd: [1/s]; ``None``: 120 (critical damping).
            Assumed: the paper does not use computed torque; these give a stiffness
            M·kp ≈ 1.2–7·10³ N·m/rad, between FFPD's and RISE's. They are acceleration
            gains, so no feedback scale applies.
    """

    name = "ct"
    law = CompiledLaw(ct_step, model_point=ModelPoint.MEASURED)
    GAINS = (
        GainSpec.around("kp", "1/s²", 3600.0, doc="assumed: ω² at ω = 60 rad/s (the paper has no computed torque)"),
        GainSpec.around("kd", "1/s", 120.0, doc="assumed: 2ω, critical damping at ω = 60 rad/s"),
    )

    @classmethod
    def scaled_gains(cls, inertia: float, bandwidth: float) -> dict:
        """Acceleration gains at ``bandwidth`` ω [rad/s], critically damped: ``kp = ω²``, ``kd = 2ω`` (``inertia`` unused)."""
        return {"kp": bandwidth**2, "kd": 2.0 * bandwidth}

    def __init__(self, model: Dynamics, kp=None, kd=None):
        super().__init__(model)
        g = resolve_gains("CT", self.GAINS, dict(kp=kp, kd=kd), model.n)
        self._g_kp, self._g_kd = g["kp"], g["kd"]

    def law_gains(self) -> PDGains:
        return PDGains(self._g_kp, self._g_kd, 1.0)
