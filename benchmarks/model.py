"""Per-call cost of the model layer, and the exact-vs-Codourey figures.

Run: ``python benchmarks/model.py``. Prints medians over repeated timings (µs per call)
and the machine it ran on. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import numpy as np
from _machine import machine, median_s

from t3kr_pin import T3KR


def median_us(fn, number=2000, repeat=7) -> float:
    return 1e6 * median_s(fn, number, repeat)


def main() -> None:
    robot = T3KR.load()
    rng = np.random.default_rng(0)
    lo, hi = robot.kinematics.workspace_box()
    X = lo + (hi - lo) * rng.random(4)
    q = robot.inverse_kinematics(X)
    qd = rng.uniform(-2, 2, 4)
    tau = rng.uniform(-5, 5, 4)
    qw = q + 1e-4  # a nearby configuration: warm-started as in a simulation
    exact, cod = robot.dynamics("exact", backend="pinocchio"), robot.dynamics("codourey")
    closed = robot.dynamics("exact", backend="closed_form")
    print(f"machine: {machine()}")
    print("median µs per call (one core):")
    rows = [
        ("inverse kinematics", lambda: robot.inverse_kinematics(X)),
        ("forward kinematics (from home)", lambda: robot.kinematics.forward_kinematics(qw)),
        ("forward kinematics (warm start X0)", lambda: robot.kinematics.forward_kinematics(qw, X0=X)),
        ("jacobian J (closed form)", lambda: robot.kinematics.jacobian(q, X)),
        ("closure q -> Q (19 coords)", lambda: robot.closure(qw)),
    ]
    for name, dyn in (("exact pinocchio", exact), ("exact closed form", closed), ("codourey", cod)):
        rows += [
            (f"{name}: mass matrix M", lambda d=dyn: d.mass_matrix(qw)),
            (f"{name}: M, C, G (terms)", lambda d=dyn: d.terms(qw, qd)),
            (f"{name}: gravity G", lambda d=dyn: d.gravity(qw)),
            (f"{name}: forward dynamics", lambda d=dyn: d.forward_dynamics(qw, qd, tau)),
        ]
    for name, fn in rows:
        print(f"  {name:40s} {median_us(fn):8.1f}")
    _generic_chains(robot)

    # exact (uniform-rod forearms) vs Codourey over the workspace
    n = 400
    Xs = lo + (hi - lo) * rng.random((n, 4))
    qs = robot.inverse_kinematics(Xs)
    gap = [np.abs(cod.mass_matrix(qq) - exact.mass_matrix(qq)).max() / np.abs(exact.mass_matrix(qq)).max() for qq in qs]
    print(f"\nCodourey vs exact M, max-entry relative difference over {n} workspace poses: "
          f"median {100 * np.median(gap):.2f} %, max {100 * np.max(gap):.2f} %")
    # RMS torque along a 3.7 G test motion (a sinusoid through the workspace)
    t = np.linspace(0, 0.5, 501)
    w = 2 * np.pi * 2.0
    amp = np.array([0.15, 0.15, 0.05, 0.1])
    Xt = np.array([0, 0, robot.params.home_height, 0]) + np.outer(np.sin(w * t), amp)
    acc_peak = np.linalg.norm(amp[:3]) * w**2 / 9.81
    qt = robot.inverse_kinematics(Xt)
    qdt = np.gradient(qt, t, axis=0)
    qddt = np.gradient(qdt, t, axis=0)
    te = np.array([exact.inverse_dynamics(a, b, c) for a, b, c in zip(qt, qdt, qddt)])
    tc = np.array([cod.inverse_dynamics(a, b, c) for a, b, c in zip(qt, qdt, qddt)])
    rms = lambda x: np.sqrt(np.mean(x**2))
    print(f"test motion with {acc_peak:.1f} G peak: RMS joint torque exact {rms(te):.2f} N m, Codourey {rms(tc):.2f} N m, "
          f"RMS difference {rms(tc - te):.3f} N m ({100 * rms(tc - te) / rms(te):.1f} % of exact)")


def _generic_chains(robot) -> None:
    """``mass_and_bias`` on chains with no closed-form seed: each call closes the loops by damped
    least squares from the home pose (the README's "speed on a generic chain")."""
    import sys
    import warnings
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from t3kr_pin import ExactDynamics, IdleFreedomWarning, build_closed_chain
    from tests.robots import delta, five_bar

    print("generic chains, mass_and_bias (closure from home included), median ms per call:")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdleFreedomWarning)
        chains = [("planar 5-bar", build_closed_chain(*five_bar())), ("T3KR without its seed", robot.chain),
                  ("spatial Delta (6 idle spins)", build_closed_chain(*delta()))]
    for name, chain in chains:
        dyn = ExactDynamics(chain)
        q, qd = chain.home + 0.05, np.full(len(chain.home), 0.3)
        print(f"  {name:40s} {1e3 * median_s(lambda d=dyn: d.mass_and_bias(q, qd), 50, 7):8.3f}")


if __name__ == "__main__":
    main()
