"""Text and data renderings of experiment results (strings and JSON-ready dicts; nothing printed)."""

from __future__ import annotations

import csv
import dataclasses
import io

import numpy as np

from t3kr_pin.experiments.reproduce import CONTROLLERS, Reproduction, table_rows
from t3kr_pin.params import FailureCriteria, T3KRParams, describe

__all__ = ["table3_text", "table3_csv", "reproduction_json", "budget_text", "ordering_text", "run_json", "timeseries_csv",
           "TIMESERIES_COLUMNS"]

_NAMES = {"rise": "RISE", "ffpd": "FFPD", "erise+": "Proposed ERISE+"}
_VARIANTS = {"exact": "exact plant (default)", "codourey": "Codourey plant (paper-faithful)"}


def table3_text(rep: Reproduction) -> str:
    """Table 3 of the reproduction ``rep``, ours beside the paper's, with ratios and improvements."""
    out = []
    head = (
        f"{'':28s} {'RMSE_x [mm]':>11s} {'paper':>8s} {'ratio':>6s}   {'RMSE_q [deg]':>12s} {'paper':>8s} {'ratio':>6s}"
        f"   {'peak [N m]':>10s} {'saturated [joint-samples]':>25s} {'miss [mm]':>9s}"
    )
    for v in rep.variants:
        out.append(f"== {_VARIANTS.get(v, v)} ==")
        out.append(head)
        for r in (r for r in table_rows(rep) if r["variant"] == v):
            label = f"{r['scenario']} {_NAMES.get(r['row'], r['row'])}"
            if r["failed"] and "rmse_x_mm" in r:
                out.append(f"{label:28s} FAILED: {r['failure']}")
            elif r["failed"]:
                out.append(f"{label:28s} {'-':>11s}          (a run failed)")
            elif "rmse_x_mm" in r:
                out.append(
                    f"{label:28s} {r['rmse_x_mm']:11.4f} {r['paper_rmse_x_mm']:8.4f} {r['ratio_x']:6.2f}   "
                    f"{r['rmse_q_deg']:12.5f} {r['paper_rmse_q_deg']:8.4f} {r['ratio_q']:6.2f}   "
                    f"{r['torque_peak_motor']:10.2f} {r['saturations']:25d} {r['mean_miss_mm']:9.2f}"
                    + (f"   warning: {r['warnings']}" if r["warnings"] else "")
                )
            else:
                out.append(
                    f"{label:28s} {r['imp_x_pct']:10.1f}% {r['paper_imp_x_pct']:7.1f}%          "
                    f"{r['imp_q_pct']:11.1f}% {r['paper_imp_q_pct']:7.1f}%"
                )
        out.append("")
    return "\n".join(out)


def ordering_text(rep: Reproduction) -> str:
    """One line per (variant, scenario, space) of ``rep``: does ERISE+ < FFPD < RISE hold?"""
    lines = []
    for (v, s, space), ok in rep.ordering().items():
        verdict = "cannot be judged (a run failed)" if ok is None else ("holds" if ok else "DOES NOT HOLD")
        lines.append(f"ERISE+ < FFPD < RISE, {_VARIANTS.get(v, v)}, {s}, {space} space: {verdict}")
    return "\n".join(lines)


def table3_csv(rep: Reproduction) -> str:
    """Table 3 rows of ``rep`` as CSV text."""
    rows = table_rows(rep)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def _arr(x):
    return [float(v) for v in np.asarray(x).ravel()]


def run_json(rec) -> dict:
    """One run's record ``rec`` (a :class:`~t3kr_pin.experiments.run.RunRecord`) as JSON-ready data: what ran, whether it failed (and why, from when [s]), its
    metrics (units in the names; a failed run's are diagnosis only), and per thrown object the planned
    and simulated release state (base frame) and landing point [m], and the landing miss [mm]."""
    return {
        "scenario": rec.scenario,
        "controller": rec.controller,
        "plant_model": rec.plant_model,
        "failed": rec.failed,
        "failure": rec.failure,
        "failure_time_s": rec.failure_time,
        "warnings": list(rec.warnings),
        "metrics": None if rec.metrics is None else dataclasses.asdict(rec.metrics),
        "cycle_time_s": rec.cycle_time,
        "wall_time_s": rec.wall_time,
        "throws": [
            {
                "index": t.index,
                "mass_kg": t.mass,
                "release_time_s": t.time,
                "planned": {"position_m": _arr(t.planned_X), "velocity_m_s": _arr(t.planned_Xd)},
                "simulated": {"position_m": _arr(t.simulated_X), "velocity_m_s": _arr(t.simulated_Xd)},
                "planned_landing_m": _arr(t.planned_landing),
                "simulated_landing_m": _arr(t.simulated_landing),
                "planned_miss_mm": 1e3 * t.planned_miss,
                "simulated_miss_mm": 1e3 * t.simulated_miss,
            }
            for t in rec.throws
        ],
    }


