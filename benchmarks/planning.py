"""Planning time of the 3-object pick-and-throw cycle (S-curves + release optimisation), and its figures.

Run: ``python benchmarks/planning.py``.
"""

from __future__ import annotations

import numpy as np
from _machine import machine, median_s

from t3kr_pin import T3KR
from t3kr_pin.trajectories import CycleSpec, Limits, fly, joint_reference, plan_cycle, time_optimal_cycle


def main() -> None:
    robot = T3KR.load()
    print(f"machine: {machine()}")
    for g in (4.2, 9.0):
        spec = CycleSpec(limits=Limits.at(g))
        wall = median_s(lambda: plan_cycle(robot.kinematics, spec, time_step=4e-4), repeat=5)
        plan = plan_cycle(robot.kinematics, spec, time_step=4e-4)
        ref = joint_reference(robot.kinematics, plan.sample(4e-4), plan.events)
        dyn = robot.dynamics("exact", backend="closed_form")
        tau = np.array([dyn.with_payload(m).inverse_dynamics(a, b, c) for a, b, c, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
        peak_acc = np.linalg.norm(ref.Xdd[:, :3], axis=1).max() / 9.81
        print(f"{g} G: planned in {wall * 1e3:.0f} ms (median of 5); cycle {plan.duration:.3f} s; peak |Xdd| {peak_acc:.2f} G; "
              f"peak motor torque on the reference (exact model) {np.abs(tau).max() / robot.params.gear_ratio:.2f} N m")
        dyn_cf = robot.dynamics("exact", backend="closed_form")
        time_optimal_cycle(robot.kinematics, plan, dyn_cf)  # warm up (compilation)
        wall_topp = median_s(lambda: time_optimal_cycle(robot.kinematics, plan, dyn_cf), repeat=3)
        fast = time_optimal_cycle(robot.kinematics, plan, dyn_cf)
        print(f"   torque-limited time-optimal (toppra, exact model): cycle {fast.duration:.3f} s vs S-curve {plan.duration:.3f} s "
              f"({100 * (1 - fast.duration / plan.duration):.0f} % faster), peak motor torque {fast.peak_torque / robot.params.gear_ratio:.2f} N m, "
              f"planned in {wall_topp:.2f} s (median of 3)")
        for k, rel in enumerate(plan.releases):
            f = fly(rel.point, rel.velocity, spec.target)
            print(f"   object {k + 1}: release at {np.round(rel.point, 4)} m with {np.round(rel.velocity, 3)} m/s "
                  f"(|v| {np.linalg.norm(rel.velocity):.3f}), flight {rel.flight_time:.3f} s, lands {f.miss * 1e3:.2e} mm from Pf")


if __name__ == "__main__":
    main()
