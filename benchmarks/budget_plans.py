"""A CasADi plan with a torque reserve for a new pick/target set: the time to plan it, median over sets [s].

Run: ``python benchmarks/budget_plans.py [--sets N] [--intervals 12,16,24] [--reserve 0.2]``.

Each set moves scenario 2's picks by up to 5 cm and its target by up to 10 cm (seeded), then
plans the cycle with CasADi under the S-curve's caps and jerk (``same-jerk``) and the reserve,
``plan_with`` whole: the S-curve (the warm start), IPOPT, the torque check on a 20 µs grid and the
restarts it asks for. The issue's goal is 15 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _machine import machine

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.planning import plan_with
from t3kr_pin.params import FeedbackBudget


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=3)
    ap.add_argument("--intervals", default="12,16,24")
    ap.add_argument("--reserve", type=float, default=0.2)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    base = load_scenario("scenario2")
    rng = np.random.default_rng(0)
    sets = []
    for _ in range(args.sets):
        picks = tuple(tuple(float(v) for v in np.array(p) + np.append(rng.uniform(-0.05, 0.05, 2), 0.0)) for p in base.picks)
        target = tuple(float(v) for v in np.array(base.target) + np.append(rng.uniform(-0.1, 0.1, 2), 0.0))
        sets.append(base.replace(picks=picks, target=target))
    print(f"{'intervals':>9s} {'median [s]':>10s} {'max [s]':>8s} {'cycle [s] (each set)':>28s}")
    for n in (int(x) for x in args.intervals.split(",")):
        times, cycles = [], []
        for sc in sets:
            t0 = time.perf_counter()
            plan, _ = plan_with(sc, "casadi", "same-jerk", budget=FeedbackBudget(args.reserve, intervals=n))
            times.append(time.perf_counter() - t0)
            cycles.append(plan.duration)
        print(f"{n:9d} {np.median(times):10.1f} {max(times):8.1f} {' '.join(f'{c:.4f}' for c in cycles):>28s}")


if __name__ == "__main__":
    main()
