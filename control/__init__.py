"""Joint-space controllers behind one interface (:class:`Controller`), installed as ``t3kr_pin.control``.

Layer 1: imports the model layer's dynamics interface only. Each controller's law is one
compiled function (a :class:`CompiledLaw`), called by the controller object and by the
simulator's compiled loop alike. Add a controller with one module, one test module and one
line in :data:`CONTROLLERS`.
"""

from __future__ import annotations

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
    "make_controller",
]

#: Registry: name -> controller class (the CLI and scenario files read it).
CONTROLLERS = {cls.name: cls for cls in (PD, FFPD, PDPlus, ComputedTorque, RISE, ERISEPlus, ERISEPlusBounded)}


def make_controller(name: str, model: Dynamics | Robot | None = None, *, dof: int | None = None, **gains) -> Controller:
    """Build controller ``name`` with its gains and, if model-based, ``model``.

    Args:
        name: A key of :data:`CONTROLLERS`.
        model: The controller's :class:`~t3kr_pin.interfaces.Dynamics` (required by a model-based law), or a
            :class:`~t3kr_pin.interfaces.Robot`, whose exact dynamics the law then uses; either gives the number
            of actuated joints, for a law without a model too.
        dof: The number of actuated joints, for a law that has no model and is given none.
        **gains: Declared gains by name (the class's ``GAINS``); one not given takes its declared default
            (Table 2's where the paper gives one).

    Raises:
        GainError: unknown name (lists the valid ones), an unknown gain (lists the law's), a missing model
            or joint count, a ``dof`` that contradicts the model, or a bad gain.
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise GainError(f"unknown controller {name!r}; valid controllers: {sorted(CONTROLLERS)}") from None
    valid = [s.name for s in cls.GAINS]
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise GainError(f"controller {name!r} has no gain {unknown}; its gains: {valid}")
    if isinstance(model, Robot):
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
