"""Load robots of Gepetto's example-parallel-robots collection and check them against Pinocchio.

Run on a local copy of the collection (its files are not part of this repository):

    python tools/check_collection.py path/to/example_parallel_robots/robots/*/

For each directory holding ``robot.urdf`` and ``robot.yaml``: load it with
:func:`t3kr_pin.load_closed_chain` (fixed base), close the loops at the home (neutral) actuated
values (``--floating-base``: on a free-flyer root, the base at the origin), and compare the actuated accelerations of :class:`t3kr_pin.ExactDynamics` with
Pinocchio's ``constraintDynamics`` (proximal settings: planar loops have redundant rows) at five
seeded random rates and torques. A robot that cannot be loaded prints the loader's message; one
whose home the loader had to move (the loops do not close at its neutral motor values) says so.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from t3kr_pin import ExactDynamics, T3KRError, load_closed_chain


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path, help="robot directories (robot.urdf + robot.yaml)")
    parser.add_argument("--floating-base", action="store_true", help="root each tree on a free-flyer (legged robots)")
    args = parser.parse_args()
    for d in args.directories:
        if (d / "robot.urdf").exists() and (d / "robot.yaml").exists():
            print(check(d, floating_base=args.floating_base), flush=True)


if __name__ == "__main__":
    main()
