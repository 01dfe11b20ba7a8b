"""The controller interface, the base class that runs a compiled law, and gain validation.

A controller maps ``(t, measurement, setpoint)`` to the joint-side torque ``τ`` [N·m]
(the torque after the reduction gear; the plant saturates at the motor). Errors are
``e = q_d − q`` and ``ė = q̇_d − q̇`` with the *measured* ``q`` and estimated ``q̇``.

A controller's law is written once, as a :class:`~t3kr_pin.signals.CompiledLaw`:
:class:`LawController` evaluates its model through the :class:`~t3kr_pin.interfaces.Dynamics`
interface and calls the law; the simulator's compiled loop calls the same law.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from t3kr_pin.control.gains import GainSpec, gain, resolve_gains
from t3kr_pin.errors import GainError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.signals import CompiledLaw, Measurement, ModelPoint, Setpoint, is_compiled

__all__ = [
    "Measurement", "Setpoint", "CompiledLaw", "ModelPoint", "Controller", "LawController", "ModelBasedController", "GainSpec",
    "FEEDBACK_SCALE", "gain", "resolve_gains", "dof_count",
]

#: The factor on a law's feedback torque (see :class:`Controller`): a setting, not tuned; a scenario sets it to
#: the gear ratio for motor-side gains (Table 2's).
FEEDBACK_SCALE = GainSpec("feedback_scale", "1", 1.0, None, positive=True, per_joint=False,
                          doc="factor on the feedback torque; the gear ratio N makes joint errors give motor torques")


def dof_count(owner: str, dof) -> int:
    """A controller's number of actuated joints, validated (an integer >= 1)."""
    if isinstance(dof, bool) or not isinstance(dof, (int, np.integer)) or dof < 1:
        raise GainError(f"{owner}: dof = {dof!r}; expected the number of actuated joints, an integer >= 1")
    return int(dof)


class Controller(ABC):
    """Base class: gains are fixed at construction, the internal state is reset explicitly.

    ``feedback_scale`` (where a controller takes it) multiplies its feedback torque, not its
    model-based terms. Table 2's gains act on the *motor* side when ``feedback_scale`` equals
    the gear ratio N: the feedback then produces a motor torque from joint errors, as the
    paper's Γ (plotted within the 28.9 N·m motor limit) does; with 1 they act on the joint side.
    """

    scale = 1.0
    #: Registry name (see :data:`t3kr_pin.control.CONTROLLERS`).
    name = "controller"
    #: Whether the controller uses a dynamics model.
    model_based = False
    #: The declared gains (:class:`~t3kr_pin.control.gains.GainSpec`), in the constructor's keyword order.
    GAINS: tuple[GainSpec, ...] = ()

    @classmethod
    def gain_space(cls) -> dict[str, tuple[float, float]]:
        """``gain -> (low, high)`` that a tuner searches (log-uniformly): the declared gains with a tuning range."""
        return {s.name: s.tuning for s in cls.GAINS if s.tuning is not None}

    @classmethod
    def scaled_gains(cls, inertia: float, bandwidth: float) -> dict:
        """Gains for a robot other than the paper's: from its largest joint ``inertia`` at home [kg·m²] and a closed-loop
        ``bandwidth`` [rad/s] (each law says how; see :func:`~t3kr_pin.control.make_controller`)."""
        raise NotImplementedError(f"{cls.__name__} has no rule to scale its gains to a robot")

    @classmethod
    def default_gains(cls) -> dict[str, float]:
        """The declared defaults of the tuned gains (:meth:`gain_space`'s names): Table 2's where the paper gives them."""
        return {s.name: float(s.default) for s in cls.GAINS if s.tuning is not None}

    def reset(self, t0: float, measurement: Measurement, setpoint: Setpoint) -> None:
        """Clear the internal state at the initial time ``t0`` [s]."""

    @abstractmethod
    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        """Joint-side torque [N·m] at time ``t`` [s]."""

    def set_payload(self, payload: float) -> None:
        """Tell the controller the carried payload [kg] (only model-based controllers use it)."""

    def compiled_law(self):
        """``(law, gains)`` for the simulator's compiled loop, or ``None`` (then the Python loop runs).

        ``law`` is a :class:`~t3kr_pin.signals.CompiledLaw` whose ``step`` is compiled,
        ``gains`` the structure it reads.
        """
        return None

    def gains(self) -> dict[str, np.ndarray]:
        """The controller's gains by name (diagonals)."""
        return {k[3:]: v for k, v in vars(self).items() if k.startswith("_g_")}


class LawController(Controller):
    """A controller whose law is a :class:`~t3kr_pin.signals.CompiledLaw` (class attribute ``law``).

    Subclasses set ``law`` and implement :meth:`law_gains`; :meth:`reset` and :meth:`__call__`
    evaluate the model (if any) at the law's model point through the ``Dynamics``
    interface and call ``law.step``. The state lives in this object and is cleared by
    :meth:`reset`; the simulator deep-copies the controller, so a run never advances the
    caller's object.
    """

    law: CompiledLaw
    model = None

    def law_gains(self):
        """The gains structure ``law.step`` reads."""
        raise NotImplementedError

    def compiled_law(self):
        return (self.law, self.law_gains()) if is_compiled(self.law.step) else None

    def _evaluate(self, t, measurement: Measurement, setpoint: Setpoint, reset: bool) -> np.ndarray:
        q, v = np.asarray(measurement.q, dtype=float), np.asarray(measurement.qd, dtype=float)
        qd_d, qdd_d = np.asarray(setpoint.qd, dtype=float), np.asarray(setpoint.qdd, dtype=float)
        point = self.law.model_point
        if point == ModelPoint.MEASURED:
            M, C, G = self.model.terms(q, v)
        elif point == ModelPoint.DESIRED:
            M, C, G = self.model.terms(np.asarray(setpoint.q, dtype=float), qd_d)
        else:
            M, C, G = np.zeros((q.size, q.size)), np.zeros((q.size, q.size)), np.zeros(q.size)
        if reset:
            self._state = np.zeros(self.law.state_length(q.size))
        tau = np.zeros(q.size)
        e = np.asarray(setpoint.q, dtype=float) - q
        self.law.step(self.law_gains(), self._state, float(t), reset, e, qd_d - v, v, qd_d, qdd_d, M, C, G, tau)
        return tau

    def reset(self, t0: float, measurement: Measurement, setpoint: Setpoint) -> None:
        """Clear the state at ``t0`` [s] (the law initialises it from the errors at ``t0``)."""
        self._evaluate(t0, measurement, setpoint, True)

    def __call__(self, t: float, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        if not hasattr(self, "_state"):
            if self.law.state_length(np.size(measurement.q)):
                raise GainError(f"{type(self).__name__}: call reset(t0, measurement, setpoint) before the first sample")
            self._state = np.zeros(0)
        return self._evaluate(t, measurement, setpoint, False)


class ModelBasedController(LawController):
    """A controller with a dynamics model (exact or Codourey, possibly with a parameter error).

    Args:
        model: Its :class:`~t3kr_pin.interfaces.Dynamics`.
    """

    model_based = True

    def __init__(self, model: Dynamics):
        if not isinstance(model, Dynamics):
            raise GainError(f"{type(self).__name__} needs a t3kr_pin Dynamics model, got {type(model).__name__}")
        self.model = model

    def set_payload(self, payload: float) -> None:
        if payload != self.model.payload:
            self.model = self.model.with_payload(payload)
