"""Layer 1½: dynamic identification — exciting motions, measurement processing, estimation.

Pure functions of arrays and models (no simulation here: :mod:`t3kr_pin.experiments.identify`
measures with the simulator and calls these).
"""

from t3kr_pin.identification.estimation import (
    ConsistentSolution,
    Estimate,
    bounded_least_squares,
    consistent_chain_parameters,
    pseudo_inertia,
    torque_shares,
    weighted_least_squares,
)
from t3kr_pin.identification.excitation import ExcitationLimits, FourierExcitation, OptimisedExcitation, optimise_excitation
from t3kr_pin.identification.processing import Samples, prepare

__all__ = [
    "Estimate", "weighted_least_squares", "bounded_least_squares", "consistent_chain_parameters", "ConsistentSolution",
    "pseudo_inertia", "torque_shares", "FourierExcitation", "ExcitationLimits", "OptimisedExcitation",
    "optimise_excitation", "Samples", "prepare",
]
