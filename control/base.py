"""The controller interface and gain validation.

A controller maps ``(t, measurement, setpoint)`` to the joint-side torque ``τ`` [N·m]
(the torque after the reduction gear; the plant saturates at the motor). Errors are
``e = q_d − q`` and ``ė = q̇_d − q̇`` with the *measured* ``q`` and estimated ``q̇``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import numpy as np

from t3kr_pin.dynamics import Dynamics
from t3kr_pin.errors import GainError
from t3kr_pin.signals import Measurement, Setpoint

__all__ = ["Measurement", "Setpoint", "Controller", "ModelBasedController", "gain"]


def gain(owner: str, name: str, value, n: int = 4, allow_zero: bool = True) -> np.ndarray:
    """Validate a diagonal gain: a scalar or ``n`` per-joint values, finite and ``>= 0`` (``> 0`` if not ``allow_zero``).

    Returns the ``(n,)`` diagonal.

    Raises:
        GainError: names ``owner`` and the gain, the value and what was expected.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    expected = f"a finite {'non-negative' if allow_zero else 'positive'} scalar or {n} per-joint values"
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (n,)):
        shape = "a string" if arr is None else f"shape {arr.shape}"
        raise GainError(f"{owner} gain '{name}' = {value!r} has {shape}; expected {expected}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise GainError(f"{owner} gain '{name}' = {value!r}; expected {expected}")
    return np.broadcast_to(arr, (n,)).astype(float).copy()


class Controller(ABC):
    """Base class: gains are fixed at construction, the internal state is reset explicitly.

    ``feedback_scale`` (where a controller takes it) multiplies its feedback torque, not its
    model-based terms. Table 2's gains act on the *motor* side when ``feedback_scale`` equals
    the gear ratio N: the feedback then produces a motor torque from joint errors, as the
    paper's Γ (plotted within the 28.9 N·m motor limit) does; with 1 they act on the joint side.
    """

    scale = 1.0

    def _set_scale(self, owner: str, value) -> None:
        self.scale = float(gain(owner, "feedback_scale", value, n=1, allow_zero=False)[0])

    #: Registry name (see :data:`control.CONTROLLERS`).
    name = "controller"
    #: Whether the controller uses a dynamics model.
    model_based = False

    def reset(self, t0: float, measurement: Measurement, setpoint: Setpoint) -> None:
        """Clear the internal state at the initial time ``t0`` [s]."""

    @abstractmethod
    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        """Joint-side torque [N·m] at time ``t`` [s]."""

    def set_payload(self, payload: float) -> None:
        """Tell the controller the carried payload [kg] (only model-based controllers use it)."""

    def compiled(self):
        """``(kind, gains, feedback_scale)`` for the simulator's compiled loop, or ``None``.

        A controller that returns ``None`` (the default) runs in the Python loop; one that
        describes itself here must compute exactly what its ``__call__`` does (tested).
        """
        return None

    def gains(self) -> dict[str, np.ndarray]:
        """The controller's gains by name (diagonals)."""
        return {k[3:]: v for k, v in vars(self).items() if k.startswith("_g_")}


class ModelBasedController(Controller):
    """A controller with a dynamics model (exact or Codourey, possibly with a parameter error).

    Args:
        model: Its :class:`~t3kr_pin.dynamics.Dynamics`.
    """

    model_based = True

    def __init__(self, model: Dynamics):
        if not isinstance(model, Dynamics):
            raise GainError(f"{type(self).__name__} needs a t3kr_pin Dynamics model, got {type(model).__name__}")
        self.model = model

    def set_payload(self, payload: float) -> None:
        if payload != self.model.payload:
            self.model = self.model.with_payload(payload)
