"""What a study perturbs, within which ranges, and how each perturbed case is drawn.

A scenario's ``[montecarlo]`` table declares a distribution per perturbed quantity as a one-key
table, e.g. ``noise_std = {loguniform = [5e-7, 5e-6]}``, ``gear_ratio = {fixed = 10.0}``,
``picks = {jitter = 0.05}``. Every declared range must lie inside the quantity's admissible range
(below); a key left out takes its default from :data:`DEFAULTS`. Case ``k`` of a study with seed
``s`` is drawn from ``numpy.random.default_rng([s, k])`` alone, so a study's results do not depend
on how many workers ran it or in which order.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from t3kr_pin.errors import ScenarioError
from t3kr_pin.params import T3KRParams

__all__ = ["PERTURBATIONS", "OPTIONAL_PERTURBATIONS", "DEFAULTS", "T3KR_PERTURBATIONS", "CHAIN_PERTURBATIONS", "chain_defaults", "Perturbations", "Case", "draw_case"]

#: Perturbable quantities: ``name -> (unit, admissible (low, high), meaning)``.
PERTURBATIONS = {
    "noise_std": ("rad", (0.0, 1e-3), "measurement noise sigma on each joint angle"),
    "coulomb_friction": ("N m", (0.0, 50.0), "joint-side Coulomb friction"),
    "viscous_friction": ("N m s/rad", (0.0, 20.0), "joint-side viscous friction"),
    "arm_inertia_error": ("-", (-0.99, 10.0), "relative error on I_arm in the controllers' model"),
    "masses": ("kg", (0.0, 10.0), "mass of each object, drawn independently (or {jitter = r}: the scenario's mass times "
               "1 + U(-r, r), r < 1)"),
    "gear_ratio": ("-", (1.0, 100.0), "drive ratio (motor limit and rotor inertia scale with it)"),
    "picks": ("m", (0.0, 0.3), "jitter: each pick moved uniformly by up to this in x and y (kept in the workspace box)"),
    "target": ("m", (0.0, 0.5), "jitter: the target moved uniformly by up to this in x and y"),
    "model_error": ("-", (-0.99, 10.0), "relative error on every body's mass and inertia in the controllers' model "
                    "(robots other than the T3KR)"),
    "release_delay": ("s", (0.0, 0.05), "the gripper's mean opening delay after the commanded release (PlantParams)"),
    "release_jitter": ("s", (0.0, 0.02), "the standard deviation of the gripper's opening instant (PlantParams)"),
    "drag_error": ("-", (-0.9, 10.0), "relative error of the true drag on the known one the plans fly (motion.drag_areas)"),
}
#: Perturbations drawn only when a ``[montecarlo]`` table names them (else the scenario's ``[plant]`` value holds), after
#: every other draw of a case: a study that does not name them draws exactly what it drew before they existed.
OPTIONAL_PERTURBATIONS = ("release_delay", "release_jitter", "drag_error")
#: What a study of the T3KR perturbs; another robot has no I_arm or gear-ratio draw, and its model error is ``model_error``.
T3KR_PERTURBATIONS = ("noise_std", "coulomb_friction", "viscous_friction", "arm_inertia_error", "masses", "gear_ratio",
                      "picks", "target")
CHAIN_PERTURBATIONS = ("noise_std", "coulomb_friction", "viscous_friction", "model_error", "masses", "picks", "target")

#: Defaults when a study declares nothing: ``name -> (distribution, reason)``.
DEFAULTS = {
    "noise_std": ({"loguniform": [5e-7, 5e-6]}, "x0.5 to x5 the assumed 1 urad encoder noise"),
    "coulomb_friction": ({"uniform": [0.0, 1.5]}, "none to x3 the assumed 0.5 N m"),
    "viscous_friction": ({"uniform": [0.0, 0.6]}, "none to x3 the assumed 0.2 N m s/rad"),
    "arm_inertia_error": ({"uniform": [-0.25, 0.5]}, "the paper's +25 % both ways, and twice it"),
    "masses": ({"uniform": [0.0, 0.3]}, "empty gripper to twice the heaviest object of the paper"),
    "gear_ratio": ({"fixed": 10.0}, "the robot as modelled; vary it explicitly (a new robot per case)"),
    "picks": ({"fixed": 0.0}, "the scenario's picks; a jitter re-plans every case (~0.2 s each)"),
    "target": ({"fixed": 0.0}, "the scenario's target; a jitter re-plans every case"),
}


def chain_defaults(plant, masses) -> dict:
    """The defaults of a study of a robot other than the T3KR, derived from its scenario: friction from none to three
    times the scenario's ``plant`` values (as the T3KR's), the model error as the T3KR's I_arm error, the masses from
    an empty gripper to twice the scenario's heaviest object ``masses`` [kg]."""
    return {
        "noise_std": DEFAULTS["noise_std"],
        "coulomb_friction": ({"uniform": [0.0, 3.0 * plant.coulomb_friction]}, "none to x3 the scenario's Coulomb friction"),
        "viscous_friction": ({"uniform": [0.0, 3.0 * plant.viscous_friction]}, "none to x3 the scenario's viscous friction"),
        "model_error": ({"uniform": [-0.25, 0.5]}, "the paper's +25 % both ways, and twice it, on every body"),
        "masses": ({"uniform": [0.0, min(10.0, 2.0 * max(masses))]}, "empty gripper to twice the scenario's heaviest object"),
        "picks": DEFAULTS["picks"],
        "target": DEFAULTS["target"],
    }

