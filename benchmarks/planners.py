"""The three planners side by side: S-curve, toppra and CasADi, under each limit set, on both scenarios.

For every plan: cycle time, peak TCP speed and acceleration norm, peak motor torque (exact model),
the landing miss of the sampled reference, and the tracking of ERISE+ and FFPD (Table 2 gains,
the scenario's plant: friction, noise, inertia error) with their landing misses; a failed run is
reported with its reason. Then CasADi's planning time split into building the problem and IPOPT.

Run: ``python benchmarks/planners.py`` (about 5 minutes on 2 cores). Prints a Markdown table.
"""

from __future__ import annotations

import time

import numpy as np
from _machine import machine

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_record, plan_with
from t3kr_pin.experiments.run import run
from t3kr_pin.params import FeedbackBudget
from t3kr_pin.trajectories import sampled_release_misses

PLANS = [("scurve", "same-jerk"), ("toppra", "same"), ("casadi", "same"), ("casadi", "same-jerk"), ("toppra", "torque"), ("casadi", "torque")]
CONTROLLERS = ("erise+", "ffpd")


def _tracking(sc, planned, controller) -> str:
    rec = run(sc, controller, planned=planned, keep_result=False)
    if rec.failed:
        reason = rec.failure.split(":")[-1].strip() if "diverged" in rec.failure else rec.failure.split(" from ")[0]
        return f"failed ({reason})"
    return f"{rec.metrics.rmse_x_mm:.3f} / {1e3 * max(t.simulated_miss for t in rec.throws):.1f}"


def main() -> None:
    from t3kr_pin import T3KR

    print(f"machine: {machine()}")
    kin = T3KR.load().kinematics
    print("\n| scenario | planner | limits | cycle [s] | peak TCP speed [m/s] | peak ‖Ẍ‖ [m/s²] | peak motor torque [N m] "
          "| reference landing miss [mm] | ERISE+ RMSE_x [mm] / miss [mm] | FFPD RMSE_x [mm] / miss [mm] |")
    print("|---|---|---|---:|---:|---:|---:|---:|---|---|")
    timings = []
    for name in ("scenario1", "scenario2"):
        sc = load_scenario(name)
        cycles = {}
        for method, limits in PLANS:
            t0 = time.perf_counter()
            planned = plan_with(sc, method, limits, budget=FeedbackBudget(0.0))  # no reserve: the figures of the planner comparison
            wall = time.perf_counter() - t0
            plan, ref = planned
            cycles[method, limits] = plan.duration
            if method == "casadi":
                timings.append((name, limits, wall, plan.solver, plan.fell_back))
            record = plan_record(sc, method, limits, plan, ref)
            misses = sampled_release_misses(kin, ref, sc.target)
            cells = [_tracking(sc, planned, c) for c in CONTROLLERS]
            print(f"| {name} | {method} | {limits} | {plan.duration:.4f} | {np.linalg.norm(ref.Xd[:, :3], axis=1).max():.2f} "
                  f"| {np.linalg.norm(ref.Xdd[:, :3], axis=1).max():.1f} | {np.abs(record['tau_motor_nm']).max():.2f} "
                  f"| {1e3 * max(misses):.1g} | {cells[0]} | {cells[1]} |", flush=True)
        s = cycles["scurve", "same-jerk"]
        print(f"\n{name} margins: same limits: casadi {cycles['casadi', 'same']:.4f} <= toppra {cycles['toppra', 'same']:.4f} "
              f"<= S-curve {s:.4f} ({100 * (1 - cycles['casadi', 'same'] / cycles['toppra', 'same']):.1f} %, "
              f"{100 * (1 - cycles['toppra', 'same'] / s):.1f} %); with the jerk cap: casadi {cycles['casadi', 'same-jerk']:.4f} "
              f"({100 * (1 - cycles['casadi', 'same-jerk'] / s):.1f} % below the S-curve); torque only: casadi "
              f"{cycles['casadi', 'torque']:.4f} vs toppra {cycles['toppra', 'torque']:.4f} "
              f"({100 * (1 - cycles['casadi', 'torque'] / cycles['toppra', 'torque']):.1f} % shorter)\n")
    print("CasADi planning time (24 intervals per phase; wall includes toppra's warm start and sampling):")
    for name, limits, wall, solver, fell_back in timings:
        print(f"  {name} {limits}: wall {wall:.1f} s = build {solver['build_s']:.2f} s + IPOPT {solver['solve_s']:.1f} s "
              f"(of which evaluating the functions and derivatives {solver['eval_s']:.1f} s; {solver['iterations']} iterations, "
              f"{solver['status']}) + toppra's warm start and sampling{'; fell back: ' + fell_back if fell_back else ''}")


if __name__ == "__main__":
    main()
