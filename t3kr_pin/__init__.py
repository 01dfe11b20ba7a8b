"""t3kr-pin: model, simulate and control the T3KR parallel robot with Pinocchio.

Layer 0 (this package's top level): parameters, errors, the generic closed-chain loader,
loop closure, kinematics and dynamics. Simulation (:mod:`t3kr_pin.sim`) and applications
(:mod:`t3kr_pin.experiments`, :mod:`t3kr_pin.cli`) live in subpackages imported on demand.
"""

from importlib import import_module

from t3kr_pin.errors import (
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

# The rest is imported on first use (PEP 562): ``import t3kr_pin`` costs no Pinocchio or numba
# import, so the command line starts inside its own Ctrl-C handler and ``t3kr --help`` is quick.
_LAZY = {
    "ClosedChain": ".closed_chain",
    "MODELS": ".dynamics",
    "ClosedFormDynamics": ".dynamics",
    "CodoureyDynamics": ".dynamics",
    "Dynamics": ".dynamics",
    "ExactDynamics": ".dynamics",
    "T3KRKinematics": ".kinematics",
    "ClosedChainModel": ".loader",
    "Loop": ".loader",
    "build_closed_chain": ".loader",
    "load_closed_chain": ".loader",
    "MjcfExport": ".mjcf",
    "export_mjcf": ".mjcf",
    "FailureCriteria": ".params",
    "PlantParams": ".params",
    "T3KRParams": ".params",
    "describe": ".params",
    "T3KR": ".robot",
}


def __getattr__(name: str):
    """Import a public name of the package on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
