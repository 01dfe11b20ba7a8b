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

from typing import NamedTuple

import numpy as np

from t3kr_pin.errors import ParameterError, WorkspaceError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr import dynamics_kernels as dk
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.kinematics_kernels import Geometry
from t3kr_pin.t3kr.models import Backend, Model

__all__ = ["ClosedFormDynamics", "CodoureyDynamics", "CompiledModel"]

_SPLIT = {"rod": 1.0 / 6.0, "dumbbell": 0.5}


class CompiledModel(NamedTuple):
    """What the compiled kernels need to evaluate a closed-form model.

    Attributes:
        geometry: :class:`~t3kr_pin.t3kr.kinematics_kernels.Geometry` of the robot.
        mass: :class:`~t3kr_pin.t3kr.dynamics_kernels.MassModel` constants (payload excluded).
        payload: The carried payload [kg].
    """

    geometry: Geometry
    mass: dk.MassModel
    payload: float


class ClosedFormDynamics(Dynamics):
    """Exact T3KR dynamics in closed form (forearms as their equivalent point masses).

    Equal to the Pinocchio model (``robot.dynamics("exact", backend="pinocchio")``) to
    rounding for the forearm model of ``params`` (tested), and several times faster.

    Args:
        params: Robot parameters.
        payload: Point mass [kg] at the TCP.
        arm_inertia_error: Relative error on I_arm (the model uses ``I_arm·(1 + error)``,
            I_arm being the paper's N²·I_act + I_r + L²m_f/2).
        end_fraction: Fraction ``a`` of m_f at each forearm end; ``None`` takes the value
            that is exact for ``params.forearm_model`` (1/6 rod, 1/2 dumbbell).
    """

    name = Model.EXACT
    #: The implementation of the exact model this is.
    backend = Backend.CLOSED_FORM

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
        m_tp = p.nacelle_mass + 4 * a * mf
        i_tp = (2 * p.plate_mass + 4 * a * mf) * (0.5 * p.psi_link_length) ** 2 + p.psi_link_inertia
        self.m_mid = (1.0 - 2.0 * a) * mf
        # the inertia error is relative to the paper's I_arm, whichever split is used
        i_arm = p.reflected_rotor_inertia + p.rear_arm_inertia + L * L * a * mf + self.arm_inertia_error * p.i_arm
        self.i_arm = i_arm
        self.mass_model = dk.MassModel(
            float(m_tp), float(i_tp), float(self.m_mid), float(i_arm), float(p.gravity),
            float(p.gravity * (p.rear_arm_mass * p.rear_arm_com + L * a * mf)),
        )

    @property
    def n(self) -> int:
        return 4

    def compiled_form(self) -> CompiledModel:
        """Geometry, mass constants and payload for the compiled kernels (the simulator's compiled loop)."""
        return CompiledModel(self.kin.geometry, self.mass_model, self.payload)

    def _args(self, payload: float) -> tuple:
        """Constructor arguments of this model with another payload."""
        return (self.params, payload, self.arm_inertia_error, self.end_fraction)

    def __reduce__(self):
        return (type(self), self._args(self.payload))

    def with_payload(self, payload: float) -> ClosedFormDynamics:
        return type(self)(*self._args(float(payload)))

    def _singular(self, q):
        return WorkspaceError(f"q = {np.array2string(np.asarray(q), precision=5)} rad is at a parallel singularity (J undefined)")

    def _evaluate(self, q, qd, X, want_c: bool):
        """One compiled call: the pose (forward kinematics from home unless ``X`` is given) and the terms."""
        q = np.asarray(q, dtype=float)
        if q.shape != (4,):
            raise ParameterError(f"closed-form dynamics take one configuration q of shape (4,), got shape {q.shape}")
        qd = np.asarray(qd, dtype=float)
        if qd.shape != (4,):
            raise ParameterError(f"closed-form dynamics take joint rates qd of shape (4,), got shape {qd.shape}")
        solve = X is None
        X0 = self.kin.home if solve else np.asarray(X, dtype=float)
        if solve and not np.isfinite(q).all():
            raise WorkspaceError(f"forward_kinematics expects 4 finite joint angles, got {q!r}")
        M, C, h, Xo = np.empty((4, 4)), np.empty((4, 4)), np.empty(4), np.empty(4)
        status = dk.evaluate(q, qd, X0, solve, self.kin.geometry, self.mass_model, self.payload, want_c, M, C, h, Xo)
        if status == 1:
            self.kin.forward_kinematics(q)  # raises the WorkspaceError naming q
        if status:
            raise self._singular(q)
        return M, C, h

    # ---- interface ------------------------------------------------------------------------
    def mass_and_bias(self, q, qd, X=None):
        """``(M, C q̇ + G)``; ``X`` [m, rad] skips forward kinematics when the pose is known."""
        M, _, h = self._evaluate(q, qd, X, False)
        return M, h

    def terms(self, q, qd, X=None):
        """``(M, C, G)``; ``X`` [m, rad] skips forward kinematics when the pose is known."""
        return self._evaluate(q, qd, X, True)

    def gravity(self, q):
        return self.mass_and_bias(q, np.zeros(4))[1]

    def inverse_dynamics(self, q, qd, qdd, X=None):
        """Joint torque [N·m]; ``q`` may be a batch ``(n, 4)`` (poses warm-started along it), ``X`` the known pose(s)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 2:
            qd, qdd = np.asarray(qd, dtype=float), np.asarray(qdd, dtype=float)
            out = np.empty_like(q)
            if X is not None:
                for k in range(q.shape[0]):
                    out[k] = self.inverse_dynamics(q[k], qd[k], qdd[k], X[k])
                return out
            bad = dk.inverse_dynamics_batch(
                q, qd, qdd, self.kin.forward_kinematics(q[0]), self.kin.geometry, self.mass_model, self.payload, out
            )
            if bad >= 0:
                self.kin.forward_kinematics(q[bad])  # raises the WorkspaceError naming q
                raise self._singular(q[bad])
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

    name = Model.CODOUREY

    def __init__(self, params: T3KRParams, payload: float = 0.0, arm_inertia_error: float = 0.0):
        super().__init__(params, payload, arm_inertia_error, end_fraction=0.5)

    def _args(self, payload: float) -> tuple:
        return (self.params, payload, self.arm_inertia_error)
