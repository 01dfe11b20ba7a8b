"""PD plus compensation, PD+ (eq. 10), and computed torque."""

from __future__ import annotations

import numpy as np

from t3kr_pin.dynamics import Dynamics

from t3kr_pin import _kernels

from .base import Measurement, ModelBasedController, Setpoint, gain

__all__ = ["PDPlus", "ComputedTorque"]


class PDPlus(ModelBasedController):
    """Slotine–Li PD+ (eq. 10): ``τ = M(q)(q̈_d + α ė) + C(q, q̇)(q̇_d + α e) + G(q) + Kp e + Kd ė``, ``α = Kd⁻¹ Kp``.

    Args:
        model: Dynamics model, evaluated at the measured state.
        kp: [N·m/rad]; default 3300 = (Ks + 1)·Λ1 of ERISE+ (Table 2), the paper's tuning step (ii).
        kd: [N·m·s/rad], > 0; default 22 = Ks + 1.
        feedback_scale: Factor on the PD torque ``Kp e + Kd ė`` (α = Kd⁻¹Kp is unchanged).
    """

    name = "pd+"

    def __init__(self, model: Dynamics, kp=3300.0, kd=22.0, feedback_scale=1.0):
        super().__init__(model)
        self._g_kp = gain("PD+", "kp", kp)
        self._g_kd = gain("PD+", "kd", kd, allow_zero=False)
        self._alpha = self._g_kp / self._g_kd
        self._set_scale("PD+", feedback_scale)

    def compiled(self):
        return _kernels.PDPLUS, np.concatenate([self._g_kp, self._g_kd]), self.scale

    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        e = setpoint.q - measurement.q
        ed = setpoint.qd - measurement.qd
        M, C, G = self.model.terms(measurement.q, measurement.qd)
        return (
            M @ (setpoint.qdd + self._alpha * ed)
            + C @ (setpoint.qd + self._alpha * e)
            + G
            + self.scale * (self._g_kp * e + self._g_kd * ed)
        )


class ComputedTorque(ModelBasedController):
    """Computed torque: ``τ = M(q)(q̈_d + Kd ė + Kp e) + C(q, q̇) q̇ + G(q)``.

    Args:
        model: Dynamics model, evaluated at the measured state.
        kp: [1/s²]; default 3600 (ω = 60 rad/s). kd: [1/s]; default 120 (critical damping).
            Assumed: the paper does not use computed torque; these give a stiffness
            M·kp ≈ 1.2–7·10³ N·m/rad, between FFPD's and RISE's. They are acceleration
            gains, so no feedback scale applies.
    """

    name = "ct"

    def __init__(self, model: Dynamics, kp=3600.0, kd=120.0):
        super().__init__(model)
        self._g_kp = gain("CT", "kp", kp)
        self._g_kd = gain("CT", "kd", kd)

    def compiled(self):
        return _kernels.CT, np.concatenate([self._g_kp, self._g_kd]), 1.0

    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        e = setpoint.q - measurement.q
        ed = setpoint.qd - measurement.qd
        M, h = self.model.mass_and_bias(measurement.q, measurement.qd)
        return M @ (setpoint.qdd + self._g_kd * ed + self._g_kp * e) + h