def _parse(name: str, spec, where: str) -> tuple[str, tuple]:
    if name not in PERTURBATIONS:
        raise ScenarioError(f"{where}: montecarlo.{name} is not a perturbation; expected one of {sorted(PERTURBATIONS)}")
    unit, (amin, amax), _ = PERTURBATIONS[name]
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ScenarioError(
            f"{where}: montecarlo.{name} = {spec!r}; expected one distribution as a table, e.g. "
            f"{{uniform = [low, high]}}, {{loguniform = [low, high]}}, {{fixed = value}}"
            + (" or {jitter = max}" if name in ("picks", "target", "masses") else "")
        )
    kind, value = next(iter(spec.items()))
    valid = ["jitter", "fixed"] if name in ("picks", "target") else ["uniform", "loguniform", "fixed"]
    if name == "masses":
        valid = valid + ["jitter"]
    if kind not in valid:
        raise ScenarioError(f"{where}: montecarlo.{name} uses {kind!r}; expected one of {valid}")
    vals = value if isinstance(value, list) else [value]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in vals):
        raise ScenarioError(f"{where}: montecarlo.{name}.{kind} = {value!r}; expected finite numbers [{unit}]")
    if kind in ("uniform", "loguniform") and (len(vals) != 2 or vals[0] > vals[1]):
        raise ScenarioError(f"{where}: montecarlo.{name}.{kind} = {value!r}; expected [low, high] with low <= high [{unit}]")
    if kind in ("fixed", "jitter") and len(vals) != 1:
        raise ScenarioError(f"{where}: montecarlo.{name}.{kind} = {value!r}; expected one number [{unit}]")
    if name == "masses" and kind == "jitter":  # relative to each object's own mass
        if not 0.0 <= vals[0] < 1.0:
            raise ScenarioError(f"{where}: montecarlo.masses.jitter = {value!r}; expected a relative spread in [0, 1) "
                                "(each object's mass times 1 + U(-r, r))")
        return kind, (float(vals[0]),)
    if kind == "loguniform" and vals[0] <= 0:
        raise ScenarioError(f"{where}: montecarlo.{name}.loguniform = {value!r}; expected low > 0 [{unit}]")
    if not all(amin <= v <= amax for v in vals):
        raise ScenarioError(
            f"{where}: montecarlo.{name}.{kind} = {value!r} [{unit}] leaves the admissible range "
            f"[{amin:g}, {amax:g}] of {PERTURBATIONS[name][2]}"
        )
    return kind, tuple(float(v) for v in vals)


@dataclass(frozen=True)
class Perturbations:
    """The distributions of a study: ``dists`` holds ``(name, (kind, values))`` pairs (see the module docstring)."""

    dists: tuple

    @classmethod
    def parse(cls, table: dict | None, where: str = "scenario", defaults: dict | None = None) -> Perturbations:
        """From a ``[montecarlo]`` table (``None``: all defaults).

        ``defaults``: ``name -> (distribution, reason)`` of a robot other than the T3KR (:func:`chain_defaults`):
        its keys are then the only perturbations (default :data:`DEFAULTS`, the T3KR's).

        Raises:
            ScenarioError: an unknown key, a malformed distribution or a range outside the admissible one.
        """
        table = dict(table or {})
        defaults = DEFAULTS if defaults is None else defaults
        out = {}
        for name in defaults:
            out[name] = _parse(name, table.pop(name, defaults[name][0]), where)
        for name in OPTIONAL_PERTURBATIONS:
            if name in table:
                out[name] = _parse(name, table.pop(name), where)
        if table:
            bad = sorted(table)[0]
            if bad in PERTURBATIONS:
                robot = "the T3KR" if defaults is DEFAULTS else "this robot"
                raise ScenarioError(f"{where}: montecarlo.{bad} is not a perturbation of {robot}; expected one of "
                                    f"{sorted([*defaults, *OPTIONAL_PERTURBATIONS])}")
            _parse(bad, table[bad], where)  # raises, naming the key
        return cls(tuple(out.items()))

    def as_dict(self) -> dict:
        """``name -> {kind: values}`` (what a scenario file would say)."""
        return {n: {k: list(v) if k in ("uniform", "loguniform") else v[0]} for n, (k, v) in self.dists}


