"""Motion planning for pick-and-throw: S-curves, release planning, ballistic flight, joint references.

Layer 1: imports the model layer (:mod:`t3kr_pin`) only.
"""

from .ballistic import Flight, fly, release_velocity, sampled_release_misses
from .cycle import CycleSpec, PickAndThrowPlan, plan_cycle
from .limits import Limits
from .reference import JointReference, joint_reference
from .release import Release, plan_release
from .scurve import Segment, plan_segment
from .topp import TimeOptimalPlan, time_optimal_cycle
from .optimal import OptimalCyclePlan, minimum_time_cycle

__all__ = [
    "Limits",
    "Segment",
    "plan_segment",
    "Flight",
    "fly",
    "release_velocity",
    "sampled_release_misses",
    "Release",
    "plan_release",
    "CycleSpec",
    "PickAndThrowPlan",
    "plan_cycle",
    "JointReference",
    "joint_reference",
    "TimeOptimalPlan",
    "time_optimal_cycle",
    "OptimalCyclePlan",
    "minimum_time_cycle",
]
