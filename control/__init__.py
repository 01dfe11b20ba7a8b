"""Joint-space controllers behind one interface (:class:`Controller`), installed as ``t3kr_pin.control``.

Layer 1: imports the model layer's dynamics interface only. Each controller's law is one
compiled function (a :class:`CompiledLaw`), called by the controller object and by the
simulator's compiled loop alike. Add a controller with one module, one test module and one
line in :data:`CONTROLLERS`.
"""

from __future__ import annotations

import inspect

from t3kr_pin.control.base import CompiledLaw, Controller, LawController, Measurement, ModelBasedController, ModelPoint, Setpoint, gain
from t3kr_pin.control.model_based import ComputedTorque, PDPlus
from t3kr_pin.control.pd import FFPD, PD
from t3kr_pin.control.rise import RISE, ERISEPlus, ERISEPlusBounded
from t3kr_pin.errors import GainError
from t3kr_pin.interfaces import Dynamics

__all__ = [
    "Controller",
    "LawController",
    "ModelBasedController",
    "CompiledLaw",
    "ModelPoint",
    "Measurement",
    "Setpoint",
    "gain",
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


def make_controller(name: str, model: Dynamics | None = None, **gains) -> Controller:
    """Build controller ``name`` with its gains (defaults: Table 2) and, if model-based, ``model``.

    Raises:
        GainError: unknown name (lists the valid ones), missing model, or a bad gain.
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise GainError(f"unknown controller {name!r}; valid controllers: {sorted(CONTROLLERS)}") from None
    valid = [p for p in inspect.signature(cls).parameters if p != "model"]
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise GainError(f"controller {name!r} has no gain {unknown}; its gains: {valid}")
    if cls.model_based:
        if model is None:
            raise GainError(f"controller {name!r} is model-based and needs a dynamics model")
        return cls(model, **gains)
    return cls(**gains)
