"""The landing budget: each effect that moves a thrown object's landing switched off in turn, and what it costs.

The same Monte-Carlo study (:class:`~.montecarlo.MonteCarloStudy`: its cases, seed, plan and controller) runs once
with every effect of the scenario on, once with all of them off, and once per effect with that one off. Every run of
a case draws the same numbers whatever is switched off (an effect off is a draw fixed at zero, or a value of zero),
so the differences are the effect's, not the sampling's. An effect the scenario does not have (a gripper that
opens on the sample, flights in vacuum) is reported as absent, never as a share of zero.

The share of an effect is ``1 − p95(without it) / p95(all on)``: what the landing p95 loses when that effect is gone.
The effects interact (the landing miss is a norm of their sum: a drag that shortens a throw and a late release that
lengthens it partly cancel), so the shares do not add up to 1, and one can be negative. Each effect is therefore also
run alone on the floor where every effect is off (``only …`` rows): its own size.
"""

from __future__ import annotations

from pathlib import Path

from t3kr_pin.errors import ScenarioError
from t3kr_pin.experiments.planning import load_plan_for
from t3kr_pin.experiments.studies.montecarlo import MonteCarloStudy, montecarlo, summarize
from t3kr_pin.trajectories.ballistic import fly

__all__ = ["LANDING_EFFECTS", "landing_budget"]

#: The effects switched off in turn, in the order reported; what "off" means is :func:`_without`'s.
LANDING_EFFECTS = ("measurement noise", "model error", "model structure", "unknown payload", "friction", "release delay",
                   "release jitter", "air drag", "drag uncertainty")


def _fixed(sc, **names) -> dict:
    return {**sc.montecarlo, **{k: {"fixed": float(v)} for k, v in names.items()}}


def _without(sc, effect: str):
    """``sc`` with ``effect`` switched off, or ``None`` if the scenario does not have it."""
    mc, plant = sc.montecarlo, sc.plant
    if effect == "measurement noise":
        return sc.replace(plant={"noise_std": 0.0}, montecarlo=_fixed(sc, noise_std=0.0))
    if effect == "model error":  # the error on the controllers' model parameters (the T3KR's I_arm, a chain's bodies)
        return sc.kind.without_model_error(sc)
    if effect == "model structure":  # the paper's simplified model against the exact closed chain
        return sc.kind.without_model_structure(sc)
    if effect == "unknown payload":  # the controllers are told each object's mass while they carry it
        return None if sc.inform_payload else sc.replace(inform_payload=True)
    if effect == "friction":
        return sc.replace(plant={"coulomb_friction": 0.0, "viscous_friction": 0.0},
                          montecarlo=_fixed(sc, coulomb_friction=0.0, viscous_friction=0.0))
    if effect == "release delay":
        if plant.release_delay == 0 and "release_delay" not in mc:
            return None
        return sc.replace(plant={"release_delay": 0.0}, montecarlo=_fixed(sc, release_delay=0.0))
    if effect == "release jitter":
        if plant.release_jitter == 0 and "release_jitter" not in mc:
            return None
        return sc.replace(plant={"release_jitter": 0.0}, montecarlo=_fixed(sc, release_jitter=0.0))
    if effect == "air drag":
        if not any(sc.drags()):
            return None
        return sc.replace(drag_areas=(), drag_error=0.0, montecarlo={k: v for k, v in mc.items() if k != "drag_error"})
    if effect == "drag uncertainty":
        if not any(sc.drags()) or (sc.drag_error == 0 and "drag_error" not in mc):
            return None
        return sc.replace(drag_error=0.0, montecarlo=_fixed(sc, drag_error=0.0))
    raise ScenarioError(f"landing budget: effect {effect!r}; expected one of {list(LANDING_EFFECTS)}")


def _all_off(sc, keep: str | None = None):
    """``sc`` with every effect off but ``keep``."""
    for effect in LANDING_EFFECTS:
        off = None if effect == keep else _without(sc, effect)
        sc = sc if off is None else off
    return sc


def landing_budget(scenario, controller: str, runs: int, seed: int, out, plan_file: str | None = None, client=None,
                   progress: bool = False) -> list[dict]:
    """The landing budget of ``controller`` on ``scenario``'s task (see the module docstring).

    Args:
        scenario: The scenario: its plant, its ``[montecarlo]`` perturbations, its drag and gripper.
        controller: The controller's name (the scenario's gains for it).
        runs: Cases per study (the same cases in each).
        seed: The studies' seed.
        out: Directory: one Monte-Carlo study per row (``all``, ``none``, one per effect present).
        plan_file: A plan file every case tracks (``None``: the scenario's S-curve).
        client: A Dask client (``None``: this process).
        progress: Progress bars.

    Returns:
        Rows ``{effect, present, runs, failures, landing_mm_p50, landing_mm_p95, max_landing_mm_p95, share_p95, note}``:
        ``"all effects"`` first, then each effect off in turn (``present`` False and figures ``None`` for one the
        scenario does not have), then ``"none"`` (every effect off), then ``"only …"`` per effect present (it alone on
        that floor). ``share_p95`` is ``1 − p95 / p95(all)``. A plan
        file whose releases aim for the drag cannot fly without it: its drag row has no figures and says so in
        ``note``, and there are no ``"none"`` and ``"only …"`` rows.

    Raises:
        ScenarioError: a study's own refusals (a plan file of another task, a bad scenario).
    """
    aimed = ""
    if plan_file is not None and any(scenario.drags()):
        plan, _ = load_plan_for(scenario, plan_file)
        off = max(fly(r.point, r.velocity, scenario.target, gravity=scenario.kind.gravity(scenario, None)).miss
                  for r in plan.releases)
        if off > 1e-6:  # its releases land in the air, not in vacuum: without the air they would miss by what they aim for
            aimed = (f"the plan aims for the drag (its releases land {1e3 * off:.1f} mm off in vacuum): switching the air off "
                     "needs another plan")
    out = Path(out)
    variants = [("all effects", scenario)] + [(e, _without(scenario, e)) for e in LANDING_EFFECTS]
    if not aimed:  # the floor, and each effect alone on it (its own size, without the others to add to or cancel)
        variants.append(("none", _all_off(scenario)))
        variants += [(f"only {e}", _all_off(scenario, keep=e)) for e in LANDING_EFFECTS if _without(scenario, e) is not None]
    rows, base = [], None
    for i, (effect, sc) in enumerate(variants):
        blank = {"runs": 0, "failures": None, "landing_mm_p50": None, "landing_mm_p95": None, "max_landing_mm_p95": None,
                 "share_p95": None}
        if sc is None:
            rows.append({"effect": f"without {effect}", "present": False, **blank, "note": "not in this scenario"})
            continue
        if aimed and effect == "air drag":
            rows.append({"effect": f"without {effect}", "present": True, **blank, "note": aimed})
            continue
        study = MonteCarloStudy(sc, runs, (controller,), seed, plan_file=plan_file)
        got = montecarlo(study, out / f"{i:02d}-{effect.replace(' ', '-')}", client=client, progress=progress)
        s = summarize(got, (controller,))[0]
        p95 = s["landing_mm_p95"]
        if base is None:
            base = p95
        label = effect if effect in ("all effects", "none") or effect.startswith("only ") else f"without {effect}"
        share = None if p95 is None or not base else 1.0 - p95 / base
        rows.append({"effect": label, "present": True, "runs": s["runs"], "failures": s["failures"],
                     "landing_mm_p50": s["landing_mm_p50"], "landing_mm_p95": p95,
                     "max_landing_mm_p95": s["max_landing_mm_p95"], "share_p95": share, "note": ""})
    return rows
