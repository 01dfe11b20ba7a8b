"""The simulated robot: a dynamics model, actuator friction, payload and torque saturation."""

from __future__ import annotations

import numpy as np

from t3kr_pin.errors import ParameterError, WorkspaceError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.params import PlantParams, T3KRParams
from t3kr_pin.sim import kernels as sk
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.models import MODELS

__all__ = ["Plant"]


class Plant:
    """Integrates the robot between control samples (RK4, fixed step, torque held constant).

    Args:
        params: Robot parameters (the *true* robot).
        perturbations: Friction values and the integration step (``control_period / substeps``).
        model: A model name of :data:`t3kr_pin.t3kr.models.MODELS` (``"exact"``: the closed chain's
            rigid-body dynamics; ``"codourey"``), or any :class:`~t3kr_pin.interfaces.Dynamics`.
        backend: For ``"exact"``: ``"closed_form"`` (compiled; equal to Pinocchio to 1e-12,
            tested) or ``"pinocchio"`` (integrated in Python, slower; the cross-check).

    A model with a compiled form (:meth:`~t3kr_pin.t3kr.closed_form.ClosedFormDynamics.compiled_form`)
    is integrated by the compiled kernels of :mod:`t3kr_pin.sim.kernels`; any other by the
    same RK4 source run in Python. Friction on each joint (joint side):
    ``τ_f = τ_c·tanh(q̇/v_s) + b·q̇``. Saturation: the commanded joint torque ``τ`` becomes
    ``N·clip(τ/N, ±τ_max)`` with ``τ_max`` the motor limit.
    """

    def __init__(self, params: T3KRParams, perturbations: PlantParams, model="exact", backend: str = "closed_form"):
        self.params = params
        self.pp = perturbations
        self.friction = sk.Friction(
            float(perturbations.coulomb_friction),
            float(perturbations.viscous_friction),
            float(perturbations.friction_velocity_scale),
        )
        if isinstance(model, Dynamics):
            self.dynamics = model
            self.model_name = type(model).__name__
        elif isinstance(model, str) and model in MODELS:
            from t3kr_pin.t3kr.robot import T3KR

            self.dynamics = T3KR.from_params(params).dynamics(model, backend=backend)
            self.model_name = model if model != "exact" else f"exact ({backend})"
        else:
            raise ParameterError(f"unknown plant model {model!r}; valid: {list(MODELS)} or a Dynamics instance")
        self.kinematics = T3KRKinematics(params)
        #: Joint-side torque limit [N·m] (gear ratio × motor limit).
        self.limit = float(params.gear_ratio * params.motor_torque_limit)
        form = getattr(self.dynamics, "compiled_form", None)
        cf = form() if form is not None else None
        #: The :class:`~t3kr_pin.sim.kernels.PlantModel` of a compiled plant, else ``None``.
        self.compiled = None if cf is None else sk.PlantModel(cf.geometry, cf.mass, self.friction)
        self._base_payload = 0.0 if cf is None else cf.payload

    # ---- one definition of saturation and friction, shared with the compiled loop -----------
    def saturate(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Applied joint torque [N·m] and the mask of saturated joints for a commanded joint torque."""
        out, sat = np.empty(4), np.empty(4, dtype=np.bool_)
        sk.saturate(np.asarray(tau, dtype=float), self.limit, out, sat)
        return out, sat

    # ---- integration -----------------------------------------------------------------------
    def begin(self, q, X, payload: float = 0.0):
        """Integration state at angles ``q`` [rad] with known pose ``X`` [m, rad]; pass it to :meth:`advance`."""
        return {"X": np.array(X, dtype=float), "payload": float(payload), "dyn": self.dynamics}

    def advance(self, state, q, qd, tau, payload: float, duration: float, substeps: int):
        """Advance ``duration`` [s] in ``substeps`` RK4 steps under joint torque ``tau`` [N·m].

        Returns ``(q, qd, X, ok)``; ``ok`` is False when the mechanism left its assembly.
        """
        h = duration / substeps
        q_out, qd_out = np.empty(4), np.empty(4)
        if self.compiled is not None:
            X = np.empty(4)
            ok = sk.advance(self.compiled, q, qd, state["X"], tau, h, substeps, float(payload) + self._base_payload,
                            q_out, qd_out, X)
            state["X"] = X
            return q_out, qd_out, X, bool(ok)
        q, qd, tau = (np.array(a, dtype=float) for a in (q, qd, tau))
        work = np.empty((6, 4))
        if payload != state["payload"]:
            state["dyn"] = self.dynamics.with_payload(payload)
            state["payload"] = payload
        ctx = (state["dyn"], self.friction)
        q_out[:], qd_out[:] = q, qd
        for _ in range(substeps):
            _RK4_PYTHON(ctx, None, q_out, qd_out, tau, h, work, q_out, qd_out)
        try:
            state["X"] = self.kinematics.forward_kinematics(q_out, X0=state["X"])
        except WorkspaceError:  # a failed assembly is reported through ok
            return q_out, qd_out, state["X"], False
        return q_out, qd_out, state["X"].copy(), bool(np.isfinite(qd_out).all())

    def step(self, q, qd, X, tau, payload: float, duration: float, substeps: int):
        """One-off :meth:`advance` from ``(q, qd)`` at pose ``X``; returns ``(q, qd, X, ok)``."""
        return self.advance(self.begin(q, X, payload), q, qd, tau, payload, duration, substeps)

    def pose(self, q, X0=None) -> np.ndarray:
        """TCP pose [m, rad] of ``q`` (forward kinematics from the guess ``X0``, default home)."""
        return self.kinematics.forward_kinematics(q, X0=X0)


def _python_accel(ctx, _scratch, q, qd, tau, a):
    """The RK4 right-hand side of a plant evaluated in Python (any ``Dynamics``)."""
    dyn, fr = ctx
    f = np.array([tau[j] - sk.friction_torque.py_func(qd[j], fr) for j in range(4)])
    a[:] = dyn.forward_dynamics(q.copy(), qd.copy(), f)
    return True


_RK4_PYTHON = sk.rk4_python(_python_accel)
