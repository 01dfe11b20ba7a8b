"""Planning time of the 3-object pick-and-throw cycle (S-curves + release optimisation, toppra), its figures,
the landing of each planner's sampled reference and of a closely tracked run.

Run: ``python benchmarks/planning.py``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from _machine import machine, median_s

from t3kr_pin import T3KR, PlantParams, SimulationError
from t3kr_pin.control import make_controller
from t3kr_pin.params import T3KRParams
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import CycleSpec, Limits, fly, plan_cycle, sampled_release_misses, time_optimal_cycle


def main() -> None:
    robot = T3KR.load()
    print(f"machine: {machine()}")
    for g in (4.2, 9.0):
        spec = CycleSpec(limits=Limits.at(g))
        wall = median_s(lambda: plan_cycle(robot.kinematics, spec, time_step=4e-4), repeat=5)
        plan = plan_cycle(robot.kinematics, spec, time_step=4e-4)
        ref = plan.sample(4e-4)
        dyn = robot.dynamics("exact", backend="closed_form")
        tau = np.array([dyn.with_payload(m).inverse_dynamics(a, b, c) for a, b, c, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
        peak_acc = np.linalg.norm(ref.Xdd[:, :3], axis=1).max() / 9.81
        print(f"{g} G: planned in {wall * 1e3:.0f} ms (median of 5); cycle {plan.duration:.3f} s; peak |Xdd| {peak_acc:.2f} G; "
              f"peak motor torque on the reference (exact model) {np.abs(tau).max() / robot.params.gear_ratio:.2f} N m")
        dyn_cf = robot.dynamics("exact", backend="closed_form")
        time_optimal_cycle(robot.kinematics, plan, dyn_cf, time_step=None)  # warm up (compilation)
        wall_topp = median_s(lambda: time_optimal_cycle(robot.kinematics, plan, dyn_cf, time_step=4e-4), repeat=3)
        fastest = time_optimal_cycle(robot.kinematics, plan, dyn_cf, time_step=None)
        fast = time_optimal_cycle(robot.kinematics, plan, dyn_cf, time_step=4e-4)
        print(f"   torque-limited time-optimal (toppra, exact model): cycle {fast.duration:.4f} s vs S-curve {plan.duration:.4f} s "
              f"({100 * (1 - fast.duration / plan.duration):.0f} % faster), peak motor torque {fast.peak_torque / robot.params.gear_ratio:.2f} N m, "
              f"planned in {wall_topp:.2f} s (median of 3)")
        for name, p in (("toppra's own timings", fastest), ("picks and releases on the 0.4 ms grid", fast)):
            misses = sampled_release_misses(robot.kinematics, p.sample(4e-4), spec.target)
            print(f"   {name}: cycle {p.duration:.4f} s; sampled reference's releases land "
                  f"{', '.join(f'{m * 1e3:.2g}' for m in misses)} mm from Pf")
        # tracking: computed torque (exact model, told the payload) on the unperturbed exact plant
        reserve = dataclasses.replace(robot.params, motor_torque_limit=0.8 * robot.params.motor_torque_limit)
        cycles = {
            "S-curve": ref,
            "toppra": fast.sample(),
            "toppra, 20 % torque reserve": time_optimal_cycle(robot.kinematics, plan, dyn_cf, params=reserve, time_step=4e-4).sample(),
        }
        for wn in (400.0, 800.0):
            for name, r in cycles.items():
                ct = make_controller("ct", dyn_cf, kp=wn**2, kd=2 * wn)
                try:
                    res = simulate(Plant.of(T3KRParams(), PlantParams().nominal()), r, ct, inform_payload=True)
                except SimulationError as err:
                    print(f"   CT {wn:.0f} rad/s on {name}: failed ({err})")
                    continue
                misses = [fly(x.X[:3], x.Xd[:3], spec.target).miss * 1e3 for x in res.releases]
                print(f"   CT {wn:.0f} rad/s on {name}: objects land {', '.join(f'{m:.3f}' for m in misses)} mm from Pf, "
                      f"{res.metrics().saturations} saturated samples")
        for k, rel in enumerate(plan.releases):
            f = fly(rel.point, rel.velocity, spec.target)
            print(f"   object {k + 1}: release at {np.round(rel.point, 4)} m with {np.round(rel.velocity, 3)} m/s "
                  f"(|v| {np.linalg.norm(rel.velocity):.3f}), flight {rel.flight_time:.3f} s, lands {f.miss * 1e3:.2e} mm from Pf")


if __name__ == "__main__":
    main()
