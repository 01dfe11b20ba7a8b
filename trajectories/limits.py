"""Cartesian motion limits of the TCP (per axis, base frame)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from t3kr_pin.errors import TrajectoryError

__all__ = ["Limits", "G"]

#: Standard gravity used to express accelerations in G [m/s²].
G = 9.81


@dataclass(frozen=True)
class Limits:
    """Per-axis limits of the TCP's jerk-limited motion in the base frame.

    Attributes:
        velocity: |ẋ|, |ẏ|, |ż| limit [m/s] (assumed 3 m/s: the paper gives none).
        acceleration: |ẍ|, |ÿ|, |z̈| limit [m/s²].
        jerk: per-axis limit [m/s³].

    Use :meth:`at` for the paper's "maximum operating acceleration" (4.2 G, 9 G), which is
    read as a bound on the *norm* ``‖Ẍ‖``: per-axis limits of ``cap/√3`` guarantee it, and
    the default cycle's diagonal moves reach it exactly.
    """

    velocity: float = 3.0
    acceleration: float = 4.2 * G / 3**0.5
    jerk: float = 4.2 * G / 3**0.5 / 0.02

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise TrajectoryError(f"Limits.{name} = {v!r}; expected a finite positive number")

    @classmethod
    def at(cls, acceleration_g: float, velocity: float = 3.0, ramp_time: float = 0.02) -> Limits:
        """Limits keeping ``‖Ẍ‖ ≤ acceleration_g·G``; per-axis velocity cap [m/s]; jerk reaching the cap in ``ramp_time`` [s].

        Assumed values (the paper gives none): 3 m/s per axis, 20 ms jerk ramp.
        """
        if not (math.isfinite(acceleration_g) and acceleration_g > 0 and ramp_time > 0):
            raise TrajectoryError(
                f"acceleration cap {acceleration_g!r} G and ramp time {ramp_time!r} s must be finite and positive"
            )
        a = acceleration_g * G / 3**0.5
        return cls(velocity=velocity, acceleration=a, jerk=a / ramp_time)

    @property
    def acceleration_norm(self) -> float:
        """The guaranteed bound on ``‖Ẍ‖`` [m/s²] (√3 × the per-axis limit)."""
        return self.acceleration * 3**0.5
