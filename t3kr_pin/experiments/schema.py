"""The scenario file's schema (pydantic): every key's type, finiteness and range, checked before any work.

Ranges the physics does not fix are bounds on sanity, not on the robot: they keep a typo
(a dwell of 1e9 s, a 1e6 G cap) from reaching the planner. The plant's own ranges are
:class:`~t3kr_pin.params.PlantParams`' and the gains' are the controllers'; both are applied by
:func:`~t3kr_pin.experiments.load_scenario` after this schema.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)

from t3kr_pin.params import IdentificationParams, PlantParams, T3KRParams
from t3kr_pin.t3kr.identified import IDENTIFIED_PREFIX

__all__ = ["ScenarioFile", "ROBOT_KEYS", "format_error"]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Point = Annotated[list[Finite], Field(min_length=3, max_length=3)]
_STRICT = ConfigDict(extra="forbid", strict=True)


class Motion(BaseModel):
    """``[motion]``: the cycle and its TCP limits (SI; positions [m] in the base frame)."""

    model_config = _STRICT
    acceleration_g: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 4.2  # [G]
    velocity: Annotated[float, Field(gt=0, le=20, allow_inf_nan=False)] = 3.0  # [m/s] per axis
    jerk_ramp_time: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.02  # [s]
    home: Point = [0.0, 0.0, -0.74]
    picks: Annotated[list[Point], Field(min_length=1, max_length=20)] = [
        [-0.20, -0.20, -0.80], [-0.15, 0.20, -0.80], [0.10, -0.15, -0.80],
    ]
    masses: Annotated[list[Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)]], Field(min_length=1, max_length=20)] = [
        0.05, 0.10, 0.15,
    ]  # [kg]
    target: Point = [0.90, 0.10, -0.80]
    dwell: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.05  # [s] a gripper closes in well under 10 s
    # a robot other than the T3KR releases where it is told (the T3KR's release search places its own)
    releases: Annotated[list[Point], Field(min_length=1, max_length=20)] | None = None
    flight_time: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] = 0.3  # [s] release to landing
    # each object's drag area c_d A [m^2] (a 20 cm^2 face with c_d = 1: 0.002); none: a flight in vacuum
    drag_areas: Annotated[list[Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]], Field(min_length=1, max_length=20)] | None = None
    # the TCP follows each object's free-flight arc for +- this around its release [s]; 0: the paper's release
    ballistic_window: Annotated[float, Field(ge=0, le=0.05, allow_inf_nan=False)] = 0.0
    # the gripper is told to open this long before the planned release [s]; none: the plant's release_delay
    release_lead: Annotated[float, Field(ge=0, le=0.05, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _one_mass_per_pick(self) -> Motion:
        if len(self.masses) != len(self.picks):
            raise ValueError(f"motion.masses has {len(self.masses)} entries for {len(self.picks)} picks; expected one mass per pick")
        if self.drag_areas is not None and len(self.drag_areas) != len(self.picks):
            raise ValueError(f"motion.drag_areas has {len(self.drag_areas)} entries for {len(self.picks)} picks; expected one "
                             "drag area c_d A [m^2] per object")
        if self.drag_areas is not None and any(a > 0 and m <= 0 for a, m in zip(self.drag_areas, self.masses)):
            raise ValueError("motion.drag_areas gives a drag area to an object of mass 0; a drag needs a mass (or an area 0)")
        if self.releases is not None and len(self.releases) != len(self.picks):
            raise ValueError(f"motion.releases has {len(self.releases)} entries for {len(self.picks)} picks; expected one "
                             "release point per pick")
        return self


def _params_table(name: str, params_cls, extra=None, types=None) -> type[BaseModel]:
    """A table of every ``params_cls`` field, each optional (typed here by its annotation; ranged by ``params_cls``).

    ``extra``: further keys ``{key: (type, default)}``; ``types``: a field's type where its annotation is not enough.
    """
    fields: dict[str, Any] = dict(extra or {})
    for f in dataclasses.fields(params_cls):
        typ = (types or {}).get(f.name) or {int: StrictInt, "int": StrictInt, str: StrictStr, "str": StrictStr}.get(f.type, Finite)
        fields[f.name] = (typ | None, None)
    return create_model(name, __config__=_STRICT, **fields)


#: ``[plant]``: every :class:`PlantParams` field, the model and the seed.
Plant = _params_table("Plant", PlantParams, extra={
    "model": (Literal["exact", "codourey"], "exact"),
    "seed": (Annotated[StrictInt, Field(ge=0)], 0),
})
#: ``[identification]``: every :class:`IdentificationParams` field.
Identification = _params_table("Identification", IdentificationParams)
#: ``[robot]``: which robot (``name``: a registry name, or ``urdf`` + ``yaml`` [+ ``tool_frame``, ``torque_limit``]),
#: the controllers' model error of a loaded chain (``model_error``, ``link_errors``), and for the T3KR any
#: :class:`T3KRParams` field, for the simulated (true) robot only.
Robot = _params_table("Robot", T3KRParams, types={"forearm_model": Literal["rod", "dumbbell"]}, extra={
    "name": (StrictStr | None, None),
    "urdf": (StrictStr | None, None),
    "yaml": (StrictStr | None, None),
    "tool_frame": (StrictStr | None, None),
    "torque_limit": (Annotated[float, Field(gt=0, allow_inf_nan=False)] | None, None),  # [N m] joint side
    "model_error": (Annotated[float, Field(gt=-1, le=10, allow_inf_nan=False)] | None, None),  # [-]
    "link_errors": (dict[StrictStr, Annotated[float, Field(gt=-1, le=10, allow_inf_nan=False)]] | None, None),
})
#: The ``[robot]`` keys that say which robot it is and how its controllers' model errs (the rest are T3KRParams').
ROBOT_KEYS = ("name", "urdf", "yaml", "tool_frame", "torque_limit", "model_error", "link_errors")


class Controllers(BaseModel):
    """``[controllers]``: the controllers' model and setting."""

    model_config = _STRICT
    model: StrictStr = "codourey"
    gain_side: Literal["motor", "joint"] = "motor"
    inform_payload: StrictBool = False

    @field_validator("model")
    @classmethod
    def _model_name(cls, value: str) -> str:
        if value in ("exact", "codourey") or (value.startswith(IDENTIFIED_PREFIX) and len(value) > len(IDENTIFIED_PREFIX)):
            return value
        raise ValueError(f"controllers.model = {value!r}; expected 'codourey', 'exact' or 'identified:PATH' (a t3kr identify model.toml)")


