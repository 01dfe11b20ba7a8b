"""Layer 2: closed-loop simulation (plant, sensors, fixed-rate loop, results and metrics).

Controllers and references are used through their interface (duck typing); this package
imports neither :mod:`t3kr_pin.control` nor :mod:`t3kr_pin.trajectories`. Its compiled
kernels are in :mod:`t3kr_pin.sim.kernels`.
"""

from t3kr_pin.sim.consistent import zoh_consistent
from t3kr_pin.sim.loop import simulate
from t3kr_pin.sim.plant import ChainPlant, Plant, T3KRPlant
from t3kr_pin.sim.result import Metrics, SimRelease, SimResult

__all__ = ["simulate", "Plant", "T3KRPlant", "ChainPlant", "SimResult", "SimRelease", "Metrics", "zoh_consistent"]