@dataclass(frozen=True)
class Case:
    """One perturbed case: its ``index`` in the study, the ``scenario`` and robot ``params`` to run, the
    ``sampled`` values (column -> value), and whether its cycle must be planned anew (``replan``: a
    pick or the target moved). ``params`` is ``None`` for a robot other than the T3KR (its scenario says which)."""

    index: int
    scenario: object
    params: T3KRParams | None
    sampled: dict
    replan: bool


def _sample(rng, kind: str, vals: tuple) -> float:
    if kind == "uniform":
        return float(rng.uniform(vals[0], vals[1]))
    if kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(vals[0]), np.log(vals[1]))))
    return vals[0]


def draw_case(base, perturbations: Perturbations, seed: int, index: int, box=None) -> Case:
    """Case ``index`` of the study of ``base`` (a :class:`~t3kr_pin.experiments.Scenario`) with ``seed``, under ``perturbations``.

    Every random draw comes from ``default_rng([seed, index])``, in a fixed order, whatever is
    perturbed. ``box`` is the workspace box ``(lo, hi)`` [m] that jittered picks stay inside.
    """
    rng = np.random.default_rng([int(seed), int(index)])
    d = dict(perturbations.dists)
    chain = "arm_inertia_error" not in d
    sampled = {}
    plant = {}
    for name in ("noise_std", "coulomb_friction", "viscous_friction"):
        sampled[name] = plant[name] = _sample(rng, *d[name])
    model_error = None
    if chain:  # drawn where the T3KR draws its I_arm error: the streams stay aligned
        sampled["model_error"] = model_error = _sample(rng, *d["model_error"])
    else:
        sampled["arm_inertia_error"] = plant["arm_inertia_error"] = _sample(rng, *d["arm_inertia_error"])
    if d["masses"][0] == "jitter":  # each object's own mass, spread relatively (one draw per object, as a uniform's)
        masses = tuple(float(m * (1.0 + rng.uniform(-d["masses"][1][0], d["masses"][1][0]))) for m in base.masses)
    else:
        masses = tuple(_sample(rng, *d["masses"]) for _ in base.masses)
    for k, m in enumerate(masses):
        sampled[f"mass_{k + 1}"] = m
    gear = None
    if not chain:
        gear = sampled["gear_ratio"] = _sample(rng, *d["gear_ratio"])
    # the jitter moves x and y, those of them the tool moves along for another robot (a planar robot stays in its plane)
    axes = [0, 1] if not chain else [a for a, n in enumerate("xy") if n in base.load_robot().task_axes]
    jit = d["picks"][1][0]
    steps = rng.uniform(-1.0, 1.0, (len(base.picks), 2))  # drawn always: the stream does not depend on the spec
    picks = []
    for k, p in enumerate(base.picks):
        q = np.array(p, dtype=float)
        q[axes] += jit * steps[k][axes]
        if box is not None:
            q[:2] = np.clip(q[:2], box[0][:2], box[1][:2])
        picks.append(tuple(float(v) for v in q))
        sampled[f"pick_{k + 1}_x"], sampled[f"pick_{k + 1}_y"] = picks[-1][0], picks[-1][1]
    tstep = rng.uniform(-1.0, 1.0, 2)
    target = np.array(base.target, dtype=float)
    target[axes] += d["target"][1][0] * tstep[axes]
    sampled["target_x"], sampled["target_y"] = float(target[0]), float(target[1])
    drag_error = None
    for name in OPTIONAL_PERTURBATIONS:  # last: the draws above do not depend on whether these are studied
        if name in d:
            sampled[name] = _sample(rng, *d[name])
            if name == "drag_error":
                drag_error = sampled[name]
            else:
                plant[name] = sampled[name]
    noise_seed = int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])
    sampled["noise_seed"] = noise_seed
    scenario = base.replace(
        masses=masses, picks=tuple(picks), target=tuple(float(v) for v in target),
        plant=dataclasses.replace(base.plant, **plant), seed=noise_seed,
        **({} if model_error is None else {"model_error": model_error}),
        **({} if drag_error is None else {"drag_error": drag_error}),
    )
    replan = jit > 0 or d["target"][1][0] > 0
    params = None if chain else dataclasses.replace(T3KRParams(), gear_ratio=gear)
    return Case(index, scenario, params, sampled, replan)