GainValue = Finite | Annotated[list[Finite], Field(min_length=1, max_length=20)]  # per joint: the robot checks the count


class ScenarioFile(BaseModel):
    """The whole file."""

    model_config = _STRICT
    name: StrictStr | None = None
    description: StrictStr = ""
    motion: Motion = Motion()
    plant: Plant = Plant()  # type: ignore[valid-type]
    robot: Robot = Robot()  # type: ignore[valid-type]
    identification: Identification = Identification()  # type: ignore[valid-type]
    controllers: Controllers = Controllers()
    gains: dict[str, dict[str, GainValue]] = {}
    montecarlo: dict[str, dict[str, Finite | list[Finite]]] = {}  # ranged by t3kr_pin.experiments.perturbations

    @model_validator(mode="before")
    @classmethod
    def _robot_by_name(cls, data):
        """``robot = "delta"`` is ``[robot] name = "delta"``."""
        if isinstance(data, dict) and isinstance(data.get("robot"), str):
            data = {**data, "robot": {"name": data["robot"]}}
        return data


_SECTION_KEYS = {
    (): sorted(ScenarioFile.model_fields),
    ("motion",): sorted(Motion.model_fields),
    ("plant",): sorted(Plant.model_fields),
    ("robot",): sorted(Robot.model_fields),
    ("identification",): sorted(Identification.model_fields),
    ("controllers",): sorted(Controllers.model_fields),
}


def _key(loc: tuple) -> tuple:
    """The location without pydantic's names of union branches and validators."""
    return tuple(p for p in loc if not (isinstance(p, str) and p.startswith(("function-", "list[", "float", "constrained"))))


def _path(loc: tuple) -> str:
    """``motion.picks[1][2]`` from a location :func:`_key` has cleaned."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def format_error(err: ValidationError, where: str) -> str:
    """One line for the first problem of ``err``: ``where``, the key, its value and what was expected."""
    errors = err.errors()
    e = errors[0]
    loc = _key(e["loc"])
    key, value, kind = _path(loc), e.get("input"), e["type"]
    # the branches of a union (a number, or a list of 4) fail at the same key: one problem, several wants
    same = [x for x in errors if _key(x["loc"]) == loc]
    rest = len(errors) - len(same)
    more = f" (and {rest} more problem{'s' if rest > 1 else ''})" if rest else ""
    if len(same) > 1:
        wants = " or ".join(dict.fromkeys(_expected(x["type"], x.get("ctx") or {}, x["msg"]) for x in same))
        return f"{where}: {key} = {value!r}; expected {wants}{more}"
    if kind == "extra_forbidden":
        section = loc[:-1]
        valid = _SECTION_KEYS.get(section)
        table = f"[{'.'.join(map(str, section))}]" if section else "the top level"
        hint = f"; expected one of {valid}" if valid else ""
        return f"{where}: {key} is not a key of {table}{hint}{more}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{where}: {key} = {value!r}; expected a table (e.g. [{key}] with key = value lines){more}"
    if kind == "value_error":
        return f"{where}: {e['msg'].removeprefix('Value error, ')}{more}"
    return f"{where}: {key} = {value!r}; expected {_expected(kind, e.get('ctx') or {}, e['msg'])}{more}"


def _expected(kind: str, ctx: dict, msg: str) -> str:
    """What the schema wanted, in the words of the error messages of the rest of the project."""
    words = {
        "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "bool_type": "true or false",
        "string_type": "a string", "list_type": "a list", "finite_number": "a finite number", "dict_type": "a table",
    }
    if kind in words:
        return words[kind]
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
    if kind in bounds:
        limit = next(iter(ctx.values()), "?")
        return f"a number {bounds[kind]} {limit}"
    if kind == "too_short":
        return f"a list of at least {ctx.get('min_length')} entries"
    if kind == "too_long":
        return f"a list of at most {ctx.get('max_length')} entries"
    return msg.removeprefix("Input should be ")
