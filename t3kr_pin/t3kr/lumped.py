"""The T3KR's dynamics as a linear function of its five lumped constants, and the model built on them.

The closed-form dynamics (:mod:`t3kr_pin.t3kr.closed_form`) depend on the masses and inertias only
through five constants (:class:`~t3kr_pin.t3kr.dynamics_kernels.MassModel`), and linearly:

    τ = W(q, q̇, q̈) θ,   θ = (i_arm, m_tp, i_tp, m_mid, m_req)

with ``i_arm`` [kg·m²] each chain's joint inertia (reflected rotor, rear arm, elbow share),
``m_tp`` [kg] the mass translating with the TCP, ``i_tp`` [kg·m²] the nacelle's inertia for ψ,
``m_mid`` [kg] the point mass at each forearm's middle and ``m_req`` [kg·m] the rear arm's and
elbow share's first moment (gravity ``g·m_req·cos q``). These are the T3KR's base parameters when
its four chains are alike (the rigid-body parameters of the chain's links, 203 of them, reduce to 63
for four chains that may differ; tested: every column here is a combination of those 63). With the
geometry known, identifying θ identifies the robot's dynamics, and the model keeps the compiled
closed form that the simulator's loop and the C export run.

Friction per motor adds ``fc_i·tanh(q̇_i / v_s) + fv_i·q̇_i`` (Coulomb [N·m], viscous [N·m·s/rad])
and a carried payload ``p`` [kg] adds ``p`` to ``m_tp``.
"""

from __future__ import annotations

import numpy as np

from t3kr_pin.errors import ParameterError
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr import dynamics_kernels as dk
from t3kr_pin.t3kr.closed_form import ClosedFormDynamics
from t3kr_pin.t3kr.kinematics import T3KRKinematics

__all__ = ["LUMPED_NAMES", "LUMPED_UNITS", "LumpedRegressor", "LumpedDynamics", "lumped_constants", "constants_of"]

#: The lumped constants θ, in the regressor's order.
LUMPED_NAMES = ("i_arm", "m_tp", "i_tp", "m_mid", "m_req")
#: Their SI units.
LUMPED_UNITS = ("kg*m^2", "kg", "kg*m^2", "kg", "kg*m")


def constants_of(model: ClosedFormDynamics) -> np.ndarray:
    """θ of a closed-form model (exact, Codourey, lumped; payload excluded), SI units, :data:`LUMPED_NAMES` order."""
    mm = model.mass_model
    return np.array([mm.i_arm, mm.m_tp, mm.i_tp, mm.m_mid, mm.gm_req / mm.g])


def lumped_constants(params: T3KRParams) -> np.ndarray:
    """θ of a robot whose forearms are uniform rods (``params.forearm_model``'s exact split), SI units."""
    return constants_of(ClosedFormDynamics(params))


def _unit_models(g: float) -> list[dk.MassModel]:
    """One MassModel per constant: that constant 1 (``m_req``: ``g·1``), the others 0."""
    return [
        dk.MassModel(0.0, 0.0, 0.0, 1.0, g, 0.0),
        dk.MassModel(1.0, 0.0, 0.0, 0.0, g, 0.0),
        dk.MassModel(0.0, 1.0, 0.0, 0.0, g, 0.0),
        dk.MassModel(0.0, 0.0, 1.0, 0.0, g, 0.0),
        dk.MassModel(0.0, 0.0, 0.0, 0.0, g, g),
    ]


