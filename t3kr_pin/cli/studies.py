"""Studies on Dask: ``montecarlo``, ``tune``, ``frontier``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from t3kr_pin.cli.common import controller_list, landing_text, plan_path, study_dir, with_controller_model, with_gains, write_csv
from t3kr_pin.cli.options import (
    controller_model_option,
    count,
    dask_options,
    force_option,
    gains_option,
    out_option,
    plan_option,
    progress_option,
    scenario_argument,
    seed_option,
)
from t3kr_pin.errors import ArgumentError

__all__ = ["register"]


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import warm_up
    from t3kr_pin.experiments.studies import MonteCarloStudy, dask_client, montecarlo, summarize
    from t3kr_pin.experiments.studies.montecarlo import driving_parameter

    sc = with_gains(load_scenario(args.scenario), args.gains)
    if args.controller_model:
        sc = with_controller_model(sc, args.controller_model)
    controllers = controller_list(args.controllers, "--controllers")
    out = study_dir(args.out, args.resume, args.force)
    args.on_interrupt = f"the cases finished so far are kept in {out / 'runs.csv'}; rerun with --resume to complete the study"
    study = MonteCarloStudy(sc, args.runs, controllers, args.seed, plan_file=plan_path(args.plan))
    if args.plan:
        study.planned()  # a plan file that does not fit the task is refused before any work
    warm_up(sc, controllers)  # compile once here; the workers load the kernels from numba's cache
    t0 = time.perf_counter()
    with dask_client(args.workers, args.scheduler, args.verbose) as client:
        rows = montecarlo(study, out, client=client, resume=args.resume, progress=not args.no_progress)
    wall = time.perf_counter() - t0
    summary = summarize(rows, controllers)
    write_csv(out / "summary.csv", summary)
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
        fl = landing_text(r)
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
    controllers = controller_list(args.controller, "--controller")
    plans, label = [], ""
    if args.plans:  # plan variations: training and held-out case k tracks plan k mod n
        import hashlib

        from t3kr_pin.experiments.planning import load_plan_for

        files = [plan_path(p.strip()) for p in args.plans.split(",") if p.strip()]
        plans = [load_plan_for(sc, f) for f in files]
        label = hashlib.sha256(b"".join(Path(f).read_bytes() for f in files)).hexdigest()[:12]
    out = study_dir(args.out, args.resume, args.force)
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
    write_csv(out / "heldout.csv", held)
    lines = ["# Gains tuned by `t3kr tune` (equal budget per controller; see tuning.csv and heldout.csv)"]
    for r in results:
        lines.append(f"[gains.\"{r.controller}\"]")
        lines += [f"{k} = {v!r}" for k, v in r.best.items()]
    (out / "gains.toml").write_text("\n".join(lines) + "\n")
    write_csv(out / "tuning.csv", [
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
    if args.plan_model:
        sc = sc.with_plan_model(args.plan_model)
    controllers = controller_list(args.controllers, "--controllers")
    from t3kr_pin.experiments.planning import PLANNERS, REFERENCES

    # defaults: every planner; every reference on the T3KR, the sampled one on another robot (zoh is the T3KR plant's)
    planners = tuple(p.strip() for p in (args.planners or ",".join(PLANNERS)).split(",") if p.strip())
    references = tuple(r.strip() for r in (args.references or ",".join(sc.kind.references)).split(",") if r.strip())
    if not planners or any(p not in PLANNERS for p in planners):  # before the compile and the cluster
        raise ArgumentError(f"--planners {args.planners!r}; expected some of {list(PLANNERS)}")
    if not references or any(r not in REFERENCES for r in references):
        raise ArgumentError(f"--references {args.references!r}; expected some of {list(REFERENCES)}")
    try:
        windows = tuple(float(w) for w in (args.windows or "0").split(",") if w.strip())
    except ValueError:
        raise ArgumentError(f"--windows {args.windows!r}; expected comma-separated half-widths [s], e.g. 0,0.002,0.004") from None
    if not windows or not all(0.0 <= w <= 0.05 for w in windows):
        raise ArgumentError(f"--windows {args.windows!r}; expected half-widths in [0, 0.05] s")
    out = study_dir(args.out, args.resume, args.force)
    args.on_interrupt = f"the trials finished so far are kept in {out}; rerun with --resume to continue"
    warm_up(sc, controllers)
    t0 = time.perf_counter()
    points = []
    with dask_client(args.workers, args.scheduler, args.verbose) as client:
        for c in controllers:
            points += frontier(sc, c, args.trials, args.train, args.heldout, args.seed, out, client, planners, args.batch,
                               args.sampler, progress=not args.no_progress, references=references, windows=windows)
    rows = frontier_rows(points)
    write_csv(out / "frontier.csv", rows)
    plots.frontier(rows, f"{sc.name}'s task: {args.trials} trials x {args.train} training cases, {args.heldout} held-out cases",
                   goal=(180.0, 1.0)).savefig(out / "frontier.png", dpi=110)
    print(f"{sc.name}: frontier of {', '.join(controllers)} in {time.perf_counter() - t0:.0f} s ({out})")
    arcs = windows != (0.0,)
    print(f"{'controller':>10s} {'point':>14s} {'planner':>7s} {'ref':>7s} {'G':>5s} {'ramp':>6s} {'reserve':>7s} {'a_rel':>5s} "
          + (f"{'arc ms':>6s} " if arcs else "") + f"{'throws/min':>10s} "
          f"{'failed':>7s} {'landing p50 / p95 / p99 [mm]':>29s} {'RMSE_x p95':>10s}")
    for r in rows:
        ex = "-" if r["rmse_x_mm_p95"] is None else f"{r['rmse_x_mm_p95']:.4f}"
        print(f"{r['controller']:>10s} {r['point']:>14s} {r['planner']:>7s} {r['reference']:>7s} {r['acceleration_g']:5.1f} "
              f"{r['jerk_ramp_time_s']:6.3f} {r['torque_reserve']:7.2f} {r['release_acceleration_m_s2']:5.0f} "
              + (f"{1e3 * r['ballistic_window_s']:6.1f} " if arcs else "")
              + f"{r['throws_per_minute']:10.1f} {100 * r['failure_rate']:6.1f}% {landing_text(r):>29s} {ex:>10s}"
              + ("  *" if r["on_frontier"] else ""))
    print(f"* on the held-out frontier; re-run a point: t3kr montecarlo {args.scenario} --plan {out}/points/POINT/plan.json "
          f"--gains {out}/points/POINT/gains.toml --controllers CONTROLLER --runs {args.heldout} --seed {2 * args.seed + 1}")
    return 0


def register(sub) -> dict:
    """Add ``montecarlo``, ``tune`` and ``frontier`` to the subparsers ``sub``; returns ``{command: function}``."""
    p = sub.add_parser("montecarlo", help="the controllers on many perturbed cases (on Dask): failure rates, distributions")
    scenario_argument(p, "its [montecarlo] table perturbs the cases")
    p.add_argument("--runs", type=count("perturbed case"), required=True, help="number of perturbed cases")
    p.add_argument("--controllers", default="rise,ffpd,erise+,erise+b", help="comma-separated (default rise,ffpd,erise+,erise+b)")
    seed_option(p, "study seed: case k is drawn from (seed, k) only")
    dask_options(p)
    gains_option(p, shipped=True)
    plan_option(p, "every case tracks")
    controller_model_option(p)
    out_option(p, "the study's directory")
    p.add_argument("--resume", action="store_true", help="complete an interrupted study in --out")
    force_option(p, "a previous study in --out")
    progress_option(p)
    p = sub.add_parser("tune", help="equal-budget gain tuning (Optuna) on training cases, judged on held-out cases")
    scenario_argument(p, "its [montecarlo] table perturbs the cases")
    p.add_argument("--controller", default="rise,ffpd,erise+", help="comma-separated; each gets the same budget")
    p.add_argument("--trials", type=count("trial"), required=True, help="trials per controller")
    p.add_argument("--train", type=count("training case"), default=8, help="training cases per trial (default 8)")
    p.add_argument("--heldout", type=count("held-out case"), default=50, help="held-out cases (default 50)")
    seed_option(p, "seed of the cases and the sampler")
    p.add_argument("--sampler", choices=["tpe", "cmaes"], default="tpe", help="Optuna sampler (default tpe)")
    p.add_argument("--objective", choices=["rmse", "landing", "cvar-landing"], default="rmse",
                   help="rmse (mean RMSE_x, a failed case scoring 10 mm; default), landing (mean worst landing miss) or "
                        "cvar-landing (its CVaR 0.9); with landing objectives a failed case makes the trial infeasible")
    dask_options(p)
    p.add_argument("--plans", default=None,
                   help="comma-separated plan.json files (other reserves, jerk caps, speeds): case k tracks plan k mod n "
                        "(default: the scenario's S-curve)")
    out_option(p, "directory: optuna.journal, tuning.csv, heldout.csv, gains.toml")
    p.add_argument("--resume", action="store_true", help="continue the studies in --out (up to --trials)")
    force_option(p)
    progress_option(p)
    p = sub.add_parser("frontier", help="throughput against landing precision: plans and gains searched together (Optuna, Dask)")
    scenario_argument(p, "the task; its [montecarlo] table perturbs the cases")
    p.add_argument("--controllers", default="ffpd,erise+,erise+b", help="comma-separated; each gets the same budget (default ffpd,erise+,erise+b)")
    p.add_argument("--trials", type=count("trial"), default=64, help="trials per controller (default 64)")
    p.add_argument("--train", type=count("training case"), default=8, help="training cases per trial (default 8)")
    p.add_argument("--heldout", type=count("held-out case"), default=100, help="held-out cases per frontier point (default 100)")
    p.add_argument("--planners", default=None,
                   help="comma-separated planners searched (default all three; on a robot other than the T3KR toppra and "
                        "casadi hold its torque only)")
    p.add_argument("--references", default=None,
                   help="reference kinds searched: sampled (the plan's accelerations), zoh (consistent with the torque hold; "
                        "the T3KR's); default both on the T3KR, sampled on another robot")
    p.add_argument("--plan-model", default=None,
                   help="the model every trial's plan holds the torque limits on: exact (default) or identified:PATH (the "
                        "T3KR's `t3kr identify` model.toml)")
    p.add_argument("--windows", default=None,
                   help="free-flight arcs searched: comma-separated half-widths [s] around each release (0: none), e.g. "
                        "0,0.002,0.004; default none (motion.ballistic_window)")
    p.add_argument("--batch", type=count("trial"), default=8, help="trials asked and told together (default 8; results do not depend on --workers)")
    p.add_argument("--sampler", choices=["tpe", "nsga2"], default="tpe", help="Optuna's multi-objective sampler (default tpe)")
    seed_option(p, "seed of the cases and the sampler")
    dask_options(p)
    out_option(p, "directory: frontier.csv, frontier.png, optuna.journal, plans/, points/")
    p.add_argument("--resume", action="store_true", help="continue the frontier in --out (up to --trials)")
    force_option(p)
    progress_option(p)
    return {"montecarlo": _cmd_montecarlo, "tune": _cmd_tune_gains, "frontier": _cmd_frontier}
