"""Closed-loop simulation speed and integration convergence.

Run: ``python benchmarks/simulation.py``. Prints the real-time factor of the exact plant with
ERISE+ (Codourey model, +25 % I_arm, motor-side gains) on scenario 1, the RMSE change when
the plant step is halved, a profile of where the time goes, and the machine.
"""

from __future__ import annotations

import cProfile
import pstats

from _machine import machine, median_s

from t3kr_pin.experiments import build_controller, load_scenario, plan_scenario
from t3kr_pin.sim import simulate


def main() -> None:
    sc = load_scenario("scenario1")
    plan, ref = plan_scenario(sc)
    ctrl = build_controller(sc, "erise+")
    run = lambda pp=sc.plant: simulate(ref, ctrl, plant=pp, model=sc.plant_model, seed=sc.seed)  # noqa: E731
    run()  # compile and warm up
    print(f"machine: {machine()}")
    cycle = float(ref.t[-1])
    for name in ("erise+", "ffpd", "rise"):
        c = build_controller(sc, name)
        wall = median_s(lambda: simulate(ref, c, plant=sc.plant, seed=sc.seed), repeat=5)
        print(f"{name:7s}: {cycle:.3f} s cycle ({len(ref)} control steps) in {wall * 1e3:.0f} ms median -> "
              f"{cycle / wall:.1f}x real time, {wall / len(ref) * 1e6:.1f} us per step")
    base = run().metrics()
    for sub in (1, 4, 8):
        m = run(sc.plant.__class__(**{**sc.plant.__dict__, "substeps": sub})).metrics()
        print(f"plant RK4 substeps {sub} vs default {sc.plant.substeps}: RMSE_x {m.rmse_x_mm:.6f} vs {base.rmse_x_mm:.6f} mm "
              f"({100 * (m.rmse_x_mm / base.rmse_x_mm - 1):+.4f} %), RMSE_q {100 * (m.rmse_q_deg / base.rmse_q_deg - 1):+.4f} %")
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    print("\nwhere the time goes (ERISE+, one run, top 12 by own time):")
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
