"""The T3KR's dynamics models by name: the one registry of model names (the robot, the plant, the
CLI and scenarios read it) and of the exact model's implementations, with the one default backend.

Build one with :meth:`t3kr_pin.T3KR.dynamics`. :class:`Model` and :class:`Backend` are string
enums: ``Model.EXACT == "exact"``, so a name read from a file or the command line is a valid key.
"""

from enum import StrEnum

__all__ = ["Model", "Backend", "MODELS", "BACKENDS", "DEFAULT_BACKEND"]


class Model(StrEnum):
    """A dynamics model of the T3KR."""

    #: The closed chain's rigid-body dynamics.
    EXACT = "exact"
    #: The paper's simplified model (eqs. 1–4).
    CODOUREY = "codourey"


class Backend(StrEnum):
    """An implementation of :attr:`Model.EXACT`."""

    #: Equivalent point-mass forearms in compiled closed form (:class:`~t3kr_pin.t3kr.closed_form.ClosedFormDynamics`).
    CLOSED_FORM = "closed_form"
    #: Pinocchio's tree dynamics projected through the loop closure (:class:`~t3kr_pin.chain.dynamics.ExactDynamics`).
    PINOCCHIO = "pinocchio"


#: The one registry of model names (the robot, the plant, the CLI and scenarios read it), each with its meaning.
MODELS = {
    Model.EXACT: "the closed chain's rigid-body dynamics (URDF tree + loop closures; forearm rods as in T3KRParams)",
    Model.CODOUREY: "the paper's simplified model, eqs. 1-4 (half of each forearm's mass at each end, no forearm inertia)",
}

#: Implementations of the ``"exact"`` model, equal to rounding (tests/t3kr/test_dynamics.py).
BACKENDS = {
    Backend.PINOCCHIO: "Pinocchio's tree dynamics projected through the loop-closure Jacobian (ExactDynamics)",
    Backend.CLOSED_FORM: "equivalent point-mass forearms in compiled closed form (ClosedFormDynamics), several times faster",
}

#: The one default implementation of the exact model, for the robot's models and the simulated plant alike.
DEFAULT_BACKEND = Backend.CLOSED_FORM
