"""Layer 2: closed-loop simulation (plant, sensors, fixed-rate loop, results and metrics).

Controllers and references are used through their interface (duck typing); this package
imports neither :mod:`control`'s controllers nor :mod:`trajectories`.
"""

from .loop import simulate
from .plant import PLANT_MODELS, Plant
from .result import Metrics, SimResult
from .sensors import VelocityEstimator

__all__ = ["simulate", "Plant", "PLANT_MODELS", "SimResult", "Metrics", "VelocityEstimator"]
