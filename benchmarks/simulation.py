"""Closed-loop simulation speed, where the time of one step goes, and integration convergence.

Run: ``python benchmarks/simulation.py``. Prints, for scenario 1 (exact closed-form plant,
controllers on the Codourey model with +25 % I_arm, motor-side gains), the real-time factor
of the compiled loop per controller and of the Python loop for ERISE+, the cost of each
kernel of one control step timed inside compiled code, the RMSE change when the plant step
is refined, and the machine. Medians of repeated runs; compare ratios within one run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from _machine import machine, median_s
from numba import njit

from t3kr_pin import T3KR
from t3kr_pin.experiments import build_controller, load_scenario, plan_scenario
from t3kr_pin.params import T3KRParams
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.sim import kernels as sk
from t3kr_pin.t3kr import dynamics_kernels as dk
from t3kr_pin.t3kr import kinematics_kernels as kk


# ---- per-kernel costs, measured inside compiled code (no Python call overhead) -----------------
@njit
def _time_fk(n, q, X, geo):
    kw, Xo, g, s = kk.kin_work(), np.empty(4), X.copy(), 0.0
    for i in range(n):
        g[0] = X[0] + 1e-6 * (i % 3)  # a warm start ~1 µm off, as between RK4 stages
        s += kk.fk(q, g, geo, Xo, kw)
    return s


@njit
def _time_mass_bias(n, q, qd, X, geo, mm):
    ws, M, h, s = dk.model_work(), np.empty((4, 4)), np.empty(4), 0.0
    for i in range(n):
        dk.mass_bias(q, qd, X, geo, mm, 0.0, ws, M, h)
        s += h[0]
    return s


@njit
def _time_terms(n, q, qd, X, geo, mm):
    ws, M, C, G, s = dk.model_work(), np.empty((4, 4)), np.empty((4, 4)), np.empty(4), 0.0
    for i in range(n):
        dk.terms(q, qd, X, geo, mm, 0.0, ws, M, C, G)
        s += G[0]
    return s


@njit
def _time_rk4(n, pm, q, qd, X):
    ctx, mw, tau, w = sk.plant_context(pm, q, X, 0.0), dk.model_work(), np.ones(4), np.empty((6, 4))
    qo, qdo, s = np.empty(4), np.empty(4), 0.0
    for i in range(n):
        sk.rk4(ctx, mw, q, qd, tau, 4e-4, w, qo, qdo)
        s += qo[0]
    return s


def kernel_costs() -> list[tuple[str, float]]:
    """µs per call of the kernels one control step uses (median of 7 rounds of 20000 calls)."""
    robot = T3KR.load()
    cf = robot.dynamics("exact", backend="closed_form").compiled_form()
    pm = sk.PlantModel(cf.geometry, cf.mass, sk.Friction(0.5, 0.2, 1e-3))
    q = robot.inverse_kinematics([0.05, 0.02, -0.72, 0.1])
    X, qd = robot.forward_kinematics(q), np.array([1.0, -0.5, 0.3, 0.2])
    rows = [
        ("forward kinematics, warm start", lambda n: _time_fk(n, q, X, cf.geometry)),
        ("M and C q + G (plant, per RK4 stage)", lambda n: _time_mass_bias(n, q, qd, X, cf.geometry, cf.mass)),
        ("M, C, G (controller model)", lambda n: _time_terms(n, q, qd, X, cf.geometry, cf.mass)),
        ("one RK4 step of the plant (4 stages)", lambda n: _time_rk4(n, pm, q, qd, X)),
    ]
    out = []
    for name, fn in rows:
        fn(10)
        out.append((name, 1e6 * median_s(lambda: fn(20000), repeat=7) / 20000))
    return out


def main() -> None:
    sc = load_scenario("scenario1")
    plan, ref = plan_scenario(sc)
    print(f"machine: {machine()}")
    cycle, n = float(ref.t[-1]), len(ref)
    for name in ("erise+", "ffpd", "rise"):
        c = build_controller(sc, name)
        res = simulate(Plant.of(T3KRParams(), sc.plant), ref, c, seed=sc.seed)  # compile or load from the cache
        wall = median_s(lambda: simulate(Plant.of(T3KRParams(), sc.plant), ref, c, seed=sc.seed), repeat=7)
        print(f"{name:7s}: {cycle:.3f} s cycle ({n} control steps) in {wall * 1e3:.0f} ms median -> "
              f"{cycle / wall:.1f}x real time, {wall / n * 1e6:.1f} us per step ({res.loop} loop)")
    c = build_controller(sc, "erise+")
    short = ref.head(0.4)
    wall = median_s(lambda: simulate(Plant.of(T3KRParams(), sc.plant), short, c, seed=sc.seed, compiled=False), repeat=3)
    print(f"erise+ Python loop (same kernels, one call each): {len(short)} steps in {wall * 1e3:.0f} ms -> "
          f"{float(short.t[-1]) / wall:.1f}x real time, {wall / len(short) * 1e6:.1f} us per step")

    print("\nwhere the time of one control step goes (kernels timed inside compiled code, median):")
    costs = dict(kernel_costs())
    for name, us in costs.items():
        print(f"  {name:40s} {us:6.2f} us")
    fk_us, rk_us, terms_us = (costs[k] for k in ("forward kinematics, warm start", "one RK4 step of the plant (4 stages)",
                                                  "M, C, G (controller model)"))
    print(f"  per ERISE+ step: plant RK4 {rk_us:.2f} + pose at the sample {fk_us:.2f} + controller model "
          f"{fk_us + terms_us:.2f} = {rk_us + 2 * fk_us + terms_us:.2f} us; the rest is the loop (sensor, law, records)")

    base = simulate(Plant.of(T3KRParams(), sc.plant), ref, c, seed=sc.seed).metrics()
    for sub in (2, 4):
        m = simulate(Plant.of(T3KRParams(), dataclasses.replace(sc.plant, substeps=sub)), ref, c, seed=sc.seed).metrics()
        print(f"plant RK4 substeps {sub} vs default {sc.plant.substeps}: RMSE_x {m.rmse_x_mm:.6f} vs {base.rmse_x_mm:.6f} mm "
              f"({100 * (m.rmse_x_mm / base.rmse_x_mm - 1):+.4f} %), RMSE_q {100 * (m.rmse_q_deg / base.rmse_q_deg - 1):+.4f} %")


if __name__ == "__main__":
    main()
