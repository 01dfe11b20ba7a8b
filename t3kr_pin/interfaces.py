"""The dynamics interface shared by every model, in actuated (joint) coordinates.

    M(q) q̈ + C(q, q̇) q̇ + G(q) = τ

``q`` [rad] are the actuated angles, ``τ`` [N·m] the joint-side actuator torques (the
torque after the reduction gear; motor torque = τ / N). ``M`` includes the reflected
rotor inertia N²·I_act. ``C`` is a Coriolis matrix for which ``Ṁ − 2C`` is
skew-symmetric.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["Dynamics"]


class Dynamics(ABC):
    """Abstract joint-space dynamics model with a payload carried at the TCP.

    Attributes:
        payload: Payload mass [kg] carried at the TCP.
        arm_inertia_error: Relative error added to I_arm: the model's joint inertia is
            ``M + arm_inertia_error * I_arm * Id`` (0.25 for the paper's 25 %).
        name: Registry name of the model (``"exact"``, ``"codourey"``, ...).
    """

    name: str = "abstract"
    payload: float = 0.0
    arm_inertia_error: float = 0.0

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of actuated coordinates."""

    @abstractmethod
    def mass_and_bias(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M(q), C(q, q̇) q̇ + G(q))`` in one pass [kg·m², N·m]."""

    @abstractmethod
    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M(q), C(q, q̇), G(q))`` in one pass: inertia [kg·m²], Coriolis matrix [N·m·s/rad], gravity [N·m]."""

    @abstractmethod
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque ``G(q)`` [N·m] (the torque that holds the robot still)."""

    @abstractmethod
    def with_payload(self, payload: float) -> Dynamics:
        """The same model carrying ``payload`` [kg] at the TCP."""

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` [kg·m²], symmetric positive definite."""
        return self.mass_and_bias(q, np.zeros(self.n))[0]

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal matrix ``C(q, q̇)`` [N·m·s/rad] (``Ṁ − 2C`` skew)."""
        return self.terms(q, qd)[1]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torque ``τ = M q̈ + C q̇ + G`` [N·m] for angles [rad], rates [rad/s], accelerations [rad/s²]."""
        M, h = self.mass_and_bias(q, qd)
        return M @ np.asarray(qdd, dtype=float) + h

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration ``q̈ = M⁻¹ (τ − C q̇ − G)`` [rad/s²] under joint torque ``τ`` [N·m]."""
        M, h = self.mass_and_bias(q, qd)
        return np.linalg.solve(M, np.asarray(tau, dtype=float) - h)
