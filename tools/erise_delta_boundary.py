"""ERISE+'s δ divergence boundary against the control period, the model and the gains (measurements for the docs).

Run: ``python tools/erise_delta_boundary.py [--scenario scenario2] [--steps 8]``.

For each setting, :func:`t3kr_pin.experiments.delta_rule.delta_boundary` bisects on log δ for the
first value at which the run fails, and prints the bracket, the stable run's largest joint-error
norm ‖e‖ and the product δ·‖e‖² (the δ term's gain on e2 at that error, before the feedback scale).
"""

from __future__ import annotations

import argparse

from t3kr_pin.experiments import load_scenario, plan_scenario
from t3kr_pin.experiments.delta_rule import delta_boundary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenario2")
    ap.add_argument("--steps", type=int, default=8)
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    quiet = {"arm_inertia_error": 0.0, "noise_std": 0.0, "coulomb_friction": 0.0, "viscous_friction": 0.0}
    settings = [(f"control period {T * 1e3:.1f} ms", base.replace(plant={"control_period": T})) for T in (0.2e-3, 0.4e-3, 0.8e-3)]
    settings += [
        ("exact model, no I_arm error", base.replace(controller_model="exact", plant={"arm_inertia_error": 0.0})),
        ("exact model, no error, noise or friction", base.replace(controller_model="exact", plant=quiet)),
        ("lambda1 = 75", base.replace(gains={"erise+": {"lambda1": 75.0}})),
        ("lambda1 = 300", base.replace(gains={"erise+": {"lambda1": 300.0}})),
        ("ks = 42", base.replace(gains={"erise+": {"ks": 42.0}})),
    ]
    print(f"{args.scenario}: ERISE+ with the scenario's gains and model unless said; delta in N m/(rad^3 s)")
    print(f"{'setting':42s} {'stable delta':>13s} {'fails at':>10s} {'|e|max [rad]':>13s} {'delta |e|^2':>12s}  failure")
    shared = plan_scenario(base)
    for label, sc in settings:
        planned = shared if sc.plant.control_period == base.plant.control_period else None
        b = delta_boundary(sc, planned, steps=args.steps)
        print(f"{label:42s} {b.stable:13.3g} {b.unstable:10.3g} {b.max_error:13.3g} {b.product:12.3g}  {b.failure.split(':')[1].strip()[:60]}")


if __name__ == "__main__":
    main()
