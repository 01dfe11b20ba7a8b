"""What the controller measures: noisy joint angles and a differentiated velocity."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["VelocityEstimator"]


class VelocityEstimator:
    """Three-point backward difference of the measured angles, optionally low-pass filtered.

    ``v_k = (3 q_k − 4 q_{k−1} + q_{k−2}) / (2T)`` is exact for quadratic motion (error
    ``O(T² q⃛)``, no lag to first order); its noise gain is ``√26/2 ≈ 2.55 σ/T``. With a
    cut-off ``f_c``, ``v`` goes through ``v_f ← v_f + a (v − v_f)``, ``a = 1 − exp(−2π f_c T)``
    (lag ≈ 1/(2π f_c)).

    Args:
        period: Sampling period T [s].
        cutoff: Filter cut-off f_c [Hz], or ``None`` for no filter.
    """

    def __init__(self, period: float, cutoff: float | None = None):
        self.T = period
        self.a = None if cutoff is None else 1.0 - math.exp(-2.0 * math.pi * cutoff * period)
        self.q1 = self.q2 = self.v = None

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start from measured angles ``q`` [rad] and a known rate ``v`` [rad/s] (history extrapolated)."""
        self.q1 = np.array(q, dtype=float)
        self.q2 = self.q1 - self.T * np.asarray(v, dtype=float)
        self.v = np.array(v, dtype=float)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """The rate estimate [rad/s] after a new measurement ``q`` [rad]."""
        raw = (3.0 * q - 4.0 * self.q1 + self.q2) / (2.0 * self.T)
        self.q2, self.q1 = self.q1, q
        self.v = raw if self.a is None else self.v + self.a * (raw - self.v)
        return self.v
