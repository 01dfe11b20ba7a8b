"""Any closed chain written as a spanning-tree URDF plus a loop-closure YAML (Gepetto's
example-parallel-robots convention): checks of the files, the loader, loop closure at position,
velocity and acceleration level, Pinocchio's dynamics projected to the actuated coordinates, the
torque regressor and its base parameters, and the MJCF export. Nothing here knows the T3KR (that is :mod:`t3kr_pin.t3kr`).
"""

from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.dynamics import ExactDynamics
from t3kr_pin.chain.loader import PASSIVE_MOMENTUM_RATIO, build_closed_chain, load_closed_chain
from t3kr_pin.chain.mjcf import INTEGRATORS, MjcfExport, export_mjcf
from t3kr_pin.chain.model import LOOP_TYPES, ClosedChainModel, IdleFreedom, Loop, frame_id
from t3kr_pin.chain.regressor import BaseParameters, ChainRegressor, base_parameters

__all__ = [
    "ClosedChainModel", "Loop", "IdleFreedom", "LOOP_TYPES", "frame_id", "load_closed_chain", "build_closed_chain",
    "PASSIVE_MOMENTUM_RATIO", "ClosedChain", "ExactDynamics", "export_mjcf", "MjcfExport", "INTEGRATORS",
    "ChainRegressor", "BaseParameters", "base_parameters",
]
