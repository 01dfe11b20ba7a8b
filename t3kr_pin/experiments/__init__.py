"""Layer 3: experiments built on the simulator's pure run function (scenarios, runs, reproduction, tuning)."""

from t3kr_pin.experiments.run import RunRecord, Throw, build_controller, plan_scenario, run, run_many
from t3kr_pin.experiments.scenario import PAPER_SCENARIOS, Scenario, load_scenario

__all__ = [
    "Scenario",
    "load_scenario",
    "PAPER_SCENARIOS",
    "plan_scenario",
    "build_controller",
    "run",
    "run_many",
    "RunRecord",
    "Throw",
]
