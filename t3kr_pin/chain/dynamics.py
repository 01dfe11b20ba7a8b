"""Exact rigid-body dynamics of a closed chain, by Pinocchio on the spanning tree.

The tree's equations ``M_t Q̈ + h_t = B τ + Kᵀ λ`` are projected onto the actuated
coordinates with ``Q̇ = S q̇`` and ``Q̈ = S q̈ + c`` (:mod:`t3kr_pin.chain.closure`);
``Sᵀ Kᵀ = 0`` removes the loop forces:

    M(q) = Sᵀ M_t S,     C q̇ + G = Sᵀ (M_t c + h_t),     G = Sᵀ g_t,
    C(q, q̇) = Sᵀ C_t S + Sᵀ M_t Ṡ                      (so Ṁ − 2C is skew).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.model import ClosedChainModel, frame_id
from t3kr_pin.errors import ParameterError
from t3kr_pin.interfaces import Dynamics

__all__ = ["ExactDynamics"]


class ExactDynamics(Dynamics):
    """Exact joint-space dynamics of a :class:`~t3kr_pin.chain.loader.ClosedChainModel`.

    Args:
        chain: The loaded closed chain (works unchanged for a serial robot without loops).
        payload: Point mass [kg] at the chain's ``payload_frame``.
        arm_inertia_error: Relative error on the joint inertia, see :class:`Dynamics`.
        arm_inertia_reference: The I_arm [kg·m²] that ``arm_inertia_error`` multiplies.
        seed: ``seed(q) -> Q``, a tree configuration near the closure (robot-specific
            closed form); without it the closure is warm-started.
        seed_is_exact: The seed closes the loops exactly (skip the residual check).
        recipe: ``(callable, args)`` rebuilding this object, the last two arguments being
            ``payload`` and ``arm_inertia_error`` (used for pickling and :meth:`with_payload`).
    """

    name = "exact"
    #: The implementation (for the T3KR, :attr:`t3kr_pin.t3kr.models.Backend.PINOCCHIO`).
    backend = "pinocchio"

    def __init__(
        self,
        chain: ClosedChainModel,
        payload: float = 0.0,
        arm_inertia_error: float = 0.0,
        arm_inertia_reference: float = 0.0,
        seed: Callable[[np.ndarray], np.ndarray] | None = None,
        recipe: tuple | None = None,
        seed_is_exact: bool = False,
    ):
        if not (np.isfinite(payload) and payload >= 0):
            raise ParameterError(f"payload = {payload!r} kg; expected a finite mass >= 0")
        if not np.isfinite(arm_inertia_error) or arm_inertia_error <= -1:
            raise ParameterError(f"arm_inertia_error = {arm_inertia_error!r}; expected a finite number > -1")
        if payload > 0 and chain.payload_frame is None:
            raise ParameterError(f"{chain.source} declares no payload_frame, so payload = {payload} kg has nowhere to go")
        self.base_chain = chain
        self.payload = float(payload)
        self.arm_inertia_error = float(arm_inertia_error)
        self.arm_inertia_reference = float(arm_inertia_reference)
        self._seed = seed
        self._recipe = recipe
        model = pin.Model(chain.model)
        if payload > 0:
            frame = model.frames[frame_id(model, chain.payload_frame)]
            point = pin.Inertia(self.payload, frame.placement.translation, np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
        self.chain = ClosedChain(dataclasses.replace(chain, model=model), seed=seed, seed_is_exact=seed_is_exact)
        self._il = np.tril_indices(model.nv, -1)
        self.model = model
        self.data = self.chain.data
        self._dI = self.arm_inertia_error * self.arm_inertia_reference
        self._n = self.chain.n_act

    @property
    def n(self) -> int:
        return self._n

    def __reduce__(self):
        if self._recipe is None:
            raise TypeError(
                f"ExactDynamics of {self.base_chain.source} cannot be pickled (it was built without a recipe, and its "
                "chain holds Pinocchio objects): for studies on other processes use the chain's compiled ChainDynamics "
                "(ChainRobot.dynamics('exact')), which pickles and equals it to ~1e-13"
            )
        return self._recipe

    def __deepcopy__(self, memo):
        """A copy with its own Pinocchio data, sharing the (never modified) loaded chain: what ``simulate`` makes of a
        controller's model, with or without a recipe."""
        if self._recipe is not None:
            fn, args = self._recipe
            return fn(*args)
        return ExactDynamics(self.base_chain, self.payload, self.arm_inertia_error, self.arm_inertia_reference, self._seed,
                             seed_is_exact=self.chain.seed_is_exact)

    def with_payload(self, payload: float) -> ExactDynamics:
        if self._recipe is not None:
            fn, args = self._recipe
            return fn(*args[:-2], float(payload), args[-1])
        return ExactDynamics(
            self.base_chain, payload, self.arm_inertia_error, self.arm_inertia_reference, self._seed,
            seed_is_exact=self.chain.seed_is_exact,
        )

    # ---- core -----------------------------------------------------------------------
    def tree_state(self, q, qd):
        """``(Q, S, Q̇, K_p⁺)``: the closed tree configuration of the actuated angles ``q`` [rad], the
        projection ``S`` (``Q̇ = S q̇``), the tree velocity at the rates ``qd`` [rad/s] and the factor that
        :meth:`~t3kr_pin.chain.closure.ClosedChain.acceleration_correction` takes at that ``Q``."""
        Q = self.chain.closure(np.asarray(q, dtype=float), verify=False)
        S, factor = self.chain.projection_and_factor(Q)
        Qd = S @ np.asarray(qd, dtype=float)
        return Q, S, Qd, factor

    @staticmethod
    def _project(Mt, S):
        M = S.T @ Mt @ S
        return 0.5 * (M + M.T)  # exactly symmetric, not just to rounding

    def _tree_mass(self, Q):
        Mt = np.array(pin.crba(self.model, self.data, Q))
        Mt[self._il] = Mt.T[self._il]  # crba fills the upper triangle only
        return Mt

    def mass_and_bias(self, q, qd):
        Q, S, Qd, factor = self.tree_state(q, qd)
        c = self.chain.acceleration_correction(Q, Qd, factor)
        h = S.T @ pin.rnea(self.model, self.data, Q, Qd, c)
        M = self._project(self._tree_mass(Q), S)
        if self._dI:
            M[np.diag_indices(self._n)] += self._dI
        return M, h

    def terms(self, q, qd):
        Q, S, Qd, factor = self.tree_state(q, qd)
        Sd = self.chain.projection_derivative(Q, Qd, S, factor)
        Mt = self._tree_mass(Q)
        Ct = pin.computeCoriolisMatrix(self.model, self.data, Q, Qd)
        g = pin.computeGeneralizedGravity(self.model, self.data, Q)
        M = self._project(Mt, S)
        if self._dI:
            M[np.diag_indices(self._n)] += self._dI
        C = S.T @ (Ct @ S + Mt @ Sd)
        return M, C, S.T @ g

    def gravity(self, q):
        Q = self.chain.closure(np.asarray(q, dtype=float), verify=False)
        S = self.chain.projection(Q)
        return S.T @ pin.computeGeneralizedGravity(self.model, self.data, Q)

    def constraint_forward_dynamics(self, q, qd, tau, proximal: bool = False) -> np.ndarray:
        """Actuated accelerations from Pinocchio's ``constraintDynamics`` on the tree, a second route.

        The tree is taken at the closure of ``q`` with the velocity ``S q̇`` and the joint torques
        ``tau`` [N·m] on the given coordinates (zero elsewhere); Pinocchio then solves the
        constrained tree dynamics itself, idle freedoms included. :meth:`forward_dynamics` (the
        projection) must give the same (the tests hold them equal on every test robot).

        Args:
            q, qd, tau: Given coordinates, their rates and forces (base pose first with a floating base).
            proximal: Use Pinocchio's proximal solver (``ProximalSettings(1e-14, 1e-10, 200)``),
                needed when loop rows are redundant (planar loops) and the plain KKT solve returns
                NaN. A tree whose mass matrix is singular (a massless moving link) has no answer here.
                The model's ``arm_inertia_error`` is not applied on this route.
        """
        Q = self.chain.closure(np.asarray(q, dtype=float))
        return self.chain.constraint_dynamics(Q, self.chain.projection(Q) @ np.asarray(qd, dtype=float), tau, proximal)

    # ---- energies (for tests and diagnostics) ----------------------------------------------
    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy [J] of the closed chain (rotors and inertia error included)."""
        M = self.mass_and_bias(q, qd)[0]
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ M @ qd)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy [J], zero with every body at the base plane's height."""
        Q = self.chain.closure(np.asarray(q, dtype=float))
        return float(pin.computePotentialEnergy(self.model, self.data, Q))
