"""The T3KR robot: its parameters' URDF and YAML, closed-form kinematics and dynamics (compiled
kernels), the paper's Codourey model, the CasADi form of the model, and :class:`T3KR`, which
assembles them over the generic closed chain of :mod:`t3kr_pin.chain`.
"""

from t3kr_pin.t3kr.closed_form import ClosedFormDynamics, CodoureyDynamics, CompiledModel
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.models import BACKENDS, DEFAULT_BACKEND, MODELS, Backend, Model
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["T3KR", "T3KRKinematics", "ClosedFormDynamics", "CodoureyDynamics", "CompiledModel", "MODELS", "BACKENDS", "Model", "Backend", "DEFAULT_BACKEND"]
