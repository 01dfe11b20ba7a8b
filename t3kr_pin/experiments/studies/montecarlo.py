"""Monte Carlo: the controllers on many perturbed cases, failure rates and error distributions.

Each case is drawn from ``(seed, case index)`` only (:func:`~t3kr_pin.experiments.perturbations.draw_case`)
and runs every controller; the rows are appended to ``runs.csv`` as the cases finish, so an
interrupted study keeps what it finished and :func:`montecarlo` with ``resume=True`` completes it.
At the end the table is rewritten in (case, controller) order, so the same seed gives the same
file whatever the number of workers.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from t3kr_pin.errors import ScenarioError, StudyError, T3KRError
from t3kr_pin.experiments.perturbations import PERTURBATIONS, draw_case
from t3kr_pin.experiments.planning import load_plan_for
from t3kr_pin.experiments.run import plan_scenario, run
from t3kr_pin.output import replace_atomically

__all__ = ["driving_parameter", "MonteCarloStudy", "run_case", "montecarlo", "summarize", "METRIC_COLUMNS"]

#: Columns of ``runs.csv`` before the sampled parameters.
METRIC_COLUMNS = (
    "run", "controller", "failed", "failure", "rmse_x_mm", "rmse_q_deg", "max_error_x_mm", "peak_motor_torque_nm",
    "saturated_fraction", "mean_landing_miss_mm", "max_landing_miss_mm", "landing_misses_mm", "throws_per_minute",
    "warnings",
)


@dataclasses.dataclass(frozen=True)
class MonteCarloStudy:
    """What a study runs: ``scenario`` (its ``[montecarlo]`` table gives the perturbations), ``runs``
    cases, ``controllers``, ``seed``, and the ``plan_file`` (a ``plan.json``) every case tracks instead
    of the scenario's S-curve (``None``: the S-curve). ``study.json`` holds it so a resumed study can be checked."""

    scenario: object
    runs: int
    controllers: tuple
    seed: int = 0
    plan_file: str | None = None

    def key(self) -> dict:
        """JSON-ready identity of the study (a resume must match it)."""
        sc = self.scenario
        plan = {} if self.plan_file is None else {"plan_sha256": hashlib.sha256(Path(self.plan_file).read_bytes()).hexdigest()}
        return {
            "scenario": sc.name, "runs": self.runs, "controllers": list(self.controllers), "seed": self.seed,
            "perturbations": sc.perturbations().as_dict(),
            "motion": [sc.acceleration_g, sc.velocity, sc.jerk_ramp_time, list(sc.home), [list(p) for p in sc.picks],
                       list(sc.target), sc.dwell],
            "plant": dataclasses.asdict(sc.plant), "plant_model": sc.plant_model,
            "controller_setting": [sc.controller_model, sc.gain_side, sc.inform_payload], "gains": sc.gains,
            **({"robot": sc.robot} if sc.robot else {}),  # absent when empty: earlier studies still resume
            **({"release_arc": [sc.ballistic_window, sc.release_lead]} if sc.ballistic_window or sc.release_lead else {}),
            **({"plan_model": sc.plan_model} if sc.plan_model != "exact" else {}),
            **sc.kind.study_key(sc),  # the T3KR's adds nothing but an identified model's: earlier studies still resume
            **plan,  # absent without --plan: earlier studies still resume
        }

    def planned(self):
        """The cycle every case tracks (the plan file's, else the scenario's S-curve), or ``None`` if each case re-plans.

        Raises:
            ScenarioError: a plan file with perturbations that move the picks or the target (each case
                would need its own plan), or a plan file of another task (:func:`~t3kr_pin.experiments.planning.load_plan_for`).
        """
        p = self.scenario.perturbations()
        moved = [n for n, (kind, v) in p.dists if n in ("picks", "target") and v[0] > 0]
        if self.plan_file is not None:
            if moved:
                raise ScenarioError(f"--plan {self.plan_file}: the study jitters {' and '.join(moved)}, so every case needs its "
                                    "own plan; a plan file fixes the cycle (set montecarlo.picks/target to {fixed = 0.0})")
            return load_plan_for(self.scenario, self.plan_file)
        return None if moved else plan_scenario(self.scenario)


