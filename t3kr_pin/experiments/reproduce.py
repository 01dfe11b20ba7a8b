"""Reproduce Table 3 of the paper: both scenarios × RISE, FFPD, ERISE+, side by side with the paper.

Two plant variants: ``"exact"`` (the default: the closed chain with realistic forearm
inertia) and ``"codourey"`` (paper-faithful: the plant *is* the Codourey model, with only
the perturbations the paper lists). The controllers use the Codourey model with +25 % on
I_arm in both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .run import run_many
from .scenario import PAPER_SCENARIOS, Scenario, load_scenario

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
        """``(variant, scenario, space) -> bool``: does ERISE+ < FFPD < RISE hold?"""
        out = {}
        for v in self.variants:
            for s in self.scenarios:
                for space, attr in (("cartesian", "rmse_x_mm"), ("joint", "rmse_q_deg")):
                    e, f, r = (getattr(self.records[v, s, c].metrics, attr) for c in ("erise+", "ffpd", "rise"))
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
    """Rows of the reproduction ``rep``: one per (variant, scenario, controller) plus improvement rows, ours beside the paper's."""
    rows = []
    for v in rep.variants:
        for s in rep.scenarios:
            m = {c: rep.records[v, s, c].metrics for c in CONTROLLERS}
            for c in CONTROLLERS:
                px, pq = PAPER_TABLE3[s, c]
                rec = rep.records[v, s, c]
                rows.append(
                    {
                        "variant": v, "scenario": s, "row": c,
                        "rmse_x_mm": m[c].rmse_x_mm, "paper_rmse_x_mm": px, "ratio_x": m[c].rmse_x_mm / px,
                        "rmse_q_deg": m[c].rmse_q_deg, "paper_rmse_q_deg": pq, "ratio_q": m[c].rmse_q_deg / pq,
                        "torque_peak_motor": m[c].torque_peak_motor, "saturations": m[c].saturations,
                        "energy_J": m[c].energy,
                        "mean_miss_mm": 1e3 * float(np.mean([t.simulated_miss for t in rec.throws])),
                    }
                )
            for ref in ("rise", "ffpd"):
                ix, iq = PAPER_IMPROVEMENT[s, ref]
                rows.append(
                    {
                        "variant": v, "scenario": s, "row": f"IMP w.r.t {ref.upper()}",
                        "imp_x_pct": _imp(m["erise+"].rmse_x_mm, m[ref].rmse_x_mm), "paper_imp_x_pct": ix,
                        "imp_q_pct": _imp(m["erise+"].rmse_q_deg, m[ref].rmse_q_deg), "paper_imp_q_pct": iq,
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

    Returns rows ``{scenario, effect, controller, rmse_x_mm, rmse_q_deg, share_x_pct}`` where
    ``share_x_pct`` is the part of the default RMSE_x that disappears without the effect.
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
        base = recs[s, "all effects (default)", c].metrics.rmse_x_mm
        rows.append(
            {
                "scenario": s, "effect": effect, "controller": c,
                "rmse_x_mm": rec.metrics.rmse_x_mm, "rmse_q_deg": rec.metrics.rmse_q_deg,
                "share_x_pct": 100.0 * (base - rec.metrics.rmse_x_mm) / base,
            }
        )
    return rows
