"""Studies beyond Table 3: Monte-Carlo robustness and equal-budget gain tuning, on Dask.

:mod:`~t3kr_pin.experiments.perturbations` declares what is perturbed and draws each case from
``(seed, case index)``; :mod:`~t3kr_pin.experiments.studies.montecarlo` runs the controllers on the cases;
:mod:`~t3kr_pin.experiments.studies.tuning` tunes gains with Optuna on training cases and judges them on
held-out ones; :mod:`~t3kr_pin.experiments.studies.cluster` gives the Dask client they run on.
"""

from t3kr_pin.experiments.perturbations import DEFAULTS, PERTURBATIONS, Case, Perturbations, draw_case
from t3kr_pin.experiments.studies.cluster import dask_client
from t3kr_pin.experiments.studies.montecarlo import MonteCarloStudy, montecarlo, run_case, summarize
from t3kr_pin.experiments.studies.tuning import TuningResult, gain_space, heldout_cases, heldout_rows, training_cases, tune

__all__ = [
    "dask_client",
    "MonteCarloStudy",
    "montecarlo",
    "run_case",
    "summarize",
    "PERTURBATIONS",
    "DEFAULTS",
    "Perturbations",
    "Case",
    "draw_case",
    "TuningResult",
    "gain_space",
    "tune",
    "training_cases",
    "heldout_cases",
    "heldout_rows",
]