def _with_masses(planned, masses):
    """The planned cycle with other object masses (the path does not depend on them): an S-curve plan, a plan
    file's (:class:`~t3kr_pin.experiments.planning.LoadedPlan`) or another robot's."""
    plan, ref = planned
    events = [dataclasses.replace(e, mass=float(masses[e.index])) for e in plan.events]
    new_ref = dataclasses.replace(ref, payload=_payload(events, ref.t), events=list(events))
    changes = {"events": events}
    if hasattr(plan, "spec"):  # the T3KR's S-curve plan
        changes["spec"] = dataclasses.replace(plan.spec, masses=tuple(masses))
    for name in ("sampled", "reference"):  # a plan that holds its sampled reference (a plan file's, another robot's)
        if isinstance(getattr(plan, name, None), type(ref)):
            changes[name] = new_ref
    return dataclasses.replace(plan, **changes), new_ref


def _payload(events, t) -> np.ndarray:
    """Payload [kg] at times ``t`` [s]: each object from its pick to its release (an event instant counts as after it)."""
    m = np.zeros_like(np.asarray(t, dtype=float))
    picks = {e.index: e for e in events if e.kind == "pick"}
    for e in events:
        if e.kind == "release":
            m[(t >= picks[e.index].time - 1e-9) & (t < e.time - 1e-9)] = e.mass
    return m


def run_case(case, controllers, planned=None) -> list[dict]:
    """Rows (one per name in ``controllers``) of one perturbed ``case``; ``planned`` is the unperturbed cycle to reuse.

    A cycle that cannot be planned makes every controller's row a failure (``"planning: ..."``).
    """
    try:
        if case.replan or planned is None:
            pl = plan_scenario(case.scenario, case.params)
        else:
            pl = _with_masses(planned, case.scenario.masses)
    except T3KRError as err:
        return [_row(case, c, None, f"planning: {err}", 0) for c in controllers]
    rows = []
    for c in controllers:
        try:
            rec = run(case.scenario, c, case.params, pl, keep_result=False)
        except T3KRError as err:  # not a failed run (that is data): the case cannot be run at all
            raise StudyError(f"{case.scenario.name}: case {case.index} (controller {c}) could not be run: {err}") from None
        rows.append(_row(case, c, rec, rec.failure, len(pl[1])))
    return rows


def _row(case, controller, rec, failure, n_samples) -> dict:
    row = {"run": case.index, "controller": controller, "failed": bool(failure), "failure": failure or ""}
    m = None if rec is None or rec.metrics is None or failure else rec.metrics
    misses = rec.landing_misses_mm if m is not None else np.array([])
    row.update(
        rmse_x_mm=m.rmse_x_mm if m else None,
        rmse_q_deg=m.rmse_q_deg if m else None,
        max_error_x_mm=m.max_x_mm if m else None,
        peak_motor_torque_nm=m.torque_peak_motor if m else None,
        saturated_fraction=(m.saturations / (4 * n_samples)) if m else None,
        mean_landing_miss_mm=float(np.mean(misses)) if misses.size else None,
        max_landing_miss_mm=float(np.max(misses)) if misses.size else None,
        # each object's miss, ';'-separated (the summary's percentiles are over objects, not runs)
        landing_misses_mm=";".join(repr(float(x)) for x in misses),
        throws_per_minute=rec.throws_per_minute if rec is not None else None,
        warnings="; ".join(rec.warnings) if rec is not None else "",
    )
    row.update(case.sampled)
    return row


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


_TEXT_COLUMNS = ("controller", "failure", "warnings", "landing_misses_mm")


def _typed(column: str, text: str):
    """A ``runs.csv`` cell as the value it was written from: text columns as text, ``""`` as None,
    ``true``/``false`` as booleans, whole numbers as int, the rest as float."""
    if column in _TEXT_COLUMNS:
        return text
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        return float(text)


