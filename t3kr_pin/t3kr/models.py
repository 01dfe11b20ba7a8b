"""The T3KR's dynamics models by name: the one registry of model names (the robot, the plant, the
CLI and scenarios read it) and of the exact model's implementations.

Build one with :meth:`t3kr_pin.T3KR.dynamics`.
"""

__all__ = ["MODELS", "BACKENDS"]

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
