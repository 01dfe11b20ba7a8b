"""Monte-Carlo throughput on Dask with 1 and 2 workers, per-worker start-up, and the planning cost per case.

Run: ``python benchmarks/studies.py``. The kernels are compiled (or loaded from numba's cache)
in this process first, as ``t3kr montecarlo`` does; each worker then loads them from the disk
cache on its first case, which the first-case time shows. Medians; compare within one run.
"""

from __future__ import annotations

import shutil
import tempfile
import time

import numpy as np
from _machine import machine

from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.experiments.run import warm_up
from t3kr_pin.studies import MonteCarloStudy, Perturbations, dask_client, draw_case, montecarlo, run_case

CASES = 300
CONTROLLER = "erise+"


def _timed_case(args):
    case, planned = args
    t0 = time.perf_counter()
    run_case(case, (CONTROLLER,), planned)
    return time.perf_counter() - t0


def main() -> None:
    print(f"machine: {machine()}")
    sc = load_scenario("scenario1")
    warm_up(sc, [CONTROLLER])
    planned = plan_scenario(sc)
    rates = {}
    for workers in (1, 2):
        with dask_client(workers) as client:
            # start-up: the first cases each worker runs (kernels loaded from the disk cache) vs later ones
            p = Perturbations.parse({})
            cases = [draw_case(sc, p, 99, k) for k in range(4 * workers)]
            shared = client.scatter([planned], broadcast=True)[0]
            first = client.gather(client.map(_timed_case, [(c, shared) for c in cases], pure=False))
            out = tempfile.mkdtemp()
            try:
                t0 = time.perf_counter()
                montecarlo(MonteCarloStudy(sc, CASES, (CONTROLLER,), seed=1), f"{out}/mc", client=client)
                wall = time.perf_counter() - t0
            finally:
                shutil.rmtree(out)
        rates[workers] = CASES / wall
        print(f"{workers} worker(s): {CASES} runs of {CONTROLLER} in {wall:.1f} s = {rates[workers]:.1f} runs/s "
              f"(1000 runs: {1000 / rates[workers]:.0f} s); first cases on fresh workers {np.round(first[:workers], 2)} s, "
              f"then {np.median(first[workers:]):.3f} s")
    print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}x")
    # re-planning per case (picks and target jittered): the planner's cost
    jit = sc.replace(montecarlo={"picks": {"jitter": 0.05}, "target": {"jitter": 0.1}})
    p = Perturbations.parse(jit.montecarlo)
    times = []
    for k in range(10):
        case = draw_case(jit, p, 5, k)
        best = np.inf
        for _ in range(3):  # the best of 3 per case: this VM's noise is one-sided
            t0 = time.perf_counter()
            plan_scenario(case.scenario, case.params)
            best = min(best, time.perf_counter() - t0)
        times.append(best)
    print(f"planning a jittered 3-object cycle: median {1e3 * np.median(times):.0f} ms (10 cases, best of 3 each; "
          f"range {1e3 * min(times):.0f}-{1e3 * max(times):.0f} ms)")


if __name__ == "__main__":
    main()
