"""The ``t3kr`` command line: runs the library's experiments and presents what they return."""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from t3kr_pin.errors import ArgumentError, T3KRError

__all__ = ["main"]


def _cmd_model(args: argparse.Namespace) -> int:
    from t3kr_pin.params import FeedbackBudget, IdentificationParams, PlantParams, describe
    from t3kr_pin.t3kr.robot import T3KR

    robot = T3KR.load()
    p = robot.params
    for title, ps in (("T3KR model parameters (SI units)", p), ("Plant perturbations and timing", PlantParams()),
                      ("Identification (t3kr identify)", IdentificationParams()),
                      ("Feedback budget of a plan (t3kr plan, t3kr frontier)", FeedbackBudget())):
        print(title)
        for name, value, unit, reason in describe(ps):
            print(f"  {name:24s} {value!s:>10} {unit:9s} {reason}")
        print()
    lo, hi = robot.kinematics.workspace_box()
    cond, X = robot.kinematics.worst_condition_number()
    print(f"worst cond(J) over the workspace box ({lo} .. {hi}): {cond:.1f} at X = {np.round(X, 3)}")
    med, worst = robot.codourey_inertia_gap()
    print(f"Codourey vs exact M over the box: overestimates by {100 * med:.1f} % (median) to {100 * worst:.1f} % (max)")
    print(f"Codourey: m_tp = {p.m_tp:.4f} kg, i_tp = {p.i_tp:.6f} kg m^2, I_arm = {p.i_arm:.6f} kg m^2, m_req = {p.m_req:.4f} kg m")
    return 0


def _animation(rep, path: Path) -> bool:
    """Static HTML of scenario 1 under ERISE+ (robot, paths, thrown objects), no server needed to view it."""
    from t3kr_pin.t3kr.robot import T3KR
    from t3kr_pin.viz import Scene, start_viewer, stop_viewer

    name, sc = next(iter(rep.scenarios.items()))
    rec = rep.records[rep.variants[0], name, "erise+"]
    if rec.result is None:  # the run was stopped as diverged: nothing to animate
        return False
    viewer = start_viewer()
    try:
        scene = Scene(T3KR.load(), viewer)
        scene.animate(rec.result, [e for e in rec.plan.events if e.kind == "pick"], sc.target)
        path.write_text(scene.static_html())
    finally:
        stop_viewer(viewer)
    return True


