"""The exported C controllers timed in a C loop: ``t3kr_ctrl_step`` over 10^6 calls, p50 / p99 / max [µs].

Run: ``python benchmarks/c_export.py [--calls N] [--scenario S] [--cpu native|x86-64|...]``.

For each of PD, FFPD, PD+, CT, RISE and ERISE+ (the scenario's gains and Codourey model, as
``t3kr export-controller`` writes them): export, build with the system C compiler (the
Makefile's ``-std=c99 -O2``), then run the export's own ``bench`` program, which locks its
memory, asks for ``SCHED_FIFO`` (and says whether it got it), makes 10^4 untimed calls, then
times each ``t3kr_ctrl_step`` call (clock_gettime around the call alone: its ~20-30 ns are
included) on a 1 Hz, 0.05 rad motion about the home angles with a reset every second. Printed
beside the 400 µs control period: export time (numba + LLVM + make) [s], p50, p99, p99.99, max
[µs], the calls over 50 µs, p99 as a share of the period, and the same program's empty intervals
(two clock reads, as many): their max and count over 50 µs are the machine's interruptions (on a
shared VM, the hypervisor's), which the step's max contains too.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine

from t3kr_pin.experiments import load_scenario
from t3kr_pin.experiments.run import build_controller
from t3kr_pin.export import build, export_controller
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.robot import T3KR

LAWS = ("pd", "ffpd", "pd+", "ct", "rise", "erise+")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=1_000_000)
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("--cpu", default="native")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    params = T3KRParams()
    home = np.array([*sc.home, 0.0])
    q_home = T3KR.from_params(params).kinematics.inverse_kinematics(home)
    period_us = 1e6 * sc.plant.control_period
    print(f"machine: {machine()}; cc: {subprocess.run(['cc', '--version'], capture_output=True, text=True).stdout.splitlines()[0]}")
    print(f"{args.scenario}, controller model {sc.controller_model}, object for cpu={args.cpu}; {args.calls} calls each; "
          f"control period {period_us:.0f} us")
    print(f"  {'controller':<10} {'export [s]':>10} {'p50 [us]':>9} {'p99 [us]':>9} {'p99.99':>10} {'max [us]':>10} {'>50us':>6} "
          f"{'p99/period':>10} {'empty max':>10} {'>50us':>6}  scheduling")
    with tempfile.TemporaryDirectory() as tmp:
        for name in LAWS:
            start = time.perf_counter()
            ctrl = build_controller(sc, name, params)
            ex = export_controller(
                ctrl, Path(tmp) / name, control_period=sc.plant.control_period, gear_ratio=params.gear_ratio,
                joint_torque_limit=params.joint_torque_limit, velocity_filter_cutoff=sc.plant.velocity_filter_cutoff,
                pose_guess=home, start_angles=q_home, cpu=args.cpu,
            )
            build(ex.directory, targets=("bench",))
            seconds = time.perf_counter() - start
            out = subprocess.run([str(ex.directory / "bench"), str(args.calls)], capture_output=True, text=True, check=True).stdout
            # "<name>: <m> steps: p50 X us, p99 Y us, p99.99 W us, max Z us, K over 50 us (<scheduling>; ...)" then
            # "empty interval: p50 ..., p99.99 ..., max Z us, K over 50 us"
            step, empty = out.splitlines()[:2]
            p50, p99, p9999, mx = (float(step.split(f"{key} ")[1].split(" us")[0]) for key in ("p50", "p99", "p99.99", "max"))
            over = int(step.split(" over 50 us")[0].split()[-1])
            e_max = float(empty.split("max ")[1].split(" us")[0])
            e_over = int(empty.split(" over 50 us")[0].split()[-1])
            sched = step.split("(")[1].split(";")[0]
            print(f"  {name:<10} {seconds:>10.1f} {p50:>9.3f} {p99:>9.3f} {p9999:>10.2f} {mx:>10.1f} {over:>6} "
                  f"{p99 / period_us:>10.2%} {e_max:>10.1f} {e_over:>6}  {sched}")

if __name__ == "__main__":
    main()
