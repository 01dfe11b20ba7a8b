"""Load robots of Gepetto's example-parallel-robots collection and check them against Pinocchio.

Run on a local copy of the collection (its files are not part of this repository):

    python tools/check_collection.py path/to/example_parallel_robots/robots/*/

For each directory holding ``robot.urdf`` and ``robot.yaml``: load it with
:func:`t3kr_pin.load_closed_chain` (fixed base), close the loops at the home (neutral) actuated
values (``--floating-base``: on a free-flyer root, the base at the origin), and compare the actuated accelerations of :class:`t3kr_pin.ExactDynamics` with
Pinocchio's ``constraintDynamics`` (proximal settings: planar loops have redundant rows) at five
seeded random rates and torques. A robot that cannot be loaded prints the loader's message; one
whose home the loader had to move (the loops do not close at its neutral motor values) says so.

``--simulate`` then runs each fixed-base robot with five controllers on its compiled dynamics
(:class:`t3kr_pin.chain.compiled.ChainDynamics`, its difference from ``ExactDynamics`` printed): a
ruckig motion of ±0.1 rad around home (2 rad/s, 20 rad/s², 400 rad/s³, 50 ms rests) under PD,
PD+, CT, RISE and ERISE+ with gains scaled to the robot (a bandwidth ω = 100 rad/s on the
largest diagonal inertia at home, RISE's unit ``Ks + I`` scaled by the same damping), without
friction, with 20 µrad of measurement noise; one line per controller: joint RMSE [deg], failure.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from t3kr_pin import ExactDynamics, PlantParams, T3KRError, load_closed_chain
from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.control import CONTROLLERS, make_controller
from t3kr_pin.sim import Plant, simulate
from t3kr_pin.trajectories import joint_motion


def check(directory: Path, seed: int = 0, floating_base: bool = False) -> str:
    """One line: what loaded and how close it is, or why it was refused (``floating_base``: on a free-flyer root)."""
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")  # idle freedoms are counted below, a moved home is said
        try:
            chain = load_closed_chain(directory / "robot.urdf", directory / "robot.yaml", floating_base=floating_base)
        except T3KRError as err:
            return f"{directory.name}: refused: {err}"
    moved = [str(w.message) for w in said if "taken as the home" in str(w.message)]
    dyn = ExactDynamics(chain)
    Q = dyn.chain.closure(chain.home)
    residual = float(np.abs(dyn.chain.residual(Q)).max()) if chain.loops else 0.0
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(5):
        qd, tau = rng.normal(0, 1, len(chain.idx_v)), rng.normal(0, 0.01, len(chain.idx_v))
        qdd = dyn.forward_dynamics(chain.home, qd, tau)
        ref = dyn.constraint_forward_dynamics(chain.home, qd, tau, proximal=True)
        worst = max(worst, float(np.abs(qdd - ref).max() / max(np.abs(qdd).max(), 1e-300)))
    notes = f"; {len(chain.idle)} idle freedom(s)" if chain.idle else ""
    if moved:
        notes += f"; home moved: motors at {np.array2string(chain.home, precision=4)}"
    return (f"{directory.name}: nq {chain.model.nq}, nv {chain.model.nv}, {len(chain.loops)} loops, {len(chain.actuated)} motors{notes}: "
            f"closure residual {residual:.1e}, relative difference from constraintDynamics {worst:.1e}")


def simulate_five(directory: Path, bandwidth: float = 100.0) -> list[str]:
    """Lines: the compiled dynamics' difference from ExactDynamics, then one per controller (see the module docstring)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # what the loader says was printed by check()
        chain = load_closed_chain(directory / "robot.urdf", directory / "robot.yaml")
    try:
        dyn = ChainDynamics.from_chain(chain)
    except T3KRError as err:
        return [f"  {directory.name}: not simulated: {err}"]
    ex = ExactDynamics(chain)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(5):
        q, qd = dyn.home + 0.05 * rng.standard_normal(dyn.n), rng.standard_normal(dyn.n)
        (M, h), (Me, he) = dyn.mass_and_bias(q, qd), ex.mass_and_bias(q, qd)
        worst = max(worst, float(np.abs(M - Me).max() / np.abs(Me).max()), float(np.abs(h - he).max() / np.abs(he).max()))
    m = float(np.diag(dyn.mass_matrix(dyn.home)).max())
    kp, kd = m * bandwidth**2, 2.0 * m * bandwidth
    h = dyn.home
    ref = joint_motion(np.array([h, h + 0.1, h - 0.1, h]), 2.0, 20.0, 400.0, 4e-4, dwell=0.05)
    # each law's own rule for a robot that is not the paper's (the controllers' scaled_gains)
    gains = {name: CONTROLLERS[name].scaled_gains(m, bandwidth) for name in ("pd", "pd+", "ct", "rise", "erise+")}
    plant = PlantParams(noise_std=2e-5, coulomb_friction=0.0, viscous_friction=0.0)
    lines = [f"  {directory.name}: compiled dynamics within {worst:.1e} of ExactDynamics; PD {kp:.3g} N m/rad, {kd:.3g} N m s/rad"]
    for name, g in gains.items():
        ctrl = make_controller(name, dyn, **g)
        try:
            r = simulate(Plant.of(dyn, plant), ref, ctrl)
            lines.append(f"    {name:7s} RMSE_q {r.metrics().rmse_q_deg:.5f} deg{', failed: ' + r.failure if r.failed else ''}")
        except T3KRError as err:
            lines.append(f"    {name:7s} diverged: {err}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path, help="robot directories (robot.urdf + robot.yaml)")
    parser.add_argument("--floating-base", action="store_true", help="root each tree on a free-flyer (legged robots)")
    parser.add_argument("--simulate", action="store_true", help="also simulate each fixed-base robot with five controllers")
    args = parser.parse_args()
    for d in args.directories:
        if (d / "robot.urdf").exists() and (d / "robot.yaml").exists():
            line = check(d, floating_base=args.floating_base)
            print(line, flush=True)
            if args.simulate and not args.floating_base and ": refused:" not in line:
                for out in simulate_five(d):
                    print(out, flush=True)


if __name__ == "__main__":
    main()