#: Columns of :func:`timeseries_csv`, with their units.
TIMESERIES_COLUMNS = (
    ["t_s"]
    + [f"{name}{j}_{unit}" for name, unit in (("q", "rad"), ("q_d", "rad"), ("qd", "rad_s"), ("tau_cmd", "nm"), ("tau", "nm")) for j in range(1, 5)]
    + [f"{name}_{axis}_{unit}" for name in ("X", "X_d") for axis, unit in (("x", "m"), ("y", "m"), ("z", "m"), ("psi", "rad"))]
    + ["payload_kg"] + [f"saturated{j}" for j in range(1, 5)]
)


def timeseries_csv(result) -> str:
    """``result`` (a run's :class:`~t3kr_pin.sim.SimResult`) as CSV text, one row per control sample: time [s]; true
    joint angles, desired angles [rad], true rates [rad/s]; commanded and applied joint-side torques
    [N·m]; true and desired TCP pose (x, y, z [m], ψ [rad], base frame); carried payload [kg]; whether
    each joint was saturated (``True``/``False``). Column names carry the units (:data:`TIMESERIES_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TIMESERIES_COLUMNS)
    r = result
    numbers = np.column_stack([r.t, r.q, r.q_d, r.qd, r.tau_cmd, r.tau, r.X, r.X_d, r.payload])
    for row, sat in zip(numbers, r.saturated):
        w.writerow([repr(float(x)) for x in row] + [bool(s) for s in sat])
    return buf.getvalue()


def reproduction_json(rep: Reproduction, params: T3KRParams | None = None) -> dict:
    """Everything a reader needs to check the numbers of ``rep``: table, ordering, each run's metrics and throws,
    and the assumptions (robot ``params``, default :class:`T3KRParams`; plant; controllers)."""
    params = params or T3KRParams()
    runs = [{"variant": v, **run_json(rec)} for (v, s, c), rec in rep.records.items()]
    return {
        "table3": table_rows(rep),
        "ordering_erise_lt_ffpd_lt_rise": [
            {"variant": v, "scenario": s, "space": sp, "holds": ok} for (v, s, sp), ok in rep.ordering().items()
        ],
        "runs": runs,
        "assumptions": {
            "robot": _described(params),
            "failure_criteria": _described(FailureCriteria()),
            "scenarios": {
                name: {
                    "plant": _described(sc.plant),
                    "controllers": {"model": sc.controller_model, "gain_side": sc.gain_side, "inform_payload": sc.inform_payload},
                    "gains": sc.gains,
                }
                for name, sc in rep.scenarios.items()
            },
        },
    }


def _described(params) -> dict:
    return {n: {"value": val, "unit": u, "reason": r} for n, val, u, r in describe(params)}


def budget_text(rows: list[dict]) -> str:
    """The error budget from :func:`error_budget`'s ``rows``: RMSE_x per controller with each effect off, and its
    change from the default (the README's sign: −46 % where the effect made 46 % of the error)."""
    out = []
    for s in dict.fromkeys(r["scenario"] for r in rows):
        out.append(f"== {s}: RMSE_x [mm] (change from the default) ==")
        out.append(f"{'effect switched off':34s}" + "".join(f"{_NAMES[c]:>26s}" for c in CONTROLLERS))
        for effect in dict.fromkeys(r["effect"] for r in rows if r["scenario"] == s):
            cells = []
            for c in CONTROLLERS:
                r = next(r for r in rows if r["scenario"] == s and r["effect"] == effect and r["controller"] == c)
                if r["failed"]:
                    cells.append("failed")
                elif r["change_x_pct"] is None:
                    cells.append(f"{r['rmse_x_mm']:12.4f} (   -    )")
                else:
                    cells.append(f"{r['rmse_x_mm']:12.4f} ({r['change_x_pct']:+6.1f} %)")
            out.append(f"{effect:34s}" + "".join(f"{c:>26s}" for c in cells))
        out.append("")
    return "\n".join(out)
