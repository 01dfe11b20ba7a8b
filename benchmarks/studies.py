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
from t3kr_pin.experiments.studies import MonteCarloStudy, Perturbations, dask_client, draw_case, montecarlo, run_case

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
    _release_search_ratio(jit, p)


def _release_search_ratio(jit, p) -> None:
    """The compiled release search against the same search on ruckig, on the same releases (best of 3 each)."""
    from t3kr_pin import T3KR, T3KRParams
    from t3kr_pin.trajectories import release as rel
    from t3kr_pin.trajectories.cycle import release_boxes
    from t3kr_pin.trajectories.release_search import problem_vector, search

    compiled, ruckig = [], []
    for k in range(4):
        case = draw_case(jit, p, 5, k)
        spec = plan_scenario(case.scenario, case.params)[0].spec
        rbox, pbox = release_boxes(T3KR.from_params(case.params or T3KRParams()).kinematics, spec)
        pts = [np.asarray(x, float) for x in spec.picks] + [np.asarray(spec.home, float)]
        for j in range(len(spec.picks)):
            P, N, F = pts[j], pts[j + 1], np.asarray(spec.target, float)
            x0s = rel.start_points(P, N, F, spec.limits, rbox)
            pr = problem_vector(P, N, F, spec.limits, *rbox, *pbox, 9.81, 1e-3)
            edges = (rel.SIMPLEX_EDGE, rel.RESTART_EDGES)
            for out, fn in ((compiled, lambda: search(pr, x0s, *edges)),
                            (ruckig, lambda: rel.ruckig_search(P, N, F, spec.limits, *rbox, *pbox, 9.81, 1e-3, x0s, *edges))):
                best = np.inf
                for _ in range(3):
                    t0 = time.perf_counter()
                    fn()
                    best = min(best, time.perf_counter() - t0)
                out.append(best)
    print(f"release search per release ({len(compiled)} releases, best of 3): compiled {1e3 * np.median(compiled):.1f} ms, "
          f"on ruckig {1e3 * np.median(ruckig):.1f} ms, ratio {np.median(ruckig) / np.median(compiled):.1f}x")


if __name__ == "__main__":
    main()
