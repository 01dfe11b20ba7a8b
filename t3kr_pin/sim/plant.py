"""The simulated robot: a dynamics model, actuator friction, payload and torque saturation."""

from __future__ import annotations

import numpy as np

from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.kernels import chain_work
from t3kr_pin.errors import ParameterError, WorkspaceError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.params import PlantParams, T3KRParams
from t3kr_pin.sim import kernels as sk
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.models import DEFAULT_BACKEND, MODELS, Model
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["Plant"]


class Plant:
    """Integrates the robot between control samples (RK4, fixed step, torque held constant).

    Args:
        params: Robot parameters (the *true* robot).
        perturbations: Friction values and the integration step (``control_period / substeps``).
        model: A model name of :data:`t3kr_pin.t3kr.models.MODELS` (``"exact"``: the closed chain's
            rigid-body dynamics; ``"codourey"``), or any :class:`~t3kr_pin.interfaces.Dynamics`
            of the T3KR, or a :class:`~t3kr_pin.chain.compiled.ChainDynamics` of any loaded chain
            (then ``params`` is not used: the chain gives its torque limit and gear ratio).
        backend: For ``"exact"``: ``"closed_form"`` (the default; compiled; equal to Pinocchio to 1e-12,
            tested) or ``"pinocchio"`` (integrated in Python, slower; the cross-check).

    A model with a compiled form (:meth:`~t3kr_pin.t3kr.closed_form.ClosedFormDynamics.compiled_form`)
    is integrated by the compiled kernels of :mod:`t3kr_pin.sim.kernels`; any other by the
    same RK4 source run in Python. Friction on each joint (joint side):
    ``τ_f = τ_c·tanh(q̇/v_s) + b·q̇``. Saturation: the commanded joint torque ``τ`` becomes
    ``N·clip(τ/N, ±τ_max)`` with ``τ_max`` the motor limit.
    """

    #: ``"closed_form"`` (the T3KR compiled), ``"chain"`` (any loaded chain compiled) or ``"python"``.
    kind = "python"

    def __init__(self, params: T3KRParams, perturbations: PlantParams, model=Model.EXACT, backend: str = DEFAULT_BACKEND):
        self.params = params
        self.pp = perturbations
        self.friction = sk.Friction(
            float(perturbations.coulomb_friction),
            float(perturbations.viscous_friction),
            float(perturbations.friction_velocity_scale),
        )
        if isinstance(model, ChainDynamics):
            self._init_chain(model)
            return
        if isinstance(model, Dynamics):
            self.dynamics = model
            self.model_name = type(model).__name__
        elif isinstance(model, str) and model in MODELS:
            self.dynamics = T3KR.from_params(params).dynamics(model, backend=backend)
            self.model_name = str(model) if model != Model.EXACT else f"exact ({backend})"
        else:
            raise ParameterError(f"unknown plant model {model!r}; valid: {[str(m) for m in MODELS]} or a Dynamics instance")
        self.kinematics = T3KRKinematics(params)
        #: Joint-side torque limit [N·m] (gear ratio × motor limit).
        self.limit = float(params.gear_ratio * params.motor_torque_limit)
        form = getattr(self.dynamics, "compiled_form", None)
        cf = form() if form is not None else None
        #: The :class:`~t3kr_pin.sim.kernels.PlantModel` of a compiled plant, else ``None``.
        self.compiled = None if cf is None else sk.PlantModel(cf.geometry, cf.mass, self.friction)
        self._base_payload = 0.0 if cf is None else cf.payload
        self.kind = "python" if cf is None else "closed_form"
        self.dof, self.gear_ratio = 4, float(params.gear_ratio)

    def _init_chain(self, model: ChainDynamics) -> None:
        self.dynamics = model
        self.model_name = f"chain ({model.source})"
        self.kinematics = None
        self.limit = model.torque_limit
        self.compiled = sk.ChainPlant(model.data, self.friction)
        self._base_payload = 0.0
        self.kind = "chain"
        self.dof, self.gear_ratio = model.n, model.gear_ratio

    # ---- integration -----------------------------------------------------------------------
    def begin(self, q, X, payload: float = 0.0):
        """Integration state at angles ``q`` [rad] with known closure ``X`` (the T3KR's pose [m, rad], a
        chain's tree configuration); pass it to :meth:`advance`."""
        if self.kind == "chain":
            return {"work": chain_work(self.compiled.data, X, q), "payload": float(payload)}
        return {"X": np.array(X, dtype=float), "payload": float(payload), "dyn": self.dynamics}

    def advance(self, state, q, qd, tau, payload: float, duration: float, substeps: int):
        """Advance ``duration`` [s] in ``substeps`` RK4 steps under joint torque ``tau`` [N·m].

        Returns ``(q, qd, X, ok)``; ``ok`` is False when the mechanism left its assembly.
        """
        h = duration / substeps
        q_out, qd_out = np.empty(self.dof), np.empty(self.dof)
        if self.kind == "chain":
            w = state["work"]
            ok = sk.chain_advance(self.compiled, w, np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                                  np.asarray(tau, dtype=float), h, substeps, float(payload), q_out, qd_out)
            return q_out, qd_out, self.output(state), bool(ok)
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
        """The closure at ``q``: the T3KR's TCP pose [m, rad] (forward kinematics from the guess ``X0``,
        default home), a chain's tree configuration (nq,) (from its home)."""
        if self.kind == "chain":
            return self.dynamics.closure(q)
        return self.kinematics.forward_kinematics(q, X0=X0)

    def output(self, state) -> np.ndarray:
        """The recorded pose of an integration state: the T3KR's TCP pose, a chain's payload-frame position [m]."""
        if self.kind == "chain":
            x = np.zeros(3)
            sk.chain_point(self.compiled.data, state["work"], x)
            return x
        return state["X"].copy()


def _python_accel(ctx, _scratch, q, qd, tau, a):
    """The RK4 right-hand side of a plant evaluated in Python (any ``Dynamics``)."""
    dyn, fr = ctx
    f = np.array([tau[j] - sk.friction_torque.py_func(qd[j], fr) for j in range(4)])
    a[:] = dyn.forward_dynamics(q.copy(), qd.copy(), f)
    return True


_RK4_PYTHON = sk.rk4_python(_python_accel)