class LumpedRegressor:
    """``τ = W θ + payload·W[:, m_tp] + friction`` for the T3KR [N·m, joint side].

    Columns: the five :data:`LUMPED_NAMES`, then ``mot_i.fc`` and ``mot_i.fv`` for each motor
    (13 in all). The Coulomb column is ``tanh(q̇ / v_s)``, the plant's smooth sign.

    Args:
        params: The robot's geometry (its masses play no part: they are what is identified).
        coulomb_velocity_scale: ``v_s`` [rad/s] (:class:`~t3kr_pin.params.PlantParams`' ``friction_velocity_scale``).
    """

    def __init__(self, params: T3KRParams, coulomb_velocity_scale: float = 1e-3):
        if not (np.isfinite(coulomb_velocity_scale) and coulomb_velocity_scale > 0):
            raise ParameterError(f"coulomb_velocity_scale = {coulomb_velocity_scale!r} rad/s; expected a finite value > 0")
        self.params = params
        self.coulomb_velocity_scale = float(coulomb_velocity_scale)
        self.kin = T3KRKinematics(params)
        self._units = _unit_models(params.gravity)
        friction = [f"mot_{i + 1}.{p}" for i in range(4) for p in ("fc", "fv")]
        #: One name per column.
        self.names = LUMPED_NAMES + tuple(friction)
        #: The SI unit of each column's parameter.
        self.units = LUMPED_UNITS + ("N*m", "N*m*s/rad") * 4

    @property
    def size(self) -> int:
        """The number of parameters (13)."""
        return len(self.names)

    def parameters(self, params: T3KRParams, coulomb=0.0, viscous=0.0) -> np.ndarray:
        """The parameter vector of a robot ``params`` with the given friction (scalars or one per motor), SI units."""
        fc = np.broadcast_to(np.asarray(coulomb, dtype=float), (4,))
        fv = np.broadcast_to(np.asarray(viscous, dtype=float), (4,))
        return np.concatenate([lumped_constants(params), np.column_stack([fc, fv]).ravel()])

    def stacked(self, q, qd, qdd, payload=None, coulomb=None) -> tuple[np.ndarray, np.ndarray]:
        """``(W, τ_payload)`` of ``m`` samples stacked sample by sample, ``(4m, 13)`` and ``(4m,)``.

        ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s²] are ``(m, 4)``; ``payload`` [kg] per sample
        (default none). The torque is ``W θ + τ_payload`` (the payload's torque, known, apart).
        ``coulomb`` (m, 4) replaces the Coulomb columns ``tanh(q̇/v_s)`` (e.g. filtered ones,
        :attr:`~t3kr_pin.identification.processing.Samples.coulomb`).

        Raises:
            ParameterError: arrays of the wrong shape or not finite.
            WorkspaceError: a sample whose pose cannot be found (forward kinematics) or is singular.
        """
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        m = q.shape[0]
        for name, a in (("q", q), ("qd", qd), ("qdd", qdd)):
            if a.shape != (m, 4) or not np.isfinite(a).all():
                raise ParameterError(f"LumpedRegressor.stacked: {name} of shape {a.shape}; expected ({m}, 4) finite values")
        W = np.zeros((m, 4, self.size))
        X0 = self.kin.forward_kinematics(q[0])
        col = np.empty((m, 4))
        for j, mm in enumerate(self._units):
            bad = dk.inverse_dynamics_batch(q, qd, qdd, X0, self.kin.geometry, mm, 0.0, col)
            if bad >= 0:
                self.kin.forward_kinematics(q[bad])  # raises the WorkspaceError naming q
                raise ParameterError(f"LumpedRegressor.stacked: q[{bad}] = {q[bad]} rad is at a parallel singularity")
            W[:, :, j] = col
        # gravity on m_tp, i_tp, m_mid, i_arm is in their columns (g fixed); i_arm's column holds only q̈
        sign = np.tanh(qd / self.coulomb_velocity_scale) if coulomb is None else np.asarray(coulomb, dtype=float)
        if sign.shape != (m, 4) or not np.isfinite(sign).all():
            raise ParameterError(f"LumpedRegressor.stacked: coulomb of shape {sign.shape}; expected ({m}, 4) finite values")
        for i in range(4):
            W[:, i, 5 + 2 * i] = sign[:, i]
            W[:, i, 6 + 2 * i] = qd[:, i]
        tau_p = np.zeros((m, 4))
        if payload is not None:
            p = np.broadcast_to(np.asarray(payload, dtype=float), (m,))
            tau_p = p[:, None] * W[:, :, 1]
        return W.reshape(4 * m, self.size), tau_p.reshape(4 * m)


class LumpedDynamics(ClosedFormDynamics):
    """The T3KR's closed-form dynamics with given lumped constants (e.g. identified ones).

    The same compiled kernels as :class:`~t3kr_pin.t3kr.closed_form.ClosedFormDynamics`, so the
    simulator's compiled loop and the C export run it unchanged.

    Args:
        params: The robot's geometry and gravity (its masses are not used).
        constants: θ = (i_arm [kg·m²], m_tp [kg], i_tp [kg·m²], m_mid [kg], m_req [kg·m]).
        payload: Point mass [kg] at the TCP (adds to ``m_tp``).
        name: What the model is called in results (default ``"identified"``).
    """

    def __init__(self, params: T3KRParams, constants, payload: float = 0.0, name: str = "identified"):
        theta = np.asarray(constants, dtype=float)
        if theta.shape != (5,) or not np.isfinite(theta).all():
            raise ParameterError(f"LumpedDynamics: constants = {constants!r}; expected 5 finite values {LUMPED_NAMES}")
        bad = [f"{n} = {v:g} {u}" for n, v, u in zip(LUMPED_NAMES[:4], theta[:4], LUMPED_UNITS[:4], strict=True) if v < 0]
        if bad or theta[0] <= 0:
            raise ParameterError(f"LumpedDynamics: {', '.join(bad) or f'i_arm = {theta[0]:g}'}; expected masses and inertias >= 0, i_arm > 0")
        super().__init__(params, payload)
        self.constants = tuple(float(v) for v in theta)
        self.name = str(name)
        i_arm, m_tp, i_tp, m_mid, m_req = self.constants
        self.i_arm, self.m_mid = i_arm, m_mid
        self.mass_model = dk.MassModel(m_tp, i_tp, m_mid, i_arm, float(params.gravity), float(params.gravity * m_req))

    def _args(self, payload: float) -> tuple:
        return (self.params, self.constants, payload, self.name)

    def with_payload(self, payload: float) -> LumpedDynamics:
        return type(self)(*self._args(float(payload)))

    def __repr__(self) -> str:
        fields = ", ".join(f"{n}={v:.6g}" for n, v in zip(LUMPED_NAMES, self.constants, strict=True))
        return f"LumpedDynamics({self.name}: {fields})"