def _read_rows(path: Path) -> list[dict]:
    """The rows of ``runs.csv`` at ``path``, typed (:func:`_typed`)."""
    with open(path, newline="") as fh:
        return [{k: _typed(k, v) for k, v in row.items()} for row in csv.DictReader(fh)]


def _task(args):
    study_case, controllers, planned = args
    return run_case(study_case, controllers, planned)


def montecarlo(study: MonteCarloStudy, out, client=None, resume: bool = False, progress: bool = False) -> list[dict]:
    """Run ``study`` into directory ``out`` (``runs.csv``, ``study.json``); returns the rows, in order.

    Args:
        study: What to run.
        out: The study's directory (created). A new study refuses a directory with another
            study's files; ``resume`` continues the study there (the same :meth:`MonteCarloStudy.key`).
        client: A ``dask.distributed.Client`` to run the cases on (``None``: in this process).
        resume: Complete an interrupted study instead of starting one.
        progress: A progress bar (cases done / failed).

    Raises:
        ScenarioError: ``resume`` on a directory without the same study, or a new study on one with results.
    """

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key, meta, table = study.key(), out / "study.json", out / "runs.csv"
    if resume:
        if not meta.exists() or json.loads(meta.read_text()) != json.loads(json.dumps(key)):
            raise ScenarioError(f"--resume: '{out}' holds no study or another one (study.json differs from this study)")
        old = _read_rows(table) if table.exists() else []
    else:
        if meta.exists() or table.exists():
            raise ScenarioError(f"'{out}' already holds a study; pass --resume to complete it or --force to start over")
        meta.write_text(json.dumps(key, indent=1))
        old = []
    perturb = study.scenario.perturbations()
    box = study.scenario.load_robot().limits.workspace  # None for a robot whose files give no workspace
    cases = [draw_case(study.scenario, perturb, study.seed, k, box) for k in range(study.runs)]
    done = {}
    for r in old:
        done.setdefault(int(r["run"]), set()).add(r["controller"])
    todo = [c for c in cases if done.get(c.index, set()) != set(study.controllers)]
    columns = list(METRIC_COLUMNS) + list(cases[0].sampled) if cases else list(METRIC_COLUMNS)
    # rows of half-finished cases (interrupted between controllers) are dropped: the case is re-run whole
    keep = [r for r in old if done.get(int(r["run"])) == set(study.controllers)]
    _rewrite(table, columns, keep)
    planned = study.planned() if todo else None
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(cases), initial=len(cases) - len(todo), desc="cases", unit="case")
    failed = 0
    with open(table, "a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        for rows in _results(todo, study.controllers, planned, client):
            writer.writerows({k: _cell(r.get(k)) for k in columns} for r in rows)
            fh.flush()
            failed += sum(r["failed"] for r in rows)
            if bar is not None:
                bar.update()
                bar.set_postfix(failed_runs=failed)
    if bar is not None:
        bar.close()
    rows = sorted(_read_rows(table), key=lambda r: (int(r["run"]), study.controllers.index(r["controller"])))
    _rewrite(table, columns, rows)
    return rows


def _results(todo, controllers, planned, client):
    """Each case's rows as it finishes (in this process, or on the Dask ``client``)."""
    if client is None:
        for case in todo:
            yield run_case(case, controllers, planned)
        return
    from dask.distributed import as_completed

    shared = client.scatter([planned], broadcast=True)[0] if planned is not None else None  # one copy per worker
    futures = [client.submit(_task, (case, controllers, shared), pure=False) for case in todo]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)


def _rewrite(path: Path, columns, rows) -> None:
    """Write ``rows`` (dicts of cells) to ``path`` atomically."""
    def write(fh):
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        w.writerows({k: r.get(k, "") if isinstance(r.get(k), str) else _cell(r.get(k)) for k in columns} for r in rows)

    replace_atomically(path, write, newline="")


def _f(x) -> float | None:
    return None if x in ("", None) else float(x)


