"""The simulated robot: a dynamics model, actuator friction, payload and torque saturation."""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ..dynamics import ClosedFormDynamics, Dynamics
from ..errors import ParameterError
from ..kinematics import T3KRKinematics
from ..params import PlantParams, T3KRParams

__all__ = ["Plant", "PLANT_MODELS"]

#: Plant models by name.
PLANT_MODELS = ("exact", "codourey")


class Plant:
    """Integrates the robot between control samples (RK4, fixed step, torque held constant).

    Args:
        params: Robot parameters (the *true* robot).
        perturbations: Friction values and the integration step (``control_period / substeps``).
        model: ``"exact"`` (the closed chain, in closed form: equal to Pinocchio to 1e-12),
            ``"codourey"``, or any :class:`~t3kr_pin.dynamics.Dynamics` instance (integrated in
            Python, slower; used to cross-check the compiled path).

    Friction on each joint (joint side): ``τ_f = τ_c·tanh(q̇/v_s) + b·q̇``. Saturation: the
    commanded joint torque ``τ`` becomes ``N·clip(τ/N, ±τ_max)`` with ``τ_max`` the motor limit.
    """

    def __init__(self, params: T3KRParams, perturbations: PlantParams, model="exact"):
        self.params = params
        self.pp = perturbations
        self.fric = np.array(
            [perturbations.coulomb_friction, perturbations.viscous_friction, perturbations.friction_velocity_scale]
        )
        if isinstance(model, Dynamics):
            self.model_name = type(model).__name__
            self._python = model
            self._dyn = None
        elif model in PLANT_MODELS:
            self.model_name = model
            self._python = None
            self._dyn = {}
            self._end = 0.5 if model == "codourey" else None
        else:
            raise ParameterError(f"unknown plant model {model!r}; valid: {list(PLANT_MODELS)} or a Dynamics instance")
        self.kinematics = T3KRKinematics(params)
        self.geo = self.kinematics.geo
        self.gear = params.gear_ratio
        self.limit = params.motor_torque_limit

    @property
    def dyn_vector(self):
        """``payload -> model constants`` of the compiled plant, or ``None`` for a Python-integrated model."""
        return None if self._python is not None else self._dyn_vector

    def _dyn_vector(self, payload: float) -> np.ndarray:
        v = self._dyn.get(payload)
        if v is None:
            v = self._dyn[payload] = ClosedFormDynamics(self.params, payload, end_fraction=self._end).dyn
        return v

    def saturate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Applied joint torque [N·m] and the mask of saturated joints for a commanded joint torque."""
        sat = np.abs(tau) > self.gear * self.limit
        if sat.any():
            applied = tau.copy()
            applied[sat] = np.sign(tau[sat]) * (self.gear * self.limit)
            return applied, sat
        return tau, sat

    def step(self, q, qd, X, tau, payload: float, duration: float, substeps: int):
        """Advance ``duration`` [s] under joint torque ``tau`` [N·m]; returns ``(q, qd, X, ok)``."""
        h = duration / substeps
        if self._python is None:
            return _kernels.rk4_steps(q, qd, X, tau, h, substeps, self.geo, self._dyn_vector(payload), self.fric)
        dyn = self._python if payload == self._python.payload else self._python.with_payload(payload)
        self._python = dyn
        c, b, vs = self.fric

        def f(qq, vv):
            return dyn.forward_dynamics(qq, vv, tau - c * np.tanh(vv / vs) - b * vv)

        for _ in range(substeps):
            a1 = f(q, qd)
            a2 = f(q + 0.5 * h * qd, qd + 0.5 * h * a1)
            a3 = f(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2)
            a4 = f(q + h * (qd + 0.5 * h * a2), qd + h * a3)
            q = q + h * (qd + h / 6.0 * (a1 + a2 + a3))
            qd = qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        return q, qd, self.kinematics.forward_kinematics(q, X0=X), True

    def pose(self, q, X0=None) -> np.ndarray:
        """TCP pose [m, rad] of ``q``."""
        return self.kinematics.forward_kinematics(q, X0=X0)
