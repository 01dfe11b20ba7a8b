"""Scenario files (TOML): what to throw, the plant's perturbations and the controllers' setting."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, T3KRError
from ..params import PlantParams

__all__ = ["Scenario", "load_scenario", "PAPER_SCENARIOS"]

#: Scenario files shipped with the package (the paper's two scenarios).
PAPER_SCENARIOS = ("scenario1", "scenario2")

_SECTIONS = {"name", "description", "motion", "plant", "controllers", "gains"}
_MOTION = {"acceleration_g", "velocity", "jerk_ramp_time", "home", "picks", "masses", "target", "dwell"}
_CONTROLLERS = {"model", "gain_side", "inform_payload"}
_PLANT_FIELDS = {f.name for f in dataclasses.fields(PlantParams)}


@dataclass(frozen=True)
class Scenario:
    """A pick-and-throw experiment (SI units; positions in the base frame).

    Attributes:
        name, description: Labels.
        acceleration_g: Cap on ‖Ẍ‖ [G]; velocity: per-axis limit [m/s]; jerk_ramp_time: [s].
        home, picks, masses, target, dwell: The cycle (see :class:`t3kr_pin.trajectories.CycleSpec`).
        plant_model: ``"exact"`` or ``"codourey"``; plant: perturbations; seed: noise seed.
        controller_model: Dynamics model of the controllers; gain_side: ``"motor"`` or ``"joint"``.
        inform_payload: Whether controllers are told the payload.
        gains: Per-controller gain overrides ``{name: {gain: value}}``.
    """

    name: str = "scenario"
    description: str = ""
    acceleration_g: float = 4.2
    velocity: float = 3.0
    jerk_ramp_time: float = 0.02
    home: tuple = (0.0, 0.0, -0.74)
    picks: tuple = ((-0.20, -0.20, -0.80), (-0.15, 0.20, -0.80), (0.10, -0.15, -0.80))
    masses: tuple = (0.05, 0.10, 0.15)
    target: tuple = (0.90, 0.10, -0.80)
    dwell: float = 0.05
    plant_model: str = "exact"
    plant: PlantParams = field(default_factory=PlantParams)
    seed: int = 0
    controller_model: str = "codourey"
    gain_side: str = "motor"
    inform_payload: bool = False
    gains: dict = field(default_factory=dict)

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed (``plant`` fields may be given as ``plant={...}``)."""
        plant = changes.pop("plant", None)
        out = dataclasses.replace(self, **changes)
        if isinstance(plant, dict):
            out = dataclasses.replace(out, plant=dataclasses.replace(out.plant, **plant))
        elif plant is not None:
            out = dataclasses.replace(out, plant=plant)
        return out


def _vec(where: str, value: Any, n: int = 3) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(isinstance(x, (int, float)) for x in value):
        raise ScenarioError(f"{where} = {value!r}; expected a list of {n} numbers")
    return tuple(float(x) for x in value)


def load_scenario(source: str | Path) -> Scenario:
    """Load a scenario: ``source`` is a TOML file path, or a shipped one's name (``"scenario1"``, ``"scenario2"``).

    Raises:
        ScenarioError: missing file, malformed TOML, or an offending key (named with its section).
    """
    from t3kr_pin.control import CONTROLLERS  # noqa: PLC0415  (layer 3 may import layer 1)

    text, where = _read(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: malformed TOML: {err}") from None
    unknown = sorted(set(data) - _SECTIONS)
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; expected {sorted(_SECTIONS)}")
    kw: dict[str, Any] = {"name": str(data.get("name", Path(str(source)).stem)), "description": str(data.get("description", ""))}
    motion = data.get("motion", {})
    for key, value in motion.items():
        k = f"{where}: motion.{key}"
        if key not in _MOTION:
            raise ScenarioError(f"{k} is not a motion key; expected one of {sorted(_MOTION)}")
        if key in ("home", "target"):
            kw[key] = _vec(k, value)
        elif key == "picks":
            if not isinstance(value, list) or not value:
                raise ScenarioError(f"{k} = {value!r}; expected a non-empty list of [x, y, z] points")
            kw[key] = tuple(_vec(f"{k}[{i}]", p) for i, p in enumerate(value))
        elif key == "masses":
            if not isinstance(value, list) or not all(isinstance(m, (int, float)) and m >= 0 for m in value):
                raise ScenarioError(f"{k} = {value!r}; expected a list of masses >= 0 [kg]")
            kw[key] = tuple(float(m) for m in value)
        else:
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ScenarioError(f"{k} = {value!r}; expected a positive number")
            kw[key] = float(value)
    plant = dict(data.get("plant", {}))
    model = plant.pop("model", "exact")
    if model not in ("exact", "codourey"):
        raise ScenarioError(f"{where}: plant.model = {model!r}; expected one of ['exact', 'codourey']")
    kw["plant_model"] = model
    seed = plant.pop("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ScenarioError(f"{where}: plant.seed = {seed!r}; expected an integer")
    kw["seed"] = seed
    bad = sorted(set(plant) - _PLANT_FIELDS)
    if bad:
        raise ScenarioError(f"{where}: plant.{bad[0]} is not a plant parameter; expected one of {sorted(_PLANT_FIELDS)}")
    try:
        kw["plant"] = PlantParams(**plant)
    except T3KRError as err:
        raise ScenarioError(f"{where}: [plant]: {err}") from None
    ctl = data.get("controllers", {})
    for key, value in ctl.items():
        k = f"{where}: controllers.{key}"
        if key not in _CONTROLLERS:
            raise ScenarioError(f"{k} is not a controllers key; expected one of {sorted(_CONTROLLERS)}")
        if key == "model" and value not in ("exact", "codourey"):
            raise ScenarioError(f"{k} = {value!r}; expected one of ['exact', 'codourey']")
        if key == "gain_side" and value not in ("motor", "joint"):
            raise ScenarioError(f"{k} = {value!r}; expected one of ['motor', 'joint']")
        if key == "inform_payload" and not isinstance(value, bool):
            raise ScenarioError(f"{k} = {value!r}; expected true or false")
    kw["controller_model"] = ctl.get("model", "codourey")
    kw["gain_side"] = ctl.get("gain_side", "motor")
    kw["inform_payload"] = ctl.get("inform_payload", False)
    gains = data.get("gains", {})
    for cname, g in gains.items():
        if cname not in CONTROLLERS:
            raise ScenarioError(f"{where}: gains.{cname} names no controller; valid: {sorted(CONTROLLERS)}")
        if not isinstance(g, dict):
            raise ScenarioError(f"{where}: gains.{cname} must be a table of gain = value")
    kw["gains"] = {k: dict(v) for k, v in gains.items()}
    return Scenario(**kw)


def _read(source: str | Path) -> tuple[str, str]:
    if isinstance(source, str) and source in PAPER_SCENARIOS:
        ref = resources.files("t3kr_pin").joinpath("scenarios", f"{source}.toml")
        return ref.read_text(), f"scenario '{source}' (shipped)"
    path = Path(source)
    try:
        return path.read_text(), f"scenario file '{path}'"
    except FileNotFoundError:
        raise ScenarioError(
            f"scenario file '{path}' does not exist (shipped scenarios: {list(PAPER_SCENARIOS)})"
        ) from None
    except OSError as err:
        raise ScenarioError(f"scenario file '{path}' cannot be read: {err}") from None
