"""How much motor torque the feedback takes beyond the plan's: the measurement behind the default torque reserve.

Run: ``python tools/torque_reserve.py [--scenario scenario2] [--cases 100] [--seed 0]``.

Each perturbed case of the scenario's default Monte-Carlo perturbations (seed ``--seed``) runs the
planned S-curve with each controller; the script prints, per controller, the distribution over the
cases of ``max_t max_j |τ_applied − τ_plan| / (N τ_max)``: the share of the motor's torque that the
closed loop used on top of the plan's own (the exact model's torque along the plan, with the planned
payload). A plan that keeps this share free never asks the closed loop for torque it cannot have.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.experiments.perturbations import draw_case
from t3kr_pin.experiments.run import run
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.robot import T3KR


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenario2")
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--controllers", default="ffpd,erise+,erise+b,rise")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    params = T3KRParams()
    robot = T3KR.from_params(params)
    dyn = robot.dynamics("exact", backend="closed_form")
    planned = plan_scenario(sc, params)
    _, ref = planned
    tau_plan = np.empty_like(ref.q)
    for m in np.unique(ref.payload):
        sel = ref.payload == m
        tau_plan[sel] = dyn.with_payload(float(m)).inverse_dynamics(ref.q[sel], ref.qd[sel], ref.qdd[sel], ref.X[sel])
    limit = params.joint_torque_limit
    print(f"{sc.name}: plan peak {np.abs(tau_plan).max() / limit:.3f} of the limit; {args.cases} cases, seed {args.seed}")
    box = robot.kinematics.workspace_box()
    p = sc.perturbations()
    cases = [draw_case(sc, p, args.seed, k, box) for k in range(args.cases)]
    for c in args.controllers.split(","):
        shares, failed = [], 0
        for case in cases:
            rec = run(case.scenario, c, case.params, planned=(planned[0], planned[1]), keep_result=True)
            if rec.failed or rec.result is None:
                failed += 1
                continue
            n = min(len(rec.result.tau), len(tau_plan))
            # the applied joint torque against the plan's, per sample (both joint side)
            shares.append(float(np.abs(rec.result.tau[:n] - tau_plan[:n]).max() / limit))
        s = np.array(shares)
        print(f"  {c:8s} share of the limit used beyond the plan: median {np.median(s):.3f}, p95 {np.percentile(s, 95):.3f}, "
              f"max {s.max():.3f} ({failed} failed runs left out)")
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")


if __name__ == "__main__":
    main()