def _cmd_view(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario, plan_scenario, run
    from t3kr_pin.output import check_file, staged_file
    from t3kr_pin.t3kr.robot import T3KR
    from t3kr_pin.viz import ChainScene, Scene, start_viewer, stop_viewer

    if args.html:
        check_file(args.html, args.force, "--html")  # before the work, not after it
    sc = load_scenario(args.scenario)
    planned = plan_scenario(sc)
    rec = run(sc, args.controller, planned=planned, progress=not args.no_progress)
    if rec.result is None:
        print(f"t3kr: the run failed before its end, nothing to show: {rec.failure}", file=sys.stderr)
        return 1
    if rec.failed:
        print(f"warning: the run failed ({rec.failure}); showing it for diagnosis", file=sys.stderr)
    viewer = start_viewer()
    try:
        # the T3KR with its visuals; another robot as its closed skeleton (the URDF's visuals are the T3KR's convention)
        scene = Scene(T3KR.load(), viewer) if sc.is_t3kr else ChainScene(sc.load_robot().dynamics("exact"), viewer)
        scene.animate(rec.result, [e for e in planned[0].events if e.kind == "pick"], sc.target, slow_down=args.slow_down)
        if args.html:
            with staged_file(args.html, args.force, "--html") as tmp:
                tmp.write_text(scene.static_html())
            print(f"wrote {args.html}")
            return 0
        print(f"live viewer: {viewer.url()}  (Ctrl-C to stop)")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            return 0
    finally:
        stop_viewer(viewer)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments.report import ordering_text, reproduction_json, table3_csv, table3_text
    from t3kr_pin.experiments.reproduce import reproduce
    from t3kr_pin.output import check_directory, staged_directory

    out = Path(args.out or ("out-quick" if args.quick else "out"))
    check_directory(out, args.force)  # before the runs: a bad --out loses nothing
    from t3kr_pin.experiments import PAPER_SCENARIOS, load_scenario

    variants = ("exact",) if args.quick else ("exact", "codourey")
    scenarios = [_with_gains(load_scenario(s), args.gains) for s in PAPER_SCENARIOS]
    t0 = time.perf_counter()
    rep = reproduce(variants=variants, scenarios=scenarios, workers=args.workers, progress=not args.no_progress)
    t_runs = time.perf_counter() - t0
    if args.gains:
        print(f"note: gains from {args.gains} over Table 2's; the 'paper' and 'ratio' columns compare them with the paper's Table 2 gains\n")
    print(table3_text(rep))
    print(ordering_text(rep))
    names = ["table3.csv", "table3.json"]
    with staged_directory(out, args.force) as stage:
        (stage / "table3.csv").write_text(table3_csv(rep))
        (stage / "table3.json").write_text(json.dumps(reproduction_json(rep), indent=1))
        if not args.no_figures:
            from t3kr_pin.figures import reproduction_figures

            for name, fig in reproduction_figures(rep).items():
                fig.savefig(stage / name, dpi=110)
                names.append(name)
            if _animation(rep, stage / "animation.html"):
                names.append("animation.html")
    failed = [f"{v}/{s}/{c}" for (v, s, c), r in rep.records.items() if r.failed]
    print(f"\n{len(rep.records)} runs in {t_runs:.1f} s; wrote " + ", ".join(str(out / n) for n in names))
    if failed:
        print(f"t3kr: {len(failed)} run(s) failed: {', '.join(failed)} (see the table)", file=sys.stderr)
        return 1
    return 0


def _cmd_budget(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments.report import budget_text
    from t3kr_pin.experiments.reproduce import error_budget
    from t3kr_pin.output import check_directory, staged_directory

    if args.out:
        check_directory(args.out, args.force)
    rows = error_budget(workers=args.workers, progress=not args.no_progress)
    print(budget_text(rows))
    if args.out:
        with staged_directory(args.out, args.force) as stage:
            (stage / "error_budget.json").write_text(json.dumps(rows, indent=1))
    return 1 if any(r["failed"] for r in rows) else 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario, run
    from t3kr_pin.output import check_directory

    if args.out:
        check_directory(args.out, args.force)  # before the run: a bad --out loses nothing
    sc = _with_gains(load_scenario(args.scenario), args.gains)
    if args.model:
        sc = sc.replace(plant_model=args.model)
    if args.controller_model:
        sc = (sc.replace(controller_model=_controller_model_option(args.controller_model)) if sc.is_t3kr
              else sc.with_controller_model(args.controller_model))
    planned, what = None, ""
    if args.plan:
        from t3kr_pin.experiments.planning import load_plan_for

        planned = load_plan_for(sc, _plan_option(args.plan))
        of = f" of {planned[0].scenario}" if planned[0].scenario and planned[0].scenario != sc.name else ""
        what = f" / {planned[0].method} plan{of} ({planned[0].limits.get('set', '')} limits)"
    rec = run(sc, args.controller, planned=planned, progress=not args.no_progress)
    written = _write_run(sc, rec, args.out, args.force) if args.out else []
    m = rec.metrics
    print(f"{sc.name} / {rec.controller} / {rec.plant_model} plant{what}: cycle {rec.cycle_time:.3f} s")
    if rec.failed:
        print(f"  FAILED: {rec.failure}")
        if m is not None:
            print(f"  (diagnosis only: peak applied motor torque {m.torque_peak_motor:.2f} N m, "
                  f"saturated samples {m.saturations}, max |e_x| = {m.max_x_mm:.1f} mm)")
        if written:
            print(f"wrote {args.out}/: {', '.join(written)} (a failed run's, for diagnosis)")
        return 1
    print(f"  RMSE_x = {m.rmse_x_mm:.4f} mm, RMSE_q = {m.rmse_q_deg:.5f} deg, max |e_x| = {m.max_x_mm:.4f} mm")
    print(f"  motor torque RMS {m.torque_rms_motor:.2f} N m, peak {m.torque_peak_motor:.2f} N m, saturated samples {m.saturations}")
    print(f"  energy {m.energy:.1f} J (the integral of sum |tau_i qdot_i| dt: the work of the applied joint torques, both signs counted)")
    for t in rec.throws:
        print(f"  object {t.index + 1} ({1e3 * t.mass:.0f} g) released at {t.time:.4f} s lands {1e3 * t.simulated_miss:.2f} mm from the target")
    if rec.throws:
        print(f"  throughput {rec.throws_per_minute:.1f} throws/min ({len(rec.throws)} objects per {rec.cycle_time:.3f} s cycle), "
              f"worst landing {rec.landing_misses_mm.max():.2f} mm")
    for w in rec.warnings:
        print(f"  warning: {w}")
    if written:
        print(f"wrote {args.out}/: {', '.join(written)}")
    return 0


def _write_run(sc, rec, out, force: bool) -> list[str]:
    """A run's files in ``out``: metrics.json, and (unless it was stopped as diverged) timeseries.csv and
    its figures, staged and moved into place together; returns their names."""
    from t3kr_pin.experiments.report import run_json, timeseries_csv
    from t3kr_pin.figures import run_figures
    from t3kr_pin.output import staged_directory

    names = ["metrics.json"]
    with staged_directory(out, force) as stage:
        (stage / "metrics.json").write_text(json.dumps(run_json(rec), indent=1))
        if rec.result is not None:
            (stage / "timeseries.csv").write_text(timeseries_csv(rec.result))
            names = ["timeseries.csv", "metrics.json"]
        for name, fig in run_figures(sc, rec).items():
            fig.savefig(stage / name, dpi=110)
            names.append(name)
    return names


def _cmd_plan(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.errors import PlanningError, ScenarioError
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.planning import LIMIT_SETS, METHODS, plan_record, plan_summary_rows, plan_with, write_plan
    from t3kr_pin.output import check_directory, staged_directory
    from t3kr_pin.params import FeedbackBudget, T3KRParams

    sc = load_scenario(args.scenario)
    reserve = FeedbackBudget().torque_reserve if args.torque_reserve is None else args.torque_reserve
    budget = FeedbackBudget(reserve, args.jerk_cap, args.release_acceleration, args.release_window, args.intervals)
    method = args.method or ("casadi" if sc.is_t3kr else "scurve")  # CasADi and toppra run on the T3KR's closed forms
    methods = METHODS if method == "all" else (method,)
    limit_sets = LIMIT_SETS if args.limits == "all" else (args.limits,)
    check_directory(args.out, args.force)
    params = T3KRParams() if sc.is_t3kr else None
    robot = sc.load_robot()
    jobs = [("scurve", "same-jerk")] if "scurve" in methods else []
    jobs += [(m, lim) for m in methods if m != "scurve" for lim in limit_sets if not (m == "toppra" and lim == "same-jerk")]
    if not jobs:
        raise ScenarioError("toppra cannot hold the S-curve's jerk cap; use --limits same or torque, or --method casadi")
    entries = []
    for method, limits in jobs:
        slow = {"casadi": " (IPOPT, about 10 s)", "toppra": " (about 1 s)"}.get(method, "")
        print(f"planning {sc.name} with {method} ({limits} limits){slow} ...", file=sys.stderr, flush=True)
        try:
            planned = plan_with(sc, method, limits, params, budget, args.reference)
        except PlanningError as err:
            if len(jobs) == 1:
                raise
            print(f"  {method} ({limits} limits) skipped: {err}", file=sys.stderr)
            continue
        entries.append(((method, limits), planned, plan_record(sc, method, limits, *planned, params, budget, args.reference)))
    if not entries:
        raise PlanningError(f"{sc.name}: no planner could plan the cycle under a torque reserve of {budget.torque_reserve:g}")
    rows = plan_summary_rows(sc, entries)
    with staged_directory(args.out, args.force) as stage:
        for ((method, limits), _, record) in entries:
            name = "plan.json" if len(entries) == 1 else f"{method}-{limits}.json"
            write_plan(stage / name, record)
        with open(stage / "plans.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        fig = plots.plan_comparison(
            [(f"{m} ({lim})", p[1].t, p[1].X, p[1].Xd, p[1].Xdd, np.asarray(rec["tau_motor_nm"])) for (m, lim), p, rec in entries],
            robot.limits.joint_torque / robot.limits.gear_ratio, title=f"{sc.name}: planned cycles",
        )
        fig.savefig(stage / "plans.png", dpi=110)
    print(f"{'method':8s} {'limits':9s} {'cycle [s]':>9s} {'|v|max [m/s]':>12s} {'|a|max [m/s2]':>13s} {'torque [N m]':>12s} {'miss [mm]':>9s}")
    for r in rows:
        print(f"{r['method']:8s} {r['limits']:9s} {r['cycle_time_s']:9.4f} {r['peak_tcp_speed_m_s']:12.2f} "
              f"{r['peak_tcp_acceleration_m_s2']:13.1f} {r['peak_motor_torque_nm']:12.2f} {r['max_landing_miss_mm']:9.2g}"
              + (f"  ({r['note']})" if r["note"] else ""))
    print(f"wrote {args.out}/: " + ("plan.json" if len(entries) == 1 else "one <method>-<limits>.json per plan") + ", plans.csv, plans.png")
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import warm_up
    from t3kr_pin.experiments.studies import MonteCarloStudy, dask_client, montecarlo, summarize
    from t3kr_pin.experiments.studies.montecarlo import driving_parameter

    sc = _with_gains(load_scenario(args.scenario), args.gains)
    if args.controller_model:
        sc = (sc.replace(controller_model=_controller_model_option(args.controller_model)) if sc.is_t3kr
              else sc.with_controller_model(args.controller_model))
    controllers = _controller_list(args.controllers, "--controllers")
    out = _study_dir(args.out, args.resume, args.force)
    args.on_interrupt = f"the cases finished so far are kept in {out / 'runs.csv'}; rerun with --resume to complete the study"
    study = MonteCarloStudy(sc, args.runs, controllers, args.seed, plan_file=_plan_option(args.plan))
    if args.plan:
        study.planned()  # a plan file that does not fit the task is refused before any work
    warm_up(sc, controllers)  # compile once here; the workers load the kernels from numba's cache
    t0 = time.perf_counter()
    with dask_client(args.workers, args.scheduler, args.verbose) as client:
        rows = montecarlo(study, out, client=client, resume=args.resume, progress=not args.no_progress)
    wall = time.perf_counter() - t0
    summary = summarize(rows, controllers)
    _write_csv(out / "summary.csv", summary)
    plots.study_distributions(rows, controllers, f"{sc.name}: {args.runs} perturbed cases").savefig(out / "rmse_distributions.png", dpi=110)
    if any(r["failed"] for r in rows):  # a flat line at 0 % says nothing: drawn only when something failed
        from t3kr_pin.experiments.perturbations import PERTURBATIONS

        param = driving_parameter(rows)
        unit = PERTURBATIONS.get(param, ("m" if param.startswith(("pick_", "target_")) else "kg",))[0]
        bins = int(np.clip(args.runs // 60, 4, 15))  # about 60 cases per bin
        plots.failure_rate_against(rows, controllers, param, bins=bins, unit=unit).savefig(out / f"failure_vs_{param}.png", dpi=110)
    print(f"{sc.name}: {args.runs} cases x {len(controllers)} controllers in {wall:.1f} s ({out})")
    print(f"{'controller':>10s} {'failed':>8s} {'RMSE_x median / p95 [mm]':>26s} {'RMSE_q median / p95 [deg]':>27s} "
          f"{'landing p50 / p95 / p99 [mm]':>30s} {'throws/min':>10s}")
    for r in summary:
        fx = "-" if r["rmse_x_mm_median"] is None else f"{r['rmse_x_mm_median']:.4f} / {r['rmse_x_mm_p95']:.4f}"
        fq = "-" if r["rmse_q_deg_median"] is None else f"{r['rmse_q_deg_median']:.5f} / {r['rmse_q_deg_p95']:.5f}"
        fl = _landing_text(r)
        tp = "-" if r["throws_per_minute"] is None else f"{r['throws_per_minute']:.1f}"
        print(f"{r['controller']:>10s} {100 * r['failure_rate']:7.1f}% {fx:>26s} {fq:>27s} {fl:>30s} {tp:>10s}")
    if summary and summary[0]["ordering_win_rate"] is not None:
        print(f"ERISE+ < FFPD < RISE in {100 * summary[0]['ordering_win_rate']:.1f} % of the cases")
    if summary and summary[0]["planning_failures"]:
        print(f"{summary[0]['planning_failures']} case(s) could not be planned (see runs.csv)")
    return 0


def _cmd_tune_gains(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario, plan_scenario
    from t3kr_pin.experiments.run import warm_up
    from t3kr_pin.experiments.studies import dask_client, heldout_cases, heldout_rows, tune
    from t3kr_pin.experiments.studies.tuning import baseline_label, table2_gains

    sc = load_scenario(args.scenario)
    controllers = _controller_list(args.controller, "--controller")
    plans, label = [], ""
    if args.plans:  # plan variations: training and held-out case k tracks plan k mod n
        import hashlib

        from t3kr_pin.experiments.planning import load_plan_for

        files = [_plan_option(p.strip()) for p in args.plans.split(",") if p.strip()]
        plans = [load_plan_for(sc, f) for f in files]
        label = hashlib.sha256(b"".join(Path(f).read_bytes() for f in files)).hexdigest()[:12]
    out = _study_dir(args.out, args.resume, args.force)
    args.on_interrupt = f"the finished trials are kept in {out / 'optuna.journal'}; rerun with --resume to continue"
    warm_up(sc, controllers)
    t0 = time.perf_counter()
    results, held = [], []
    with dask_client(args.workers, args.scheduler, args.verbose) as client:
        for c in controllers:
            results.append(tune(sc, c, args.trials, args.train, args.seed, out, client, not args.no_progress, args.sampler,
                                args.objective, plans, label))
        t_tune = time.perf_counter() - t0
        cases = heldout_cases(sc, args.heldout, args.seed)
        planned = client.scatter(plans, broadcast=True) if plans else client.scatter([plan_scenario(sc)], broadcast=True)[0]
        for r in results:
            held.append(heldout_rows(r.controller, table2_gains(r.controller, sc), baseline_label(sc), cases, planned, client))
            held.append(heldout_rows(r.controller, r.best, "tuned", cases, planned, client))
    _write_csv(out / "heldout.csv", held)
    lines = ["# Gains tuned by `t3kr tune` (equal budget per controller; see tuning.csv and heldout.csv)"]
    for r in results:
        lines.append(f"[gains.\"{r.controller}\"]")
        lines += [f"{k} = {v!r}" for k, v in r.best.items()]
    (out / "gains.toml").write_text("\n".join(lines) + "\n")
    _write_csv(out / "tuning.csv", [
        {"controller": r.controller, "sampler": args.sampler, "objective": args.objective, "trials": r.trials, "train_cases": args.train,
         "table2_train_score_mm": r.default_score, "tuned_train_score_mm": r.best_score} for r in results
    ])
    wall = time.perf_counter() - t0
    print(f"{sc.name}: {args.trials} trials x {args.train} training cases per controller in {t_tune:.0f} s; "
          f"held-out on {args.heldout} other cases; total {wall:.0f} s ({out})")
    print(f"{'controller':>10s} {'gains':>7s} {'failed':>7s} {'RMSE_x median / p95 [mm]':>26s} {'RMSE_q median / p95 [deg]':>27s} "
          f"{'worst landing mean / CVaR0.9 [mm]':>34s}")
    for h in held:
        fx = "-" if h["rmse_x_mm_median"] is None else f"{h['rmse_x_mm_median']:.4f} / {h['rmse_x_mm_p95']:.4f}"
        fq = "-" if h["rmse_q_deg_median"] is None else f"{h['rmse_q_deg_median']:.5f} / {h['rmse_q_deg_p95']:.5f}"
        fl = "-" if h["max_landing_mm_mean"] is None else f"{h['max_landing_mm_mean']:.3f} / {h['max_landing_mm_cvar90']:.3f}"
        print(f"{h['controller']:>10s} {h['gains']:>7s} {100 * h['failure_rate']:6.1f}% {fx:>26s} {fq:>27s} {fl:>34s}")
    return 0


def _cmd_frontier(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import warm_up
    from t3kr_pin.experiments.studies import dask_client
    from t3kr_pin.experiments.studies.frontier import frontier, frontier_rows

    sc = load_scenario(args.scenario)
    controllers = _controller_list(args.controllers, "--controllers")
    from t3kr_pin.errors import ArgumentError
    from t3kr_pin.experiments.planning import PLANNERS, REFERENCES

    # defaults: every planner and reference on the T3KR; another robot has the S-curve and the sampled reference
    planners = tuple(p.strip() for p in (args.planners or ("scurve,toppra,casadi" if sc.is_t3kr else "scurve")).split(",") if p.strip())
    references = tuple(r.strip() for r in (args.references or ("sampled,zoh" if sc.is_t3kr else "sampled")).split(",") if r.strip())
    if not planners or any(p not in PLANNERS for p in planners):  # before the compile and the cluster
        raise ArgumentError(f"--planners {args.planners!r}; expected some of {list(PLANNERS)}")
    if not references or any(r not in REFERENCES for r in references):
        raise ArgumentError(f"--references {args.references!r}; expected some of {list(REFERENCES)}")
    out = _study_dir(args.out, args.resume, args.force)
    args.on_interrupt = f"the trials finished so far are kept in {out}; rerun with --resume to continue"
    warm_up(sc, controllers)
    t0 = time.perf_counter()
    points = []
    with dask_client(args.workers, args.scheduler, args.verbose) as client:
        for c in controllers:
            points += frontier(sc, c, args.trials, args.train, args.heldout, args.seed, out, client, planners, args.batch,
                               args.sampler, progress=not args.no_progress, references=references)
    rows = frontier_rows(points)
    _write_csv(out / "frontier.csv", rows)
    plots.frontier(rows, f"{sc.name}'s task: {args.trials} trials x {args.train} training cases, {args.heldout} held-out cases",
                   goal=(180.0, 1.0)).savefig(out / "frontier.png", dpi=110)
    print(f"{sc.name}: frontier of {', '.join(controllers)} in {time.perf_counter() - t0:.0f} s ({out})")
    print(f"{'controller':>10s} {'point':>14s} {'planner':>7s} {'ref':>7s} {'G':>5s} {'ramp':>6s} {'reserve':>7s} {'a_rel':>5s} "
          f"{'throws/min':>10s} "
          f"{'failed':>7s} {'landing p50 / p95 / p99 [mm]':>29s} {'RMSE_x p95':>10s}")
    for r in rows:
        ex = "-" if r["rmse_x_mm_p95"] is None else f"{r['rmse_x_mm_p95']:.4f}"
        print(f"{r['controller']:>10s} {r['point']:>14s} {r['planner']:>7s} {r['reference']:>7s} {r['acceleration_g']:5.1f} "
              f"{r['jerk_ramp_time_s']:6.3f} {r['torque_reserve']:7.2f} {r['release_acceleration_m_s2']:5.0f} "
              f"{r['throws_per_minute']:10.1f} {100 * r['failure_rate']:6.1f}% {_landing_text(r):>29s} {ex:>10s}"
              + ("  *" if r["on_frontier"] else ""))
    print(f"* on the held-out frontier; re-run a point: t3kr montecarlo {args.scenario} --plan {out}/points/POINT/plan.json "
          f"--gains {out}/points/POINT/gains.toml --controllers CONTROLLER --runs {args.heldout} --seed {2 * args.seed + 1}")
    return 0


def _landing_text(row: dict) -> str:
    """A summary row's landing p50 / p95 / p99 [mm], or '-' when no run counted."""
    if row["landing_mm_p50"] is None:
        return "-"
    return f"{row['landing_mm_p50']:.3f} / {row['landing_mm_p95']:.3f} / {row['landing_mm_p99']:.3f}"


def _plan_option(text: str | None) -> str | None:
    """A ``--plan`` value as a path: a file, or a shipped plan's name."""
    if text is None:
        return None
    from t3kr_pin.experiments.scenario import shipped_plan

    return str(shipped_plan(text) or text)


def _controller_list(text: str, flag: str) -> tuple:
    """Controller names from a comma-separated option, each one known."""
    from t3kr_pin.control import CONTROLLERS
    from t3kr_pin.errors import ScenarioError

    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [c for c in names if c not in CONTROLLERS]
    if bad or not names:
        raise ScenarioError(f"{flag} {text!r}: unknown {bad}; valid: {sorted(CONTROLLERS)}")
    return names


def _study_dir(path: str, resume: bool, force: bool) -> Path:
    """A study's directory: continued as it is with --resume, else new (an earlier study removed only with --force)."""
    import shutil

    from t3kr_pin.output import check_directory

    out = Path(path)
    if not resume:
        check_directory(out, force)
        if force and out.exists():
            shutil.rmtree(out)
    return out


def _write_csv(path: Path, rows: list[dict]) -> None:
    import csv

    fields = list(dict.fromkeys(k for r in rows for k in r))  # rows may differ (each controller its gains)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _with_gains(sc, gains_file):
    """``sc`` with the ``[gains.NAME]`` tables of ``gains_file`` (e.g. a tuning's gains.toml) over its own."""
    if not gains_file:
        return sc
    from t3kr_pin.experiments.scenario import SHIPPED_GAINS, load_gains

    if not sc.is_t3kr and gains_file in SHIPPED_GAINS:
        raise ArgumentError(f"--gains {gains_file}: the shipped gains were tuned on the T3KR; robot {sc.robot_spec.name!r} "
                            "takes its scaled gains or a gains.toml tuned on it (`t3kr tune`)")
    merged = {k: dict(v) for k, v in sc.gains.items()}
    for name, table in load_gains(gains_file, None if sc.is_t3kr else sc.load_robot()).items():
        merged.setdefault(name, {}).update(table)
    return sc.replace(gains=merged)


def _cmd_precompile(args: argparse.Namespace) -> int:
    """Compile every numba kernel once into numba's cache, beside the installed sources: the kernels of
    ``t3kr reproduce`` (by running it without figures in a scratch directory) and the first samples of
    the laws it does not run (PD, PD+, CT), so later commands load them instead of compiling."""
    import contextlib
    import io
    import tempfile

    from t3kr_pin.control import CONTROLLERS
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import warm_up

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):  # the table: not needed
        code = _cmd_reproduce(argparse.Namespace(
            out=str(Path(tmp) / "out"), quick=False, no_figures=True, workers=None, force=False, gains=None, no_progress=True,
        ))
        warm_up(load_scenario("scenario1"), [n for n in CONTROLLERS if n not in ("rise", "ffpd", "erise+")])
    print(f"t3kr: every kernel is in numba's cache ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    return code


def _cmd_check(args: argparse.Namespace) -> int:
    """Check every file given, one line each: ``ok`` on stdout, or its first error on stderr (naming the
    file, as every error does); exit code 2 if any failed."""
    from t3kr_pin.experiments import load_scenario, plan_scenario

    failed = 0
    for source in args.scenarios:
        try:
            sc = load_scenario(source)
            plan, ref = plan_scenario(sc)
        except T3KRError as err:  # one line, naming the file (the planner's errors too: plan_scenario)
            failed += 1
            print(f"t3kr: error: {err}", file=sys.stderr, flush=True)
            continue
        robot = "" if sc.is_t3kr else f"robot {sc.load_robot()!r}, "
        print(f"{source}: ok - {robot}{len(sc.picks)} objects, cycle {plan.duration:.3f} s, {len(ref)} samples of "
              f"{sc.plant.control_period * 1e3:g} ms, controllers on the {sc.controller_model} model", flush=True)
        for key, value, why in sc.derived:  # what the robot's files did not give, and how it was derived
            print(f"  derived plant.{key} = {value:.4g}: {why}", flush=True)
        if not sc.is_t3kr:
            from t3kr_pin.control import CONTROLLERS, DEFAULT_BANDWIDTH

            given = sorted(set(CONTROLLERS) - set(sc.gains))
            print(f"  derived gains of {', '.join(given)}: scaled to the robot's inertia at home for a {DEFAULT_BANDWIDTH:g} "
                  "rad/s bandwidth (t3kr_pin.control.scaled_gains; [gains.NAME] overrides)", flush=True)
    return 2 if failed else 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.delta_rule import tune_delta

    t = tune_delta([load_scenario("scenario1"), load_scenario("scenario2")], workers=args.workers)
    names = list(t.rows[0][1])
    print(f"{'delta':>8s}" + "".join(f"{n + ' RMSE_x [mm] (sat)':>30s}" for n in names))
    for d, row in t.rows:
        cells = [("failed" if sat < 0 else f"{r:.4f} ({sat})") for r, sat in row.values()]
        print(f"{d:8.0e}" + "".join(f"{c:>30s}" for c in cells))
    print(f"rule: {t.rule}\nchosen delta = {t.chosen:.0e}")
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from t3kr_pin.chain.loader import load_closed_chain
    from t3kr_pin.chain.mjcf import export_mjcf
    from t3kr_pin.errors import ExportError
    from t3kr_pin.t3kr.robot import T3KR

    if (args.urdf is None) != (args.yaml is None):
        raise ExportError("--urdf and --yaml go together (a closed chain needs both files)")
    if args.scenario is not None and args.urdf is not None:
        raise ExportError("--scenario and --urdf/--yaml both name a robot; give one")
    if args.scenario is not None:  # the scenario's robot (the T3KR's generated files, or the chain it loads)
        from t3kr_pin.experiments import load_scenario

        sc = load_scenario(args.scenario)
        chain = T3KR.load().chain if sc.is_t3kr else sc.load_robot().chain
    else:
        chain = T3KR.load().chain if args.urdf is None else load_closed_chain(args.urdf, args.yaml)
    ex = export_mjcf(
        chain, args.out, timestep=args.timestep, integrator=args.integrator, impedance=args.impedance, overwrite=args.force
    )
    print(f"wrote {args.out}: {len(ex.joints)} joints, {len(ex.actuators)} motors, {len(chain.loops)} loops "
          f"(timestep {ex.timestep:g} s, solref {ex.solref[0]:g} s, impedance {ex.solimp[0]:g}), {ex.geoms} visual geoms")
    if ex.mesh_visuals:
        print(f"  mesh visuals not exported (their files belong to the URDF's package): {', '.join(ex.mesh_visuals)}")
    for link, host in ex.folded:
        print(f"  massless link {link} folded into {host}")
    for link, what in ex.regularised:
        print(f"  {link}: {what}")
    return 0


def _cmd_export_controller(args: argparse.Namespace) -> int:
    from t3kr_pin.errors import ExportError
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import build_controller
    from t3kr_pin.export import build, export_controller
    from t3kr_pin.output import check_directory, staged_directory
    from t3kr_pin.params import T3KRParams
    from t3kr_pin.t3kr.robot import T3KR

    check_directory(args.out, args.force)  # before the work: a wrong --out loses nothing
    sc = _with_gains(load_scenario(args.scenario), args.gains)
    if args.model is not None:
        sc = (sc.replace(controller_model=_controller_model_option(args.model, ExportError, "--model")) if sc.is_t3kr
              else sc.with_controller_model(args.model))
    if sc.is_t3kr:
        params = T3KRParams()
        ctrl = build_controller(sc, args.controller, params)
        home = np.array([*sc.home, 0.0])  # the cycle starts and ends there (x, y, z [m], psi [rad])
        gear, limit, start_q = params.gear_ratio, params.joint_torque_limit, T3KR.from_params(params).kinematics.inverse_kinematics(home)
    else:  # another robot: its closure starts at its home, where its cycle starts
        robot = sc.load_robot()
        ctrl = build_controller(sc, args.controller)
        home, gear, limit, start_q = None, robot.limits.gear_ratio, robot.limits.joint_torque, robot.home
    start = time.perf_counter()
    print(f"t3kr: compiling {args.controller} for C (numba, then LLVM; ~5 s)", file=sys.stderr, flush=True)
    with staged_directory(args.out, args.force) as stage:  # all files or none (a failed build, Ctrl-C)
        ex = export_controller(
            ctrl, stage, control_period=sc.plant.control_period, gear_ratio=gear,
            joint_torque_limit=limit, velocity_filter_cutoff=sc.plant.velocity_filter_cutoff,
            pose_guess=home, start_angles=start_q, cpu=args.cpu,
            provenance={"scenario": sc.name, "robot": sc.robot_spec.name, "gains_file": args.gains or "",
                        "controller_model": sc.controller_model,
                        **({"arm_inertia_error": sc.plant.arm_inertia_error, "gain_side": sc.gain_side} if sc.is_t3kr else
                           {"model_error": sc.model_error, "link_errors": dict(sc.link_errors)})},
        )
        built = ""
        if not args.no_build:
            build(stage)
            built = ", built (libt3kr_ctrl.a, libt3kr_ctrl.so, example, bench)"
    print(f"wrote {args.out}/: {ex.controller} ({ex.law}, model {ex.model}) for {ex.cpu}, a {8 * ex.struct_doubles}-byte "
          f"t3kr_ctrl{built} in {time.perf_counter() - start:.1f} s")
    print(f"  the kernel calls only: {', '.join(ex.externals) or 'nothing'} (the C maths library)")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.identify import identify, report_markdown, report_rows
    from t3kr_pin.output import check_directory, staged_directory

    check_directory(args.out, args.force)  # before the work: a wrong --out loses nothing
    sc = load_scenario(args.scenario)
    start = time.perf_counter()
    if not sc.is_t3kr:
        return _identify_chain(sc, args, start)
    res = identify(sc, seed=args.seed, progress=lambda msg: print(f"t3kr: {msg}", file=sys.stderr, flush=True))
    with staged_directory(args.out, args.force) as stage:  # all files or none
        (stage / "model.toml").write_text(res.model().to_toml(), encoding="utf-8")
        _write_csv(stage / "report.csv", report_rows(res))
        (stage / "report.md").write_text(report_markdown(res), encoding="utf-8")
        t, measured, predicted = res.figures_data
        plots.identification_validation(t, measured, predicted, res.validation["identified"][1],
                                        title=f"{sc.name}: cross-validation on the pick-and-throw cycle").savefig(
            stage / "validation_torques.png", dpi=110)
        ex = res.excitation.excitation
        te = np.linspace(0.0, ex.period, 400)
        from t3kr_pin.t3kr.robot import T3KR

        qe = ex.motion(te)[0]
        plots.excitation(te, qe, T3KR.load().kinematics.forward_kinematics_batch(qe),
                         title=f"optimised excitation, one period (cond(W) of its measurement: {res.condition_number:.1f})").savefig(
            stage / "excitation.png", dpi=110)
    e = res.estimate
    for note in res.notes:
        print(f"t3kr: note: {note}", file=sys.stderr)
    print(f"{sc.name}: cond(W) = {res.condition_number:.1f} (SI; {res.scaled_condition_number:.0f} in relative parameters), "
          f"largest %sigma {e.rel_std_pct.max():.2f} %")
    print(f"{'parameter':>10s} {'identified':>12s} {'%sigma':>7s} {'true':>12s} {'error':>8s} {'nominal':>12s}  unit")
    for row in report_rows(res):
        print(f"{row['parameter']:>10s} {row['consistent']:12.6g} {row['rel_std_pct']:7.2f} {row['true']:12.6g} "
              f"{row['error_pct']:+7.2f}% {row['nominal']:12.6g}  {row['unit']}")
    print("cycle torque error (cross-validation): " + ", ".join(f"{k} {v[1]:.2f} %" for k, v in res.validation.items()))
    print("mass matrix vs the true robot's, max over the box: "
          + ", ".join(f"{k} {100 * v[1]:.2f} %" for k, v in res.mass_matrix_error.items()))
    c = res.chain
    print(f"closed chain: {len(c.names)} base parameters, cond {c.condition_number:.0f}, LMI-consistent residual "
          f"{c.consistent.cost_pct:+.2f} % vs least squares")
    print(f"wrote {args.out}/: model.toml, report.csv, report.md, validation_torques.png, excitation.png "
          f"in {time.perf_counter() - start:.1f} s; use it with [controllers] model = \"identified:{Path(args.out) / 'model.toml'}\"")
    return 0


def _identify_chain(sc, args, start: float) -> int:
    """``t3kr identify`` of a scenario whose robot is a loaded chain: its base parameters and the consistent model."""
    from t3kr_pin import plots
    from t3kr_pin.experiments.identify_chain import chain_report_markdown, chain_report_rows, identify_chain
    from t3kr_pin.output import staged_directory

    res = identify_chain(sc, seed=args.seed, progress=lambda msg: print(f"t3kr: {msg}", file=sys.stderr, flush=True))
    with staged_directory(args.out, args.force) as stage:  # all files or none
        (stage / "model.toml").write_text(res.model().to_toml(), encoding="utf-8")
        _write_csv(stage / "report.csv", chain_report_rows(res))
        (stage / "report.md").write_text(chain_report_markdown(res), encoding="utf-8")
        t, measured, predicted = res.figures_data
        plots.identification_validation(t, measured, predicted, res.validation["identified"][1],
                                        title=f"{sc.name}: cross-validation on the pick-and-throw cycle").savefig(
            stage / "validation_torques.png", dpi=110)
        te, qe, Xe = res.excitation_data
        plots.excitation(te, qe, Xe, title=f"the chosen excitation, one period (cond(W_base) {min(res.candidate_conditions):.3g})").savefig(
            stage / "excitation.png", dpi=110)
    for note in res.notes:
        print(f"t3kr: note: {note}", file=sys.stderr)
    rel = res.estimate.rel_std_pct
    print(f"{sc.name} ({res.robot}): {res.base.size} base parameters, cond(W_base) {res.condition_number:.3g}; {len(res.base_names)} "
          f"essential, %sigma median {np.median(rel):.2f}, largest {rel.max():.2f}")
    print("cycle torque error (cross-validation): " + ", ".join(f"{k} {v[1]:.2f} %" for k, v in res.validation.items()))
    print("mass matrix vs the true chain's: " + ", ".join(f"{k} median {100 * v[0]:.2f} %, max {100 * v[1]:.2f} %"
                                                         for k, v in res.mass_matrix_error.items()))
    print(f"wrote {args.out}/: model.toml, report.csv, report.md, validation_torques.png, excitation.png "
          f"in {time.perf_counter() - start:.1f} s; use it with [controllers] model = \"identified:{Path(args.out) / 'model.toml'}\"")
    return 0


def _controller_model_option(text: str, error=T3KRError, option: str = "--controller-model") -> str:
    """``--model``: codourey, exact, or identified:PATH (a model file, relative to the current directory, read now)."""
    from t3kr_pin.t3kr.identified import identified_path, resolve_identified

    if identified_path(text) is not None:
        return resolve_identified(text, Path.cwd())  # a missing or bad file: one line naming it
    if text not in ("codourey", "exact"):
        raise error(f"{option} {text!r}; expected codourey, exact or identified:PATH (a `t3kr identify` model.toml)")
    return text


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number > 0")
    return value


def _reserve(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value < 0.5:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a fraction of the torque limit in [0, 0.5)")
    return value


def _workers(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected at least 1 worker process")
    return value


def _version() -> str:
    """The installed distribution's version (``unknown`` when run from a tree that is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("t3kr-pin")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _dask_options(p: argparse.ArgumentParser) -> None:
    """The options of a command that runs on Dask."""
    g = p.add_argument_group("Dask")
    g.add_argument("--workers", type=_workers, default=None, help="local Dask worker processes (default: all cores)")
    g.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--verbose", action="store_true", help="show the Dask workers' logs (default: quiet; a failed case is one line)")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, ``t3kr: warning: ...``: no source line, no file position."""
    text = " ".join(str(message).split())
    print(f"t3kr: warning: {text}", file=sys.stderr if file is None else file)


def _parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line's arguments (argparse exits on ``--help`` and on a usage error)."""
    from t3kr_pin.control import CONTROLLERS

    parser = argparse.ArgumentParser(prog="t3kr", description=__doc__)
    parser.add_argument("--version", action="version", version=f"t3kr (t3kr-pin) {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("model", help="print every parameter, with the reason for every assumed value")
    p = sub.add_parser("reproduce", help="reproduce Table 3 and Figures 2-6 of the paper")
    p.add_argument("--out", default=None, help="output directory (default: out, or out-quick with --quick)")
    p.add_argument("--quick", action="store_true", help="the default (exact-plant) variant only")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures and the HTML animation")
    p.add_argument("--workers", type=_workers, default=None, help="processes (default: all cores)")
    p.add_argument("--force", action="store_true", help="replace the earlier results in --out")
    p.add_argument("--gains", default=None, help="a TOML file of [gains.NAME] tables over Table 2's (e.g. a tuning's gains.toml)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = sub.add_parser("budget", help="error budget: each modelled effect switched off in turn")
    p.add_argument("--out", default=None, help="also write error_budget.json into this directory")
    p.add_argument("--workers", type=_workers, default=None)
    p.add_argument("--force", action="store_true", help="replace the earlier results in --out")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("simulate", help="run one controller on a scenario file")
    p.add_argument("scenario", help="a scenario TOML file, or scenario1 / scenario2")
    p.add_argument("--controller", required=True, help=f"one of {sorted(CONTROLLERS)}")
    p.add_argument("--model", choices=["exact", "codourey"], default=None, help="plant model (overrides the file)")
    p.add_argument("--controller-model", default=None,
                   help="the controllers' model: codourey, exact or identified:PATH (overrides the file's [controllers] model)")
    p.add_argument("--gains", default=None, help="a TOML file of [gains.NAME] tables (e.g. a tuning's gains.toml)")
    p.add_argument("--plan", default=None,
                   help="track this plan.json (from `t3kr plan`, a frontier point) or the shipped operating-point instead of the S-curve")
    p.add_argument("--out", default=None, help="also write the run's time series, metrics.json and figures into this directory")
    p.add_argument("--force", action="store_true", help="replace the earlier results in --out")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("plan", help="plan the scenario's cycle: S-curve, toppra or CasADi; plan.json and a comparison figure")
    p.add_argument("scenario", help="a scenario TOML file, or scenario1 / scenario2")
    p.add_argument("--method", choices=["scurve", "toppra", "casadi", "all"], default=None,
                   help="planner (default casadi for the T3KR; scurve, the only one, for another robot)")
    p.add_argument("--limits", choices=["same", "same-jerk", "torque", "all"], default="same-jerk",
                   help="besides torque and joint limits: same = the S-curve's TCP velocity and acceleration caps; "
                   "same-jerk (default) = its jerk cap too (CasADi only); torque = nothing more")
    p.add_argument("--intervals", type=_workers, default=24, help="CasADi's constant-jerk intervals per phase (default 24)")
    p.add_argument("--torque-reserve", type=_reserve, default=None,
                   help="fraction of the motor torque kept for feedback, in [0, 0.5) (default 0.2: see `t3kr model`)")
    p.add_argument("--jerk-cap", type=_positive_float, default=None, help="per-axis TCP jerk bound [m/s^3] (casadi, scurve)")
    p.add_argument("--release-acceleration", type=_positive_float, default=None,
                   help="per-axis TCP acceleration bound at each release [m/s^2] (casadi, toppra)")
    p.add_argument("--reference", choices=["sampled", "zoh"], default="sampled",
                   help="the accelerations the file hands the controllers: the plan's samples (default), or those a "
                        "torque held over each period follows exactly on the nominal plant")
    p.add_argument("--release-window", type=_positive_float, default=0.01,
                   help="toppra: half-width of the release window [s] (default 0.01)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="replace the earlier results in --out")
    p = sub.add_parser("view", help="simulate a scenario and show it in the meshcat viewer")
    p.add_argument("scenario", help="a scenario TOML file, or scenario1 / scenario2")
    p.add_argument("--controller", default="erise+", help=f"one of {sorted(CONTROLLERS)} (default erise+)")
    p.add_argument("--slow-down", type=_positive_float, default=1.0, help="playback slower by this factor (> 0)")
    p.add_argument("--html", default=None, help="write a static HTML file instead of serving")
    p.add_argument("--force", action="store_true", help="replace an existing --html file")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("montecarlo", help="the controllers on many perturbed cases (on Dask): failure rates, distributions")
    p.add_argument("scenario", help="a scenario TOML file (its [montecarlo] table), or scenario1 / scenario2")
    p.add_argument("--runs", type=_workers, required=True, help="number of perturbed cases")
    p.add_argument("--controllers", default="rise,ffpd,erise+,erise+b", help="comma-separated (default rise,ffpd,erise+,erise+b)")
    p.add_argument("--seed", type=int, default=0, help="study seed: case k is drawn from (seed, k) only")
    _dask_options(p)
    p.add_argument("--gains", default=None,
                   help="a TOML file of [gains.NAME] tables (a tuning's or a frontier point's gains.toml), or a shipped name: "
                        "operating-point, erise+-robust")
    p.add_argument("--plan", default=None,
                   help="every case tracks this plan.json (a frontier point's, `t3kr plan`'s), or the shipped operating-point")
    p.add_argument("--controller-model", default=None,
                   help="the controllers' model: codourey, exact or identified:PATH (overrides the file's [controllers] model)")
    p.add_argument("--out", required=True, help="the study's directory")
    p.add_argument("--resume", action="store_true", help="complete an interrupted study in --out")
    p.add_argument("--force", action="store_true", help="discard a previous study in --out")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("tune", help="equal-budget gain tuning (Optuna) on training cases, judged on held-out cases")
    p.add_argument("scenario", help="a scenario TOML file (its [montecarlo] table perturbs the cases), or scenario1 / scenario2")
    p.add_argument("--controller", default="rise,ffpd,erise+", help="comma-separated; each gets the same budget")
    p.add_argument("--trials", type=_workers, required=True, help="trials per controller")
    p.add_argument("--train", type=_workers, default=8, help="training cases per trial (default 8)")
    p.add_argument("--heldout", type=_workers, default=50, help="held-out cases (default 50)")
    p.add_argument("--seed", type=int, default=0, help="seed of the cases and the sampler")
    p.add_argument("--sampler", choices=["tpe", "cmaes"], default="tpe", help="Optuna sampler (default tpe)")
    p.add_argument("--objective", choices=["rmse", "landing", "cvar-landing"], default="rmse",
                   help="rmse (mean RMSE_x, a failed case scoring 10 mm; default), landing (mean worst landing miss) or "
                        "cvar-landing (its CVaR 0.9); with landing objectives a failed case makes the trial infeasible")
    _dask_options(p)
    p.add_argument("--plans", default=None,
                   help="comma-separated plan.json files (other reserves, jerk caps, speeds): case k tracks plan k mod n "
                        "(default: the scenario's S-curve)")
    p.add_argument("--out", required=True, help="directory: optuna.journal, tuning.csv, heldout.csv, gains.toml")
    p.add_argument("--resume", action="store_true", help="continue the studies in --out (up to --trials)")
    p.add_argument("--force", action="store_true", help="discard earlier results in --out")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("frontier", help="throughput against landing precision: plans and gains searched together (Optuna, Dask)")
    p.add_argument("scenario", help="the task: a scenario TOML file (its [montecarlo] table perturbs the cases), or scenario1 / scenario2")
    p.add_argument("--controllers", default="ffpd,erise+,erise+b", help="comma-separated; each gets the same budget (default ffpd,erise+,erise+b)")
    p.add_argument("--trials", type=_workers, default=64, help="trials per controller (default 64)")
    p.add_argument("--train", type=_workers, default=8, help="training cases per trial (default 8)")
    p.add_argument("--heldout", type=_workers, default=100, help="held-out cases per frontier point (default 100)")
    p.add_argument("--planners", default=None,
                   help="comma-separated planners searched (default all three; scurve for a robot other than the T3KR)")
    p.add_argument("--references", default=None,
                   help="reference kinds searched: sampled (the plan's accelerations), zoh (consistent with the torque hold)")
    p.add_argument("--batch", type=_workers, default=8, help="trials asked and told together (default 8; results do not depend on --workers)")
    p.add_argument("--sampler", choices=["tpe", "nsga2"], default="tpe", help="Optuna's multi-objective sampler (default tpe)")
    p.add_argument("--seed", type=int, default=0, help="seed of the cases and the sampler")
    _dask_options(p)
    p.add_argument("--out", required=True, help="directory: frontier.csv, frontier.png, optuna.journal, plans/, points/")
    p.add_argument("--resume", action="store_true", help="continue the frontier in --out (up to --trials)")
    p.add_argument("--force", action="store_true", help="discard earlier results in --out")
    p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("check", help="validate scenario files and plan their cycles, without simulating")
    p.add_argument("scenarios", nargs="+", help="scenario TOML files, or scenario1 / scenario2")
    sub.add_parser("precompile", help="compile every numba kernel once into the cache (the set-up does it; ~25 s)")
    p = sub.add_parser("tune-delta", help="re-run the delta tuning of ERISE+ (paper step v)")
    p.add_argument("--workers", type=_workers, default=2)
    p = sub.add_parser("export-mjcf", help="write the robot (or any URDF + loop YAML) as MuJoCo MJCF")
    p.add_argument("out", help="the MJCF file to write (e.g. t3kr.xml)")
    p.add_argument("--scenario", default=None, help="the robot of this scenario (e.g. delta; default: the T3KR)")
    p.add_argument("--urdf", default=None, help="URDF of another closed chain (default: the T3KR)")
    p.add_argument("--yaml", default=None, help="its loop-closure YAML (with --urdf)")
    p.add_argument("--timestep", type=_positive_float, default=4e-4, help="MuJoCo step [s] (default 0.0004)")
    p.add_argument("--integrator", default="implicitfast", help="Euler, implicit, implicitfast (default) or RK4")
    p.add_argument("--impedance", type=_positive_float, default=0.9999, help="loop constraints' solimp, <= 0.9999 (default)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p = sub.add_parser("identify", help="identify the true robot of a scenario: excitation, measurement, estimation; model.toml")
    p.add_argument("scenario", nargs="?", default="identification",
                   help="a scenario TOML file whose [robot] table is the true robot (default: the shipped 'identification')")
    p.add_argument("--out", required=True, help="directory for model.toml, report.csv, report.md and the figures")
    p.add_argument("--seed", type=int, default=0, help="seed of the excitation's start, the encoder and the torque noise")
    p.add_argument("--force", action="store_true", help="replace an existing --out directory")
    p = sub.add_parser("export-controller", help="write a controller as a self-contained C99 library (gains and model baked in)")
    p.add_argument("controller", help="pd, ffpd, pd+, ct, rise or erise+")
    p.add_argument("--scenario", default="scenario1", help="the scenario whose gains, model and timing it takes (default scenario1)")
    p.add_argument("--gains", default=None, help="a TOML file of [gains.NAME] tables (e.g. a tuning's gains.toml)")
    p.add_argument("--model", default=None,
                   help="the controller's model: codourey, exact or identified:PATH (a t3kr identify model.toml; default: the scenario's)")
    p.add_argument("--cpu", default="native", help="LLVM CPU of the object: native (default), generic, x86-64-v3...")
    p.add_argument("--out", required=True, help="the folder to write")
    p.add_argument("--no-build", action="store_true", help="write the files only (do not run make)")
    p.add_argument("--force", action="store_true", help="write into an existing, non-empty --out")
    return parser.parse_args(argv)


def _announce_compiling(command: str) -> None:
    """Say on stderr what ``command`` will compile on an empty numba cache, and for how long."""
    compiling = []  # (what, estimated seconds)
    if command not in ("model", "export-mjcf", "check", "plan", "export-controller"):
        from t3kr_pin.sim.kernels import COMPILE_ESTIMATE_S, kernels_cached

        if not kernels_cached():
            compiling.append(("the simulation kernels", COMPILE_ESTIMATE_S))
    if command not in ("model", "export-mjcf", "export-controller"):  # every other command plans a cycle
        from t3kr_pin.trajectories import release_search

        if not release_search.compiled_cached():
            compiling.append(("the release planner", release_search.COMPILE_ESTIMATE_S))
    if compiling:
        print(
            f"t3kr: compiling {' and '.join(w for w, _ in compiling)} once, ~{sum(s for _, s in compiling)} s "
            f"(numba caches {'them' if len(compiling) > 1 else 'it'} for later runs)",
            file=sys.stderr,
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``t3kr`` console script; returns the exit code.

    A Ctrl-C at any point after the package's import, start-up imports included, ends the
    command with exit code 130 and one line on stderr.
    """
    commands = {
        "model": _cmd_model,
        "reproduce": _cmd_reproduce,
        "budget": _cmd_budget,
        "simulate": _cmd_simulate,
        "view": _cmd_view,
        "tune-delta": _cmd_tune,
        "export-mjcf": _cmd_export_mjcf,
        "export-controller": _cmd_export_controller,
        "check": _cmd_check,
        "montecarlo": _cmd_montecarlo,
        "tune": _cmd_tune_gains,
        "frontier": _cmd_frontier,
        "plan": _cmd_plan,
        "precompile": _cmd_precompile,
        "identify": _cmd_identify,
    }
    args = None
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    try:
        args = _parse(argv)
        _announce_compiling(args.command)
        return commands[args.command](args)
    except T3KRError as err:
        print(f"t3kr: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        note = getattr(args, "on_interrupt", None) or "nothing was written, earlier results are unchanged"
        print(f"t3kr: interrupted; {note}", file=sys.stderr)
        if argv is None:  # the command itself: skip interpreter teardown, whose extension modules
            # (nanobind) report the objects an interrupted computation left behind, after our one line
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(130)
        return 130
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
