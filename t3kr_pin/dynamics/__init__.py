"""Joint-space dynamics models behind one interface (:class:`Dynamics`).

Models are selected by name through :data:`MODELS` (``"exact"``, ``"codourey"``); use
:meth:`t3kr_pin.T3KR.dynamics` to build one for the T3KR.
"""

from .base import Dynamics
from .closed_form import ClosedFormDynamics, CodoureyDynamics
from .exact import ExactDynamics

__all__ = ["Dynamics", "ExactDynamics", "ClosedFormDynamics", "CodoureyDynamics", "MODELS"]

#: Registry of model names (the CLI and scenarios read it).
MODELS = ("exact", "codourey")
