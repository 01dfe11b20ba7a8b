"""Any loaded chain simulated by the project (compiled chain kernels) beside MuJoCo, in one run.

Run: ``python benchmarks/chain_simulation.py`` (needs the ``mujoco`` extra).

For the spatial Delta and the five-bar of ``examples/robots/``: the joint PD ``τ = 200 e + 5 ė``
[N·m/rad, N·m·s/rad] tracks a ruckig motion through three configurations (3 rad/s, 30 rad/s²,
600 rad/s³), held over each 0.4 ms period, without noise or friction, in the project's compiled
loop (RK4, one step per period) and in MuJoCo on the exported MJCF (ball joints for the rods,
soft loop constraints) with its step equal to the period. Printed per simulator: µs per
0.4 ms period and the real-time factor (medians of interleaved rounds), and the largest
actuated-angle error over the motion against a converged reference (the project's plant at 64
RK4 substeps).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from pathlib import Path

import numpy as np
from _machine import machine
from mujoco_comparison import CALLS_PER_STEP, MujocoRun

from t3kr_pin import PlantParams, load_closed_chain
from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.control import PD
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import joint_motion

KP, KD = 200.0, 5.0
ROUNDS = 7
ROBOTS = Path(__file__).resolve().parents[1] / "examples" / "robots"


def _robot(name: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Delta's idle rod spins are announced by the loader
        chain = load_closed_chain(ROBOTS / name / "robot.urdf", ROBOTS / name / "robot.yaml")
    return chain, ChainDynamics.from_chain(chain, torque_limit=20.0)


def bench(name: str) -> None:
    chain, dyn = _robot(name)
    nominal = PlantParams().nominal()
    T = nominal.control_period
    h = dyn.home
    ref = joint_motion(np.array([h, h + 0.15, h - 0.1, h]), 3.0, 30.0, 600.0, T, dwell=0.05, points=dyn.points)
    n = len(ref)
    pd = PD(kp=KP, kd=KD, dof=dyn.n)
    print(f"\n{name}: {chain}\n  {ref.t[-1]:.3f} s, {n} periods of {T * 1e3:g} ms; joint PD {KP:g} / {KD:g}")
    conv = simulate(Plant.of(dyn, dataclasses.replace(nominal, substeps=64)), ref, pd)
    conv32 = simulate(Plant.of(dyn, dataclasses.replace(nominal, substeps=32)), ref, pd)
    print(f"  converged reference: 64 RK4 substeps (32 differ from it by {np.abs(conv32.q - conv.q).max():.1e} rad)")
    short = ref.head(0.05)
    simulate(Plant.of(dyn, nominal), ref, pd)  # compile, or load from the cache
    runs = {f"MuJoCo {k}, {T * 1e3:g} ms step": MujocoRun(chain, ref, k, T, dyn.torque_limit, 1, KP, KD) for k in CALLS_PER_STEP}
    for r in runs.values():
        r.run()
    walls = {k: [] for k in ["project (RK4, exact closed chain)", *runs]}
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        res = simulate(Plant.of(dyn, nominal), ref, pd)
        t1 = time.perf_counter()
        simulate(Plant.of(dyn, nominal), short, pd)
        t2 = time.perf_counter()
        walls["project (RK4, exact closed chain)"].append(((t1 - t0) - (t2 - t1)) / (n - len(short)))
        for k, r in runs.items():
            walls[k].append(r.run() / n)
    errors = {"project (RK4, exact closed chain)": np.abs(res.q - conv.q).max()}
    for k, r in runs.items():
        errors[k] = np.abs(r.rec_q[:, r.act_qpos] - conv.q).max()
    print(f"  {'simulator':38s} {'us/period':>9s} {'x real time':>12s} {'error [rad]':>12s}")
    for k, w in walls.items():
        per = float(np.median(w))
        print(f"  {k:38s} {per * 1e6:9.2f} {T / per:12.1f} {errors[k]:12.2e}")


def main() -> None:
    import mujoco

    print(f"machine: {machine()}; MuJoCo {mujoco.__version__}")
    print(f"(medians of {ROUNDS} interleaved rounds; error = largest actuated-angle difference from the converged reference)")
    for name in ("delta", "five_bar"):
        bench(name)


if __name__ == "__main__":
    main()
