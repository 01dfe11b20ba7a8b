"""``t3kr identify``'s procedure timed stage by stage: median over repeated runs [s].

Run: ``python benchmarks/identification.py [--repeat N] [--scenario S]``.

Each run is the whole :func:`t3kr_pin.experiments.identify.identify` on the scenario (default the
shipped ``identification``): excitation (SLSQP on cond(W)), measurement (the true robot's 8 s in
the compiled loop, filtering), estimation (IDIM-WLS, bounds, the chain's 63 base parameters and
its LMIs), validation (the cycle, the mass matrix over the box). The first run, which may load
numba's caches, is reported apart; the medians are of the others. The command adds its start-up
and the figures (~4 s).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _machine import machine

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.identify import identify


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", default="identification")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    sc = load_scenario(args.scenario)
    runs = []
    for _ in range(args.repeat + 1):
        t0 = time.perf_counter()
        res = identify(sc)
        runs.append({**res.seconds, "total": time.perf_counter() - t0})
    first, rest = runs[0], runs[1:]
    print(f"{'stage':12s} {'first [s]':>10s} {'median [s]':>11s}")
    for stage in first:
        print(f"{stage:12s} {first[stage]:10.2f} {np.median([r[stage] for r in rest]):11.2f}")
    print(f"cond(W) = {res.condition_number:.1f}, cycle torque error {res.validation['identified'][1]:.2f} %, "
          f"mass matrix max error {100 * res.mass_matrix_error['identified'][1]:.2f} %")


if __name__ == "__main__":
    main()
