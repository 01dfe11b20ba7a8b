"""Joint-space controllers behind one interface (:class:`Controller`), installed as ``t3kr_pin.control``.

Layer 1: imports the model layer's dynamics interface only. Each controller's law is one
compiled function (a :class:`CompiledLaw`), called by the controller object and by the
simulator's compiled loop alike. Add a controller with one module, one test module and one
line in :data:`CONTROLLERS`.
"""

from __future__ import annotations

import numpy as np

from t3kr_pin.control.base import CompiledLaw, Controller, LawController, Measurement, ModelBasedController, ModelPoint, Setpoint
from t3kr_pin.control.gains import GainSpec, gain
from t3kr_pin.control.model_based import ComputedTorque, PDPlus
from t3kr_pin.control.pd import FFPD, PD
from t3kr_pin.control.rise import RISE, ERISEPlus, ERISEPlusBounded
from t3kr_pin.errors import GainError
from t3kr_pin.interfaces import Dynamics, Robot

__all__ = [
    "Controller",
    "LawController",
    "ModelBasedController",
    "CompiledLaw",
    "ModelPoint",
    "Measurement",
    "Setpoint",
    "gain",
    "GainSpec",
    "PD",
    "FFPD",
    "PDPlus",
    "ComputedTorque",
    "RISE",
    "ERISEPlus",
    "ERISEPlusBounded",
    "CONTROLLERS",
    "DEFAULT_BANDWIDTH",
    "controller_class",
    "make_controller",
    "scaled_gains",
]

#: The closed-loop bandwidth [rad/s] gains are scaled to for a robot whose gains are not the paper's (assumed: what
#: ``tools/check_collection.py`` ran the collection's robots with; a critically damped joint settles in ~60 ms).
DEFAULT_BANDWIDTH = 100.0

#: Registry: name -> controller class (the CLI and scenario files read it).
CONTROLLERS = {cls.name: cls for cls in (PD, FFPD, PDPlus, ComputedTorque, RISE, ERISEPlus, ERISEPlusBounded)}


def controller_class(name: str) -> type[Controller]:
    """The class of controller ``name`` (a key of :data:`CONTROLLERS`).

    Raises:
        GainError: an unknown name (lists the valid ones).
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise GainError(f"unknown controller {name!r}; valid controllers: {sorted(CONTROLLERS)}") from None


def scaled_gains(name: str, robot: Robot, bandwidth: float = DEFAULT_BANDWIDTH) -> dict:
    """Gains of controller ``name`` scaled to ``robot``: its largest diagonal joint inertia at home ``m``
    [kg·m²] and the closed-loop ``bandwidth`` ω [rad/s] (each law's ``scaled_gains`` rule: PD-like laws
    ``kp = m ω²``, ``kd = 2 m ω``; computed torque ``ω²``, ``2ω``; the RISE family the same stiffness, δ = 0).

    Raises:
        GainError: an unknown controller, or a bandwidth that is not a finite number > 0.
    """
    cls = controller_class(name)
    if not (isinstance(bandwidth, (int, float)) and 0 < bandwidth < float("inf")):
        raise GainError(f"scaled_gains: bandwidth = {bandwidth!r} rad/s; expected a finite number > 0")
    m = float(np.max(np.diag(robot.dynamics("exact").mass_matrix(robot.home))))
    return cls.scaled_gains(m, float(bandwidth))


def make_controller(name: str, model: Dynamics | Robot | None = None, *, dof: int | None = None, **gains) -> Controller:
    """Build controller ``name`` with its gains and, if model-based, ``model``.

    Args:
        name: A key of :data:`CONTROLLERS`.
        model: The controller's :class:`~t3kr_pin.interfaces.Dynamics` (required by a model-based law), or a
            :class:`~t3kr_pin.interfaces.Robot`, whose exact dynamics the law then uses; either gives the number
            of actuated joints, for a law without a model too.
        dof: The number of actuated joints, for a law that has no model and is given none.
        **gains: Declared gains by name (the class's ``GAINS``). One not given takes the declared default
            (Table 2's where the paper gives one) for the T3KR or a bare Dynamics, and for any other
            :class:`~t3kr_pin.interfaces.Robot` its value from :func:`scaled_gains` (the robot's inertia at home,
            :data:`DEFAULT_BANDWIDTH`): the T3KR's gains never apply silently to another robot.

    Raises:
        GainError: unknown name (lists the valid ones), an unknown gain (lists the law's), a missing model
            or joint count, a ``dof`` that contradicts the model, or a bad gain.
    """
    cls = controller_class(name)
    valid = [s.name for s in cls.GAINS]
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise GainError(f"controller {name!r} has no gain {unknown}; its gains: {valid}")
    if isinstance(model, Robot):
        if not model.paper_gains:
            gains = {**scaled_gains(name, model), **gains}
        model = model.dynamics("exact")
    if model is not None and not isinstance(model, Dynamics):
        raise GainError(f"controller {name!r}: model is a {type(model).__name__}; expected a t3kr_pin Dynamics or Robot")
    if model is not None and dof is not None and dof != model.n:
        raise GainError(f"controller {name!r}: dof = {dof!r}, but its model has {model.n} actuated joints")
    if cls.model_based:
        if model is None:
            raise GainError(f"controller {name!r} is model-based and needs a dynamics model")
        return cls(model, **gains)
    n = model.n if model is not None else dof
    if n is None:
        raise GainError(f"controller {name!r} needs the number of actuated joints: pass its model or dof=N")
    return cls(**gains, dof=n)