def _landing(good: list[dict]) -> dict:
    """Landing p50 / p95 / p99 [mm] over every object thrown in the runs that count, and the p95 of each run's worst object."""
    each = np.array([float(x) for r in good for x in str(r.get("landing_misses_mm") or "").split(";") if x])
    worst = np.array([_f(r["max_landing_miss_mm"]) for r in good if _f(r.get("max_landing_miss_mm")) is not None])
    out = {f"landing_mm_p{p}": float(np.percentile(each, p)) if each.size else None for p in (50, 95, 99)}
    out["max_landing_mm_p95"] = float(np.percentile(worst, 95)) if worst.size else None
    return out


def summarize(rows: list[dict], controllers) -> list[dict]:
    """Per name in ``controllers``, from a study's ``rows``: runs, failures (planning failures apart), failure rate, median and p95 of RMSE_x and
    RMSE_q over the runs that count, the landing miss's p50 / p95 / p99 over their thrown objects [mm] and the p95
    of each run's worst object, the median throughput [throws/min], and the win rate of the paper's ordering
    ERISE+ < FFPD < RISE (share of the cases where the three all ran and the ordering held)."""
    def failed(r):
        return bool(r["failed"])

    out = []
    by_case: dict = {}
    for r in rows:
        by_case.setdefault(int(r["run"]), {})[r["controller"]] = r
    planning = {k for k, rs in by_case.items() if any(str(r["failure"]).startswith("planning:") for r in rs.values())}
    order = ("erise+", "ffpd", "rise")
    cases_all = [rs for k, rs in by_case.items() if k not in planning and all(c in rs for c in order)]
    ok3 = [rs for rs in cases_all if not any(failed(rs[c]) for c in order)]
    wins = sum(_f(rs["erise+"]["rmse_x_mm"]) < _f(rs["ffpd"]["rmse_x_mm"]) < _f(rs["rise"]["rmse_x_mm"]) for rs in ok3)
    for c in controllers:
        mine = [r for k, rs in by_case.items() for cc, r in rs.items() if cc == c and k not in planning]
        good = [r for r in mine if not failed(r)]
        ex = np.array([_f(r["rmse_x_mm"]) for r in good]) if good else np.array([])
        eq = np.array([_f(r["rmse_q_deg"]) for r in good]) if good else np.array([])
        out.append(
            {
                "controller": c,
                "runs": len(mine),
                "planning_failures": len(planning),
                "failures": len(mine) - len(good),
                "failure_rate": (len(mine) - len(good)) / len(mine) if mine else None,
                "rmse_x_mm_median": float(np.median(ex)) if ex.size else None,
                "rmse_x_mm_p95": float(np.percentile(ex, 95)) if ex.size else None,
                "rmse_q_deg_median": float(np.median(eq)) if eq.size else None,
                "rmse_q_deg_p95": float(np.percentile(eq, 95)) if eq.size else None,
                **_landing(good),
                "throws_per_minute": float(np.median([r["throws_per_minute"] for r in good])) if good else None,
                "ordering_win_rate": (wins / len(cases_all)) if cases_all and set(order) <= set(controllers) else None,
            }
        )
    return out


def driving_parameter(rows) -> str:
    """The sampled parameter of a study's ``rows`` along which the failure rate varies most (spread over
    5 equal-count bins).

    Bins, not a correlation: a failure band inside the range (ERISE+ at 9 G fails for I_arm errors
    of +0.05..+0.2 and not on either side) would be invisible to a trend.
    """
    names = [k for k in rows[0] if k in PERTURBATIONS or k.startswith(("mass_", "pick_", "target_"))]
    f = np.array([bool(r["failed"]) for r in rows])
    best, spread = "noise_std", -1.0
    for k in names:
        x = np.array([float(r[k]) for r in rows])
        if np.ptp(x) == 0:
            continue
        edges = np.quantile(x, np.linspace(0, 1, 6))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 4)
        rates = [f[idx == b].mean() for b in range(5) if np.any(idx == b)]
        if max(rates) - min(rates) > spread:
            best, spread = k, max(rates) - min(rates)
    return best
