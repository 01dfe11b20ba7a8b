"""Joint-space dynamics models behind one interface (:class:`Dynamics`).

Models are selected by name through :data:`MODELS` and, for ``"exact"``, an implementation
through :data:`BACKENDS`; use :meth:`t3kr_pin.T3KR.dynamics` to build one for the T3KR.
"""

from t3kr_pin.dynamics.base import Dynamics
from t3kr_pin.dynamics.closed_form import ClosedFormDynamics, CodoureyDynamics, CompiledModel
from t3kr_pin.dynamics.exact import ExactDynamics

__all__ = ["Dynamics", "ExactDynamics", "ClosedFormDynamics", "CodoureyDynamics", "CompiledModel", "MODELS", "BACKENDS"]

#: The one registry of model names (the robot, the plant, the CLI and scenarios read it), each with its meaning.
MODELS = {
    "exact": "the closed chain's rigid-body dynamics (URDF tree + loop closures; forearm rods as in T3KRParams)",
    "codourey": "the paper's simplified model, eqs. 1-4 (half of each forearm's mass at each end, no forearm inertia)",
}

#: Implementations of the ``"exact"`` model, equal to rounding (tests/test_dynamics.py).
BACKENDS = {
    "pinocchio": "Pinocchio's tree dynamics projected through the loop-closure Jacobian (ExactDynamics)",
    "closed_form": "equivalent point-mass forearms in compiled closed form (ClosedFormDynamics), several times faster",
}
