"""Reproduce Table 3 of the paper: both scenarios × RISE, FFPD, ERISE+, side by side with the paper.

Two plant variants: ``"exact"`` (the default: the closed chain with realistic forearm
inertia) and ``"codourey"`` (paper-faithful: the plant *is* the Codourey model, with only
the perturbations the paper lists). The controllers use the Codourey model with +25 % on
I_arm in both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t3kr_pin.experiments.run import run_many
from t3kr_pin.experiments.scenario import PAPER_SCENARIOS, Scenario, load_scenario

__all__ = ["PAPER_TABLE3", "PAPER_IMPROVEMENT", "CONTROLLERS", "Reproduction", "reproduce", "table_rows", "error_budget", "BUDGET_EFFECTS"]

#: The paper's Table 3: (scenario, controller) -> (RMSE_x [mm], RMSE_q [deg]).
PAPER_TABLE3 = {
    ("scenario1", "rise"): (0.0736, 0.0073),
    ("scenario1", "ffpd"): (0.0256, 0.0037),
    ("scenario1", "erise+"): (0.0127, 0.0020),
    ("scenario2", "rise"): (0.1393, 0.0180),
    ("scenario2", "ffpd"): (0.0377, 0.0073),
    ("scenario2", "erise+"): (0.0259, 0.0052),
}
#: The paper's improvements of ERISE+ [%]: (scenario, reference controller) -> (Cartesian, joint).
PAPER_IMPROVEMENT = {
    ("scenario1", "rise"): (82.7, 72.6),
    ("scenario1", "ffpd"): (50.3, 45.9),
    ("scenario2", "rise"): (81.4, 71.1),
    ("scenario2", "ffpd"): (31.3, 28.7),
}
#: The three controllers of Table 3.
CONTROLLERS = ("rise", "ffpd", "erise+")


@dataclass
class Reproduction:
    """All runs of a reproduction.

    Attributes:
        records: :class:`RunRecord` by ``(variant, scenario, controller)``.
        scenarios: The :class:`Scenario` objects by name.
        variants: Plant variants run (``"exact"``, ``"codourey"``).
    """

    records: dict
    scenarios: dict
    variants: tuple = ("exact",)

    def ordering(self) -> dict:
        """``(variant, scenario, space) -> bool | None``: does ERISE+ < FFPD < RISE hold (None: a run failed)?"""
        out = {}
        for v in self.variants:
            for s in self.scenarios:
                recs = [self.records[v, s, c] for c in ("erise+", "ffpd", "rise")]
                for space, attr in (("cartesian", "rmse_x_mm"), ("joint", "rmse_q_deg")):
                    if any(r.failed for r in recs):
                        out[v, s, space] = None
                        continue
                    e, f, r = (getattr(rec.metrics, attr) for rec in recs)
                    out[v, s, space] = bool(e < f < r)
        return out


def reproduce(variants=("exact", "codourey"), scenarios=PAPER_SCENARIOS, workers=None, keep_result=True, progress=False) -> Reproduction:
    """Run the paper's comparison.

    Args:
        variants: Plant models to run (``"exact"`` default, ``"codourey"`` paper-faithful).
        scenarios: Scenario names or :class:`Scenario` objects.
        workers: Processes (default: all cores).
        keep_result: Keep the time series (needed for figures).
        progress: Progress bar.
    """
    loaded = {}
    for s in scenarios:
        sc = s if isinstance(s, Scenario) else load_scenario(s)
        loaded[sc.name] = sc
    jobs, keys = [], []
    for v in variants:
        for name, sc in loaded.items():
            scv = sc.replace(plant_model=v)
            for c in CONTROLLERS:
                jobs.append((scv, c))
                keys.append((v, name, c))
    recs = run_many(jobs, workers=workers, keep_result=keep_result, progress=progress)
    return Reproduction(dict(zip(keys, recs)), loaded, tuple(variants))


def _imp(ours: float, ref: float) -> float:
    return 100.0 * (ref - ours) / ref


def table_rows(rep: Reproduction) -> list[dict]:
    """Rows of the reproduction ``rep``: one per (variant, scenario, controller) plus improvement rows, ours beside the paper's.

    A failed run's row has ``failed`` true, its ``failure`` and no figures (``None``); an
    improvement row involving it has none either.
    """
    rows = []
    for v in rep.variants:
        for s in rep.scenarios:
            recs = {c: rep.records[v, s, c] for c in CONTROLLERS}
            for c in CONTROLLERS:
                px, pq = PAPER_TABLE3[s, c]
                rec = recs[c]
                row = {"variant": v, "scenario": s, "row": c, "failed": rec.failed, "failure": rec.failure,
                       "warnings": "; ".join(rec.warnings)}
                m = None if rec.failed else rec.metrics
                row.update(
                    {
                        "rmse_x_mm": m and m.rmse_x_mm, "paper_rmse_x_mm": px, "ratio_x": m and m.rmse_x_mm / px,
                        "rmse_q_deg": m and m.rmse_q_deg, "paper_rmse_q_deg": pq, "ratio_q": m and m.rmse_q_deg / pq,
                        "torque_peak_motor": m and m.torque_peak_motor, "saturations": m and m.saturations,
                        "energy_J": m and m.energy,
                        "mean_miss_mm": m and 1e3 * float(np.mean([t.simulated_miss for t in rec.throws])),
                    }
                )
                rows.append(row)
            for ref in ("rise", "ffpd"):
                ix, iq = PAPER_IMPROVEMENT[s, ref]
                ok = not (recs["erise+"].failed or recs[ref].failed)
                e, r = recs["erise+"].metrics, recs[ref].metrics
                rows.append(
                    {
                        "variant": v, "scenario": s, "row": f"IMP w.r.t {ref.upper()}", "failed": not ok,
                        "imp_x_pct": _imp(e.rmse_x_mm, r.rmse_x_mm) if ok else None, "paper_imp_x_pct": ix,
                        "imp_q_pct": _imp(e.rmse_q_deg, r.rmse_q_deg) if ok else None, "paper_imp_q_pct": iq,
                    }
                )
    return rows


#: Effects switched off one at a time by :func:`error_budget`: name -> scenario changes.
BUDGET_EFFECTS = {
    "all effects (default)": {},
    "no I_arm error": {"plant": {"arm_inertia_error": 0.0}},
    "payload told to the controller": {"inform_payload": True},
    "exact model in the controller": {"controller_model": "exact"},
    "no friction": {"plant": {"coulomb_friction": 0.0, "viscous_friction": 0.0}},
    "no measurement noise": {"plant": {"noise_std": 0.0}},
    "sampling 0.1 ms": {"plant": {"control_period": 1e-4, "substeps": 1}},
}


def error_budget(scenarios=PAPER_SCENARIOS, workers=None, progress=False) -> list[dict]:
    """RMSE of each controller with one modelled effect switched off at a time.

    Runs every scenario of ``scenarios`` (names or objects) on ``workers`` processes, with a
    ``progress`` bar if asked.

    Returns rows ``{scenario, effect, controller, failed, failure, rmse_x_mm, rmse_q_deg, change_x_pct}``
    where ``change_x_pct`` is the change of RMSE_x from the default when the effect is switched off
    [%]: −46 means the effect made 46 % of the default error (figures ``None`` where a run failed).
    """
    jobs, keys = [], []
    for s in scenarios:
        base = s if isinstance(s, Scenario) else load_scenario(s)
        for effect, change in BUDGET_EFFECTS.items():
            sc = base.replace(**change)
            for c in CONTROLLERS:
                jobs.append((sc, c))
                keys.append((base.name, effect, c))
    recs = dict(zip(keys, run_many(jobs, workers=workers, keep_result=False, progress=progress)))
    rows = []
    for (s, effect, c), rec in recs.items():
        base = recs[s, "all effects (default)", c]
        ok = not (rec.failed or base.failed)
        rows.append(
            {
                "scenario": s, "effect": effect, "controller": c, "failed": rec.failed, "failure": rec.failure,
                "rmse_x_mm": None if rec.failed else rec.metrics.rmse_x_mm,
                "rmse_q_deg": None if rec.failed else rec.metrics.rmse_q_deg,
                "change_x_pct": 100.0 * (rec.metrics.rmse_x_mm - base.metrics.rmse_x_mm) / base.metrics.rmse_x_mm if ok else None,
            }
        )
    return rows
