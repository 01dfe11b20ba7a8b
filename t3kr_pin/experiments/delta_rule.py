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

__all__ = ["DeltaTuning", "tune_delta", "delta_grid", "RULE", "DeltaBoundary", "delta_boundary"]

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


@dataclass(frozen=True)
class DeltaBoundary:
    """Where ERISE+ stops working as δ grows (:func:`delta_boundary`).

    Attributes:
        stable, unstable: The bracket [N·m/(rad³·s)]: the run at ``stable`` passes, the run at ``unstable`` fails.
        failure: Why the run at ``unstable`` failed (the failure criterion and its time).
        max_error: Largest joint-error norm ‖e‖ [rad] of the run at ``stable``.
        rms_error: RMS of the joint-error norm [rad] of the run at ``stable``.
    """

    stable: float
    unstable: float
    failure: str
    max_error: float
    rms_error: float

    @property
    def product(self) -> float:
        """``δ·‖e‖²max`` at the stable end [N·m/(rad·s)]: the δ term's gain on ``e2`` at the worst error (before the feedback scale)."""
        return self.stable * self.max_error**2


def delta_boundary(scenario: Scenario, planned=None, low: float = 1e9, high: float = 1e16, steps: int = 10,
                   params: T3KRParams | None = None) -> DeltaBoundary:
    """Bisect (on log δ) for the smallest δ at which ERISE+ fails on ``scenario`` (any failure criterion).

    Args:
        scenario: The scenario (its gains for ERISE+ apart from δ, its model and plant).
        planned: ``(plan, reference)`` from :func:`~t3kr_pin.experiments.run.plan_scenario`, to reuse.
        low, high: The starting bracket [N·m/(rad³·s)]: ``low`` must pass and ``high`` fail.
        steps: Bisections: the bracket's ratio ends at ``(high/low)**(1/2**steps)``.
        params: The nominal robot (default :class:`~t3kr_pin.params.T3KRParams`).

    Raises:
        ParameterError: ``low`` fails or ``high`` passes (no bracket), or ``steps`` < 0.
    """
    from t3kr_pin.errors import ParameterError

    if not (isinstance(steps, int) and steps >= 0 and 0 < low < high):
        raise ParameterError(f"delta_boundary: low = {low!r}, high = {high!r}, steps = {steps!r}; expected 0 < low < high, steps >= 0")
    planned = planned or plan_scenario(scenario, params)

    def attempt(delta):
        gains = {k: dict(v) for k, v in scenario.gains.items()}
        gains.setdefault("erise+", {})["delta"] = float(delta)
        return run(scenario.replace(gains=gains), "erise+", params, planned, keep_result=True)

    good, bad = attempt(low), attempt(high)
    if good.failed or not bad.failed:
        which = f"low = {low:g} fails ({good.failure})" if good.failed else f"high = {high:g} passes"
        raise ParameterError(f"delta_boundary on {scenario.name}: {which}; expected a bracket (low passes, high fails)")
    for _ in range(steps):
        mid = float(np.sqrt(low * high))
        rec = attempt(mid)
        if rec.failed:
            high, bad = mid, rec
        else:
            low, good = mid, rec
    e = np.linalg.norm(good.result.q_d - good.result.q, axis=1)
    return DeltaBoundary(float(low), float(high), bad.failure, float(e.max()), float(np.sqrt(np.mean(e**2))))

