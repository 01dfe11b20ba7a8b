"""The two signals every controller exchanges with the loop (shared by layers 1 and 2)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Measurement", "Setpoint"]


class Measurement(NamedTuple):
    """What the controller sees: measured angles ``q`` [rad] and estimated rates ``qd`` [rad/s]."""

    q: np.ndarray
    qd: np.ndarray


class Setpoint(NamedTuple):
    """Desired angles [rad], rates [rad/s] and accelerations [rad/s²] at one control instant."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
