"""PD (eq. 9) and PD with computed feedforward, FFPD (eq. 12)."""

from __future__ import annotations

import numpy as np

from t3kr_pin.dynamics import Dynamics

from t3kr_pin import _kernels

from .base import Controller, Measurement, ModelBasedController, Setpoint, gain

__all__ = ["PD", "FFPD"]


class PD(Controller):
    """``τ = Kp e + Kd ė`` (eq. 9).

    Args:
        kp: Proportional gain [N·m/rad] (scalar or per joint); default Table 2's FFPD value.
        kd: Derivative gain [N·m·s/rad]; default Table 2's FFPD value.
        feedback_scale: Factor on the feedback torque (see :class:`~control.base.Controller`).
    """

    name = "pd"

    def __init__(self, kp=2863.0, kd=22.0, feedback_scale=1.0):
        self._g_kp = gain("PD", "kp", kp)
        self._g_kd = gain("PD", "kd", kd)
        self._set_scale("PD", feedback_scale)

    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        return self.scale * (self._g_kp * (setpoint.q - measurement.q) + self._g_kd * (setpoint.qd - measurement.qd))

    def compiled(self):
        return _kernels.PD, np.concatenate([self._g_kp, self._g_kd]), self.scale


class FFPD(ModelBasedController):
    """``τ = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + Kp e + Kd ė`` (eq. 12): the model on the desired trajectory.

    Args:
        model: Dynamics model (evaluated on the desired trajectory only).
        kp: [N·m/rad], default 2863 (Table 2). kd: [N·m·s/rad], default 22 (Table 2).
        feedback_scale: Factor on the feedback torque (see :class:`~control.base.Controller`).
    """

    name = "ffpd"

    def __init__(self, model: Dynamics, kp=2863.0, kd=22.0, feedback_scale=1.0):
        super().__init__(model)
        self._g_kp = gain("FFPD", "kp", kp)
        self._g_kd = gain("FFPD", "kd", kd)
        self._set_scale("FFPD", feedback_scale)

    def compiled(self):
        return _kernels.FFPD, np.concatenate([self._g_kp, self._g_kd]), self.scale

    def feedforward(self, setpoint: Setpoint) -> np.ndarray:
        """The model's inverse dynamics on the desired trajectory [N·m]."""
        return self.model.inverse_dynamics(setpoint.q, setpoint.qd, setpoint.qdd)

    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        return self.feedforward(setpoint) + self.scale * (
            self._g_kp * (setpoint.q - measurement.q) + self._g_kd * (setpoint.qd - measurement.qd)
        )
