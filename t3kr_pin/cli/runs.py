"""One scenario, one run or plan: ``check``, ``plan``, ``simulate``, ``view``."""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time

import numpy as np

from t3kr_pin.cli.common import plan_path, with_controller_model, with_gains
from t3kr_pin.cli.options import (
    controller_model_option,
    count,
    force_option,
    gains_option,
    out_option,
    plan_option,
    positive_float,
    progress_option,
    reserve_fraction,
    scenario_argument,
)
from t3kr_pin.errors import T3KRError

__all__ = ["register"]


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
        robot = sc.load_robot()
        print(f"{source}: ok - robot {robot!r}, {len(sc.picks)} objects, cycle {plan.duration:.3f} s, {len(ref)} samples of "
              f"{sc.plant.control_period * 1e3:g} ms, controllers on the {sc.controller_model} model", flush=True)
        for key, value, why in sc.derived:  # what the robot's files did not give, and how it was derived
            print(f"  derived {key if '.' in key else 'plant.' + key} = {value:.4g}: {why}", flush=True)  # plant fields bare
        if not robot.paper_gains:
            from t3kr_pin.control import CONTROLLERS, DEFAULT_BANDWIDTH

            given = sorted(set(CONTROLLERS) - set(sc.gains))
            print(f"  derived gains of {', '.join(given)}: scaled to the robot's inertia at home for a {DEFAULT_BANDWIDTH:g} "
                  "rad/s bandwidth (t3kr_pin.control.scaled_gains; [gains.NAME] overrides)", flush=True)
    return 2 if failed else 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from t3kr_pin import plots
    from t3kr_pin.errors import PlanningError, ScenarioError
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.planning import LIMIT_SETS, METHODS, PLANNERS, plan_record, plan_summary_rows, plan_with, write_plan
    from t3kr_pin.output import check_directory, staged_directory
    from t3kr_pin.params import FeedbackBudget

    sc = load_scenario(args.scenario)
    if args.model:
        sc = sc.with_plan_model(args.model)
    reserve = FeedbackBudget().torque_reserve if args.torque_reserve is None else args.torque_reserve
    budget = FeedbackBudget(reserve, args.jerk_cap, args.release_acceleration, args.release_window, args.intervals)
    # CasADi when it holds the limit set asked for (the T3KR's closed forms hold the S-curve's caps), else the S-curve
    method = args.method or ("casadi" if args.limits in PLANNERS["casadi"].limit_sets_for(sc.load_robot()) else "scurve")
    methods = METHODS if method == "all" else (method,)
    limit_sets = LIMIT_SETS if args.limits == "all" else (args.limits,)
    check_directory(args.out, args.force)
    params = None  # the scenario's robot, nominal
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


def _cmd_simulate(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario, run
    from t3kr_pin.output import check_directory

    if args.out:
        check_directory(args.out, args.force)  # before the run: a bad --out loses nothing
    sc = with_gains(load_scenario(args.scenario), args.gains)
    if args.model:
        sc = sc.replace(plant_model=args.model)
    if args.controller_model:
        sc = with_controller_model(sc, args.controller_model)
    planned, what = None, ""
    if args.plan:
        from t3kr_pin.experiments.planning import load_plan_for

        planned = load_plan_for(sc, plan_path(args.plan))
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


def _cmd_view(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments import load_scenario, plan_scenario, run
    from t3kr_pin.output import check_file, staged_file
    from t3kr_pin.viz import scene_for, start_viewer, stop_viewer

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
        scene = scene_for(sc.load_robot(), viewer)  # its URDF's visuals, or its closed skeleton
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


def register(sub) -> dict:
    """Add ``check``, ``plan``, ``simulate`` and ``view`` to the subparsers ``sub``; returns ``{command: function}``."""
    from t3kr_pin.control import CONTROLLERS

    p = sub.add_parser("check", help="validate scenario files and plan their cycles, without simulating")
    p.add_argument("scenarios", nargs="+", help="scenario TOML files, or shipped ones: scenario1, scenario2, delta, ...")
    p = sub.add_parser("plan", help="plan the scenario's cycle: S-curve, toppra or CasADi; plan.json and a comparison figure")
    scenario_argument(p)
    p.add_argument("--method", choices=["scurve", "toppra", "casadi", "all"], default=None,
                   help="planner (default casadi for the T3KR, scurve for another robot, whose toppra and casadi "
                        "plans take --limits torque)")
    p.add_argument("--limits", choices=["same", "same-jerk", "torque", "all"], default="same-jerk",
                   help="besides torque and joint limits: same = the S-curve's TCP velocity and acceleration caps; "
                   "same-jerk (default) = its jerk cap too (CasADi only); torque = nothing more")
    p.add_argument("--intervals", type=count("interval"), default=24, help="CasADi's constant-jerk intervals per phase (default 24)")
    p.add_argument("--torque-reserve", type=reserve_fraction, default=None,
                   help="fraction of the motor torque kept for feedback, in [0, 0.5) (default 0.2: see `t3kr model`)")
    p.add_argument("--jerk-cap", type=positive_float, default=None, help="per-axis TCP jerk bound [m/s^3] (casadi, scurve)")
    p.add_argument("--release-acceleration", type=positive_float, default=None,
                   help="per-axis TCP acceleration bound at each release [m/s^2] (casadi, toppra)")
    p.add_argument("--reference", choices=["sampled", "zoh"], default="sampled",
                   help="the accelerations the file hands the controllers: the plan's samples (default), or those a "
                        "torque held over each period follows exactly on the nominal plant")
    p.add_argument("--model", default=None,
                   help="the model the torque limits are held on: exact (default, the nominal robot) or identified:PATH "
                        "(a `t3kr identify` model.toml of the T3KR: plan on the robot you identified)")
    p.add_argument("--release-window", type=positive_float, default=0.01,
                   help="toppra: half-width of the release window [s] (default 0.01)")
    out_option(p, "output directory")
    force_option(p)
    p = sub.add_parser("simulate", help="run one controller on a scenario file")
    scenario_argument(p)
    p.add_argument("--controller", required=True, help=f"one of {sorted(CONTROLLERS)}")
    p.add_argument("--model", choices=["exact", "codourey"], default=None, help="the T3KR's plant model (overrides the file)")
    controller_model_option(p)
    gains_option(p, shipped=True)
    plan_option(p, "track")
    out_option(p, "also write the run's time series, metrics.json and figures into this directory", required=False)
    force_option(p)
    progress_option(p)
    p = sub.add_parser("view", help="simulate a scenario and show it in the meshcat viewer")
    scenario_argument(p)
    p.add_argument("--controller", default="erise+", help=f"one of {sorted(CONTROLLERS)} (default erise+)")
    p.add_argument("--slow-down", type=positive_float, default=1.0, help="playback slower by this factor (> 0)")
    p.add_argument("--html", default=None, help="write a static HTML file instead of serving")
    force_option(p, "an existing --html file")
    progress_option(p)
    return {"check": _cmd_check, "plan": _cmd_plan, "simulate": _cmd_simulate, "view": _cmd_view}
