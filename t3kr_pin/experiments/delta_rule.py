"""Tuning δ of ERISE+ by the paper's procedure, step (v).

"Increase δ to improve the overall performance while keeping control input torques below
saturation" (section 5.4). As a rule that can be re-run: on a 1-2-5 grid, a value is
*admissible* when every given scenario runs without divergence and without a single
saturated sample; the chosen δ is the largest admissible value whose next grid value is
admissible too (one grid step, ×2–2.5, of margin from the stability limit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t3kr_pin.experiments.run import plan_scenario, pool_map, run
from t3kr_pin.experiments.scenario import Scenario
from t3kr_pin.params import T3KRParams

__all__ = ["DeltaTuning", "tune_delta", "delta_grid", "RULE"]

#: The selection rule, in words (printed with the tuning table).
RULE = (
    "admissible = every scenario runs without divergence or saturation; "
    "chosen = the largest admissible grid value whose next grid value is admissible too"
)


def delta_grid(lo_exp: int = 9, hi_exp: int = 14) -> tuple[float, ...]:
    """1-2-5 grid from 10**lo_exp to 10**hi_exp."""
    return tuple(m * 10.0**k for k in range(lo_exp, hi_exp) for m in (1, 2, 5)) + (10.0**hi_exp,)


@dataclass
class DeltaTuning:
    """The tuning table and its outcome.

    Attributes:
        rows: ``(delta, {scenario: (rmse_x_mm or nan, saturations or -1 if diverged)})`` per grid value.
        chosen: The δ the rule picks (0 if none is admissible).
        rule: The rule, in words.
    """

    rows: list
    chosen: float
    rule: str = RULE


def _evaluate(args):
    sc, delta, params, planned = args
    gains = {k: dict(v) for k, v in sc.gains.items()}
    gains.setdefault("erise+", {})["delta"] = delta
    rec = run(sc.replace(gains=gains), "erise+", params, planned, keep_result=False)
    if rec.failed:  # diverged or blew up: inadmissible
        return float("nan"), -1
    return rec.metrics.rmse_x_mm, rec.metrics.saturations


def tune_delta(scenarios: list[Scenario], grid=None, params: T3KRParams | None = None, workers: int = 2):
    """Apply the rule of this module to ``scenarios`` over ``grid`` (default :func:`delta_grid`).

    ``params`` is the robot, ``workers`` the number of processes.
    """
    grid = tuple(grid or delta_grid())
    planned = {sc.name: plan_scenario(sc, params) for sc in scenarios}
    tasks = [(sc, d, params, planned[sc.name]) for d in grid for sc in scenarios]
    if workers > 1:
        out = list(pool_map(_evaluate, tasks, workers))
    else:
        out = [_evaluate(t) for t in tasks]
    rows, k = [], 0
    for d in grid:
        row = {}
        for sc in scenarios:
            row[sc.name] = out[k]
            k += 1
        rows.append((d, row))
    ok = [all(sat == 0 and np.isfinite(r) for r, sat in row.values()) for _, row in rows]
    chosen = 0.0
    for i, (d, _) in enumerate(rows):
        if ok[i] and (i + 1 == len(rows) or ok[i + 1]):
            chosen = d
    return DeltaTuning(rows, chosen)
