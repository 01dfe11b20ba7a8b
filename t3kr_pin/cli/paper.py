"""The paper's own experiments on the T3KR: ``model``, ``reproduce``, ``budget``, ``tune-delta``, ``precompile``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from t3kr_pin.cli.common import with_gains
from t3kr_pin.cli.options import count, force_option, out_option, progress_option

__all__ = ["register"]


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


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from t3kr_pin.experiments.report import ordering_text, reproduction_json, table3_csv, table3_text
    from t3kr_pin.experiments.reproduce import reproduce
    from t3kr_pin.output import check_directory, staged_directory

    out = Path(args.out or ("out-quick" if args.quick else "out"))
    check_directory(out, args.force)  # before the runs: a bad --out loses nothing
    from t3kr_pin.experiments import PAPER_SCENARIOS, load_scenario

    variants = ("exact",) if args.quick else ("exact", "codourey")
    scenarios = [with_gains(load_scenario(s), args.gains) for s in PAPER_SCENARIOS]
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

    if args.landing:
        return _landing_budget(args)
    if args.out:
        check_directory(args.out, args.force)
    rows = error_budget(workers=args.workers, progress=not args.no_progress)
    print(budget_text(rows))
    if args.out:
        with staged_directory(args.out, args.force) as stage:
            (stage / "error_budget.json").write_text(json.dumps(rows, indent=1))
    return 1 if any(r["failed"] for r in rows) else 0


def _landing_budget(args: argparse.Namespace) -> int:
    from t3kr_pin.cli.common import plan_path, study_dir, write_csv
    from t3kr_pin.errors import ArgumentError
    from t3kr_pin.experiments import load_scenario
    from t3kr_pin.experiments.run import warm_up
    from t3kr_pin.experiments.studies import dask_client
    from t3kr_pin.experiments.studies.landing_budget import landing_budget

    if not args.out:
        raise ArgumentError("budget --landing: --out DIR is needed (one Monte-Carlo study per effect is written there)")
    sc = with_gains(load_scenario(args.landing), args.gains)
    out = study_dir(args.out, False, args.force)
    args.on_interrupt = f"the studies finished so far are kept in {out}"
    warm_up(sc, (args.controller,))
    t0 = time.perf_counter()
    with dask_client(args.workers) as client:
        rows = landing_budget(sc, args.controller, args.runs, args.seed, out, plan_file=plan_path(args.plan), client=client,
                              progress=not args.no_progress)
    write_csv(out / "landing_budget.csv", rows)
    print(f"{sc.name}: landing budget of {args.controller}, {args.runs} cases per row (seed {args.seed}), "
          f"{time.perf_counter() - t0:.0f} s ({out})")
    print(f"{'':28s} {'failed':>6s} {'landing p50 / p95 [mm]':>23s} {'worst-object p95':>16s} {'share of p95':>12s}")
    for r in rows:
        if r["landing_mm_p95"] is None and r["note"]:
            print(f"{r['effect']:28s}        {r['note']}")
            continue
        land = "-" if r["landing_mm_p95"] is None else f"{r['landing_mm_p50']:.3f} / {r['landing_mm_p95']:.3f}"
        worst = "-" if r["max_landing_mm_p95"] is None else f"{r['max_landing_mm_p95']:.3f}"
        share = "" if r["share_p95"] is None or not r["effect"].startswith("without") else f"{100 * r['share_p95']:.0f} %"
        print(f"{r['effect']:28s} {r['failures']:6d} {land:>23s} {worst:>16s} {share:>12s}")
    return 0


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


def register(sub) -> dict:
    """Add the paper's commands to the subparsers ``sub``; returns ``{command: function}``."""
    sub.add_parser("model", help="print every parameter, with the reason for every assumed value")
    p = sub.add_parser("reproduce", help="reproduce Table 3 and Figures 2-6 of the paper")
    out_option(p, "output directory (default: out, or out-quick with --quick)", required=False)
    p.add_argument("--quick", action="store_true", help="the default (exact-plant) variant only")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures and the HTML animation")
    p.add_argument("--workers", type=count("worker process"), default=None, help="processes (default: all cores)")
    force_option(p)
    p.add_argument("--gains", default=None, help="a TOML file of [gains.NAME] tables over Table 2's (e.g. a tuning's gains.toml)")
    progress_option(p)
    p = sub.add_parser("budget", help="error budget: each modelled effect switched off in turn (tracking; --landing: landings)")
    out_option(p, "also write error_budget.json into this directory (with --landing: the studies, landing_budget.csv)",
               required=False)
    p.add_argument("--landing", metavar="SCENARIO", default=None,
                   help="the landing budget of SCENARIO's task instead: noise, model error, friction, the gripper's delay and "
                        "jitter, the drag and its uncertainty switched off in turn, each row a Monte-Carlo study")
    p.add_argument("--controller", default="erise+b", help="with --landing: the controller (default erise+b)")
    p.add_argument("--plan", default=None, help="with --landing: a plan file (or operating-point) every case tracks")
    p.add_argument("--runs", type=count("perturbed case"), default=200, help="with --landing: cases per row (default 200)")
    p.add_argument("--seed", type=int, default=0, help="with --landing: the studies' seed (default 0)")
    p.add_argument("--gains", default=None, help="with --landing: a gains TOML file (or operating-point, erise+-robust)")
    p.add_argument("--workers", type=count("worker process"), default=None, help="processes (default: all cores)")
    force_option(p)
    progress_option(p)
    sub.add_parser("precompile", help="compile every numba kernel once into the cache (the set-up does it; ~25 s)")
    p = sub.add_parser("tune-delta", help="re-run the delta tuning of ERISE+ (paper step v)")
    p.add_argument("--workers", type=count("worker process"), default=2, help="processes (default 2)")
    return {"model": _cmd_model, "reproduce": _cmd_reproduce, "budget": _cmd_budget, "precompile": _cmd_precompile,
            "tune-delta": _cmd_tune}
