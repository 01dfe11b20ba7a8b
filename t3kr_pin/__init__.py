"""t3kr-pin: model, simulate and control the T3KR parallel robot with Pinocchio.

Layer 0 (this package's top level): parameters, errors, the generic closed-chain loader,
loop closure, kinematics and dynamics. Simulation (:mod:`t3kr_pin.sim`) and applications
(:mod:`t3kr_pin.experiments`, :mod:`t3kr_pin.cli`) live in subpackages imported on demand.
"""

from .closed_chain import ClosedChain
from .dynamics import MODELS, ClosedFormDynamics, CodoureyDynamics, Dynamics, ExactDynamics
from .errors import (
    ArgumentError,
    ExportError,
    GainError,
    IdleFreedomWarning,
    LoopClosureError,
    ModelFileError,
    ModelFileWarning,
    ParameterError,
    PlanningError,
    ScenarioError,
    SimulationError,
    T3KRError,
    TrajectoryError,
    WorkspaceError,
)
from .kinematics import T3KRKinematics
from .loader import ClosedChainModel, Loop, build_closed_chain, load_closed_chain
from .mjcf import MjcfExport, export_mjcf
from .params import FailureCriteria, PlantParams, T3KRParams, describe
from .robot import T3KR

__all__ = [
    "T3KR",
    "T3KRParams",
    "PlantParams",
    "FailureCriteria",
    "describe",
    "T3KRKinematics",
    "ClosedChain",
    "ClosedChainModel",
    "Loop",
    "load_closed_chain",
    "build_closed_chain",
    "export_mjcf",
    "MjcfExport",
    "Dynamics",
    "ExactDynamics",
    "ClosedFormDynamics",
    "CodoureyDynamics",
    "MODELS",
    "T3KRError",
    "ModelFileError",
    "LoopClosureError",
    "WorkspaceError",
    "ParameterError",
    "GainError",
    "IdleFreedomWarning",
    "ModelFileWarning",
    "TrajectoryError",
    "PlanningError",
    "SimulationError",
    "ScenarioError",
    "ExportError",
    "ArgumentError",
]

__version__ = "0.1.0"
