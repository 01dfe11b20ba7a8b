"""Scenario files (TOML): what to throw, the plant's perturbations and the controllers' setting."""

from __future__ import annotations

import dataclasses
import functools
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from t3kr_pin.errors import ScenarioError, ScenarioWarning, T3KRError
from t3kr_pin.experiments.kinds import RobotKind, kind_of, params_of
from t3kr_pin.experiments.perturbations import Perturbations
from t3kr_pin.params import IdentificationParams, PlantParams, T3KRParams
from t3kr_pin.robots import ROBOTS, RobotSpec
from t3kr_pin.t3kr.identified import identified_path

__all__ = ["Scenario", "load_scenario", "load_gains", "shipped_plan", "PAPER_SCENARIOS", "SHIPPED_SCENARIOS", "SHIPPED_GAINS",
           "SHIPPED_PLANS"]

#: The paper's two scenarios (shipped with the package).
PAPER_SCENARIOS = ("scenario1", "scenario2")
#: Every scenario shipped with the package, by name: the paper's, ``identification`` (scenario 1 on a true
#: robot whose masses and inertias differ from the nominal ones; the default of ``t3kr identify``) and
#: ``identification-9g`` (the same robot on scenario 2's 9 G cycle) and ``delta`` (the project's spatial Delta throwing
#: two objects: a robot other than the T3KR through the same commands).
SHIPPED_SCENARIOS = PAPER_SCENARIOS + ("identification", "identification-9g", "delta")
#: Gains shipped with the package, by name (``--gains NAME``): ``operating-point``, the gains of the chosen
#: frontier point (with ``--plan operating-point``), and ``erise+-robust``, the paper's ERISE+ law tuned for
#: the landing tail at 9 G (``t3kr tune scenario2 --objective cvar-landing``). Their origin is in each file.
SHIPPED_GAINS = ("operating-point", "erise+-robust")
#: The robot the shipped gains were tuned on (another robot is refused them).
SHIPPED_GAINS_ROBOT = "t3kr"
#: Plans shipped with the package, by name (``--plan NAME``): ``operating-point``, the chosen frontier point's
#: plan of the paper's picks and target.
SHIPPED_PLANS = ("operating-point",)


def shipped_plan(name: str):
    """The path of the shipped plan ``name`` (:data:`SHIPPED_PLANS`), or ``None`` if it is not one."""
    if name not in SHIPPED_PLANS:
        return None
    return Path(str(resources.files("t3kr_pin").joinpath("scenarios", "plans", f"{name}.json")))


@dataclass(frozen=True)
class Scenario:
    """A pick-and-throw experiment (SI units; positions in the base frame).

    Attributes:
        name, description: Labels.
        acceleration_g: Cap on ‖Ẍ‖ [G]; velocity: per-axis limit [m/s]; jerk_ramp_time: [s].
        home, picks, masses, target, dwell: The cycle (see :class:`t3kr_pin.trajectories.CycleSpec`).
        plant_model: ``"exact"`` or ``"codourey"``; plant: perturbations; seed: noise seed.
        controller_model: Dynamics model of the controllers: ``"codourey"`` (the paper's, with
            ``plant.arm_inertia_error`` on I_arm), ``"exact"`` (the nominal robot's, likewise) or
            ``"identified:PATH"`` (a ``t3kr identify`` model file, an absolute path once loaded; the
            I_arm error is not applied to it); gain_side: ``"motor"`` or ``"joint"``.
        inform_payload: Whether controllers are told the payload.
        gains: Per-controller gain overrides ``{name: {gain: value}}``.
        robot: The ``[robot]`` table: :class:`~t3kr_pin.params.T3KRParams` fields (SI units) in which the
            simulated, true robot differs from the nominal one the planner and the controllers use
            (``{}``: none); see :meth:`true_robot`.
        identification: The ``[identification]`` table: :class:`~t3kr_pin.params.IdentificationParams`
            fields for ``t3kr identify`` (``{}``: the defaults); see :meth:`identification_params`.
        montecarlo: The ``[montecarlo]`` table of a study's perturbations (validated; see
            :mod:`t3kr_pin.experiments.perturbations`), ``{}`` for the defaults.
        source: How errors name the file it came from (``"scenario file 'x.toml'"``; ``""`` for one
            built in code).
        robot_spec: Which robot (:class:`~t3kr_pin.robots.RobotSpec`; the T3KR by default); :meth:`load_robot`.
        releases: Release points [m], one per pick, of a robot other than the T3KR (whose release search
            places them); ``()`` for the T3KR. flight_time: Each object's flight from release to target [s] there.
        model_error, link_errors: A loaded chain's controllers' model error: every body's mass and inertia
            ``× (1 + model_error)``, or ``× (1 + link_errors[link])`` for the named links (the T3KR's is
            ``plant.arm_inertia_error`` on I_arm).
        derived: ``(key, value, reason)`` of every default this scenario's robot did not give and that was derived
            from it (printed by ``t3kr check``).
        drag_areas: Each object's drag area ``c_d A`` [m²] (``()``: flights in vacuum); :meth:`drags`.
        drag_error: The true drag's relative error on the known one (``0.2``: 20 % more drag than planned for): the
            simulated flights carry it, the plans do not (a Monte-Carlo perturbation).
        ballistic_window: Half-width [s] of the free-flight arc the tool follows around each release (a throw that
            the gripper's timing does not move; :class:`~t3kr_pin.trajectories.CycleSpec`); 0: the paper's release.
        release_lead: How long [s] before the planned release the gripper is commanded to open; by default the
            plant's mean ``release_delay`` (printed by ``t3kr check`` as derived).
        plan_model: The model the planners hold the torque limits on: ``"exact"`` (the nominal robot) or
            ``"identified:PATH"`` (the T3KR's ``t3kr identify`` model: plan on the robot you identified);
            :meth:`with_plan_model`.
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
    robot: dict = field(default_factory=dict)
    identification: dict = field(default_factory=dict)
    montecarlo: dict = field(default_factory=dict)
    source: str = field(default="", compare=False)
    robot_spec: RobotSpec = field(default_factory=RobotSpec)
    releases: tuple = ()
    flight_time: float = 0.3
    model_error: float = 0.0
    link_errors: dict = field(default_factory=dict)
    derived: tuple = field(default=(), compare=False)
    drag_areas: tuple = ()
    drag_error: float = 0.0
    ballistic_window: float = 0.0
    release_lead: float = 0.0
    plan_model: str = "exact"

    @property
    def kind(self) -> RobotKind:
        """The family of the scenario's robot (:mod:`~t3kr_pin.experiments.kinds`): what runs, plans and studies do for it."""
        return kind_of(self.robot_spec)

    def with_controller_model(self, name: str, base: str | Path | None = None) -> Scenario:
        """A copy whose controllers run model ``name``: the T3KR's ``"codourey"``, ``"exact"`` or ``"identified:PATH"``, another
        robot's ``"exact"`` or ``"identified:PATH"`` (its ``t3kr identify`` file); a relative ``PATH`` against ``base``
        (default the current folder), the file read and checked now.

        Raises:
            ScenarioError: a name the robot has no model of, or a missing, bad or other robot's model file.
        """
        valid = self.load_robot().controller_models
        if name not in valid and identified_path(name) is None:
            raise ScenarioError(f"{self.name}: controller model {name!r}; expected {', '.join(valid)} or identified:PATH (a "
                                "`t3kr identify` model.toml)")
        if identified_path(name) is not None:
            name = self._identified(name, base, "controller model")
        return self.replace(controller_model=name)

    def _identified(self, name: str, base, what: str) -> str:
        """``"identified:PATH"`` resolved against ``base`` (default the current folder) and checked to be this robot's."""
        base = Path.cwd() if base is None else Path(base)
        try:
            return self.kind.resolve_model(name, base, self.load_robot())
        except T3KRError as err:
            raise ScenarioError(f"{self.name}: {what} {name!r}: {err}") from None

    def with_plan_model(self, name: str, base: str | Path | None = None) -> Scenario:
        """A copy whose planners hold the torque limits on model ``name``: ``"exact"`` or ``"identified:PATH"`` (a relative
        ``PATH`` against ``base``, default the current folder; the file read and checked now).

        Raises:
            ScenarioError: another name, a missing or bad model file, or a robot whose planners take no identified
                model yet (any but the T3KR).
        """
        if name == "exact":
            return self.replace(plan_model=name)
        if identified_path(name) is None:
            raise ScenarioError(f"{self.name}: plan model {name!r}; expected exact or identified:PATH (a `t3kr identify` "
                                "model.toml)")
        if not self.kind.plans_identified:
            raise ScenarioError(f"{self.name}: plan model {name!r}: robot {self.robot_spec.name!r}'s planners hold its "
                                "exact model only (not yet an identified one)")
        return self.replace(plan_model=self._identified(name, base, "plan model"))

    def perturbations(self, where: str | None = None) -> Perturbations:
        """The ``[montecarlo]`` table's distributions (:mod:`~t3kr_pin.experiments.perturbations`): the T3KR's defaults, or
        for another robot those derived from this scenario (:func:`~t3kr_pin.experiments.perturbations.chain_defaults`).
        ``where`` names the scenario in errors (default its name)."""
        return Perturbations.parse(self.montecarlo, where or self.name, self.kind.perturbation_defaults(self))

    def throw_task(self):
        """The cycle of a robot other than the T3KR as a :class:`~t3kr_pin.trajectories.ThrowTask`: its picks,
        releases, target, masses and flight time; per-axis caps ``velocity`` [m/s], ``acceleration_g`` × 9.81 m/s²
        and that over ``jerk_ramp_time`` for the jerk (the T3KR's acceleration cap is on ‖Ẍ‖; ruckig's are per axis).

        Raises:
            ScenarioError: the scenario's robot is the T3KR (its cycle is a :class:`~t3kr_pin.trajectories.CycleSpec`).
        """
        return self.kind.throw_task(self)

    def drags(self, true: bool = False) -> tuple[float, ...]:
        """Each object's quadratic drag per unit mass ``k = ρ c_d A / (2 m)`` [1/m] (``a = g − k |v| v``;
        :func:`~t3kr_pin.trajectories.ballistic.drag_per_mass`): the known drag the plans fly, or with ``true`` the
        simulated flights' (times ``1 + drag_error``). Zeros without ``drag_areas``."""
        from t3kr_pin.trajectories.ballistic import drag_per_mass

        if not self.drag_areas:
            return tuple(0.0 for _ in self.masses)
        scale = 1.0 + (self.drag_error if true else 0.0)
        return tuple(scale * drag_per_mass(a, m) for a, m in zip(self.drag_areas, self.masses))

    def load_robot(self):
        """The scenario's nominal robot (:class:`~t3kr_pin.interfaces.Robot`), loaded once per process; the T3KR
        is :class:`~t3kr_pin.t3kr.robot.T3KR` of :class:`T3KRParams`."""
        return self.robot_spec.load()

    def true_robot(self, params: T3KRParams | None = None) -> T3KRParams:
        """The simulated robot: ``params`` (default :class:`T3KRParams`, the nominal robot the planner and
        the controllers know) with the ``[robot]`` table's fields in its place."""
        return dataclasses.replace(params or T3KRParams(), **self.robot) if self.robot else (params or T3KRParams())

    def identification_params(self) -> IdentificationParams:
        """How ``t3kr identify`` excites and processes: the defaults with the ``[identification]`` table's fields."""
        return IdentificationParams(**self.identification)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (``plant`` fields may be given as ``plant={...}``)."""
        plant = changes.pop("plant", None)
        out = dataclasses.replace(self, **changes)
        if isinstance(plant, dict):
            out = dataclasses.replace(out, plant=dataclasses.replace(out.plant, **plant))
        elif plant is not None:
            out = dataclasses.replace(out, plant=plant)
        return out


def load_scenario(source: str | Path) -> Scenario:
    """Load a scenario: ``source`` is a TOML file path, or a shipped one's name (``"scenario1"``, ``"scenario2"``).

    The whole file is checked before anything runs (:mod:`t3kr_pin.experiments.schema`: every
    key's type, finiteness and range; then the plant's ranges and every gain table, also of
    controllers that will not run).

    Raises:
        ScenarioError: missing or unreadable file, malformed TOML, or an offending key (one line
            naming the file, the key, its value and what was expected).
    """
    from pydantic import ValidationError

    from t3kr_pin.experiments.schema import ScenarioFile, format_error

    text, where = _read(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: malformed TOML: {err}") from None
    try:
        f = ScenarioFile.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(format_error(err, where)) from None
    m = f.motion
    spec = _robot_spec(f.robot, source, where)
    kind = kind_of(spec)
    plant_params, robot, robot_value, derived = kind.read_tables(f, spec, where)
    identification, ip = params_of(f.identification, IdentificationParams, "identification", where)
    _check_identification_controller(ip.controller, where)
    _check_gains(f.gains, where, robot_value)
    controller_model = _controller_model(kind.default_controller_model(f), source, where, kind, robot_value)
    if m.release_lead is None and plant_params.release_delay > 0:
        derived = (*derived, ("motion.release_lead", plant_params.release_delay, "the gripper's mean delay, plant.release_delay: "
                              "the object leaves at the planned instant on average"))
    out = Scenario(
        name=f.name if f.name is not None else Path(str(source)).stem,
        description=f.description,
        acceleration_g=m.acceleration_g,
        velocity=m.velocity,
        jerk_ramp_time=m.jerk_ramp_time,
        home=tuple(m.home),
        picks=tuple(tuple(p) for p in m.picks),
        masses=tuple(m.masses),
        target=tuple(m.target),
        dwell=m.dwell,
        plant_model=f.plant.model,
        plant=plant_params,
        seed=f.plant.seed,
        controller_model=controller_model,
        gain_side=f.controllers.gain_side,
        inform_payload=f.controllers.inform_payload,
        gains={k: dict(v) for k, v in f.gains.items()},
        robot=robot,
        identification=identification,
        montecarlo={k: dict(v) for k, v in f.montecarlo.items()},
        source=where,
        robot_spec=spec,
        releases=() if m.releases is None else tuple(tuple(p) for p in m.releases),
        flight_time=m.flight_time,
        drag_areas=() if m.drag_areas is None else tuple(m.drag_areas),
        ballistic_window=m.ballistic_window,
        release_lead=m.release_lead if m.release_lead is not None else plant_params.release_delay,
        model_error=f.robot.model_error or 0.0,
        link_errors=dict(f.robot.link_errors or {}),
        derived=derived,
    )
    out.perturbations(where)  # refuses a bad distribution or range now, not in a study
    kind.check(out, robot_value, where)
    if any(out.drags()) and not kind.plans_drag:
        warnings.warn(f"{where}: motion.drag_areas: the {kind.name} release search plans drag-free throws (the S-curve's and "
                      "toppra's); the landings fly with the drag, so each lands short by what the drag costs. CasADi's "
                      "free-path cycle (t3kr plan --method casadi) lands them against it", ScenarioWarning, stacklevel=2)
    return out


def _robot_spec(table, source, where: str) -> RobotSpec:
    """The ``[robot]`` table's robot, its paths resolved against the scenario file's folder."""
    from t3kr_pin.experiments.schema import ROBOT_KEYS

    given = {k: getattr(table, k) for k in ROBOT_KEYS if getattr(table, k) is not None}
    name, urdf, yaml = given.get("name"), given.get("urdf"), given.get("yaml")
    if urdf is None and yaml is not None:
        raise ScenarioError(f"{where}: robot.yaml = {yaml!r} without robot.urdf; a loaded robot needs both files")
    if urdf is None and name is None:
        name = "t3kr"
    if urdf is None and name not in ROBOTS:
        raise ScenarioError(f"{where}: robot.name = {name!r} names no robot; expected one of {list(ROBOTS)}, or robot.urdf "
                            "and robot.yaml (paths relative to the scenario file)")
    if urdf is not None and yaml is None:
        raise ScenarioError(f"{where}: robot.urdf = {urdf!r} needs robot.yaml, its loop-closure file")
    if name == "t3kr" and urdf is None:
        extra = sorted(set(given) - {"name"})
        if extra:
            raise ScenarioError(f"{where}: robot.{extra[0]} is not for the T3KR (its tool, limits and model error come from "
                                f"T3KRParams and plant.arm_inertia_error); it is for robots other than the T3KR")
        return RobotSpec()
    others = sorted(k for k, v in table.model_dump().items() if v is not None and k not in ROBOT_KEYS)
    if others:
        raise ScenarioError(f"{where}: robot.{others[0]} is a T3KRParams field: it changes the T3KR only, and this scenario's "
                            f"robot is {name or urdf!r}; its keys: {[k for k in ROBOT_KEYS if k != 'name' or urdf is None]}")
    shipped = isinstance(source, str) and source in SHIPPED_SCENARIOS
    base = Path(str(resources.files("t3kr_pin").joinpath("scenarios"))) if shipped else Path(source).resolve().parent
    if urdf is not None:
        paths = []
        for key, value in (("urdf", urdf), ("yaml", yaml)):
            path = (base / value).resolve()
            if not path.is_file():
                raise ScenarioError(f"{where}: robot.{key} = {value!r}: no file {path}")
            paths.append(str(path))
        urdf, yaml = paths
        name = name or (Path(urdf).parent.name if Path(urdf).stem == "robot" else Path(urdf).stem)
    return RobotSpec(name, urdf, yaml, given.get("tool_frame"), given.get("torque_limit"))


def _controller_model(name: str, source, where: str, kind: RobotKind, robot=None) -> str:
    """The controllers' model name, an ``identified:PATH`` resolved against the scenario file's folder and read once
    (a model file of the scenario's robot ``robot``, of its family ``kind``)."""
    if identified_path(name) is None:
        return name
    shipped = isinstance(source, str) and source in SHIPPED_SCENARIOS
    base = Path.cwd() if shipped else Path(source).resolve().parent
    try:
        return kind.resolve_model(name, base, robot)
    except T3KRError as err:
        raise ScenarioError(f"{where}: controllers.model = {name!r}: {err}") from None


@functools.lru_cache(maxsize=1)
def _gain_check_model():
    """A dynamics model to build model-based controllers with, only to check their gains."""
    from t3kr_pin.t3kr.robot import T3KR

    return T3KR.load().dynamics("codourey")


def _check_identification_controller(name: str, where: str) -> None:
    from t3kr_pin.control import CONTROLLERS

    if name not in CONTROLLERS:
        raise ScenarioError(f"{where}: identification.controller = {name!r} names no controller; valid: {sorted(CONTROLLERS)}")


def _check_gains(gains: dict, where: str, robot=None) -> None:
    """Build every controller of ``gains`` once (on ``robot``, default the T3KR): unknown names and bad values
    fail here, before any run."""
    from t3kr_pin.control import CONTROLLERS, make_controller

    for name, table in gains.items():
        if name not in CONTROLLERS:
            raise ScenarioError(f"{where}: gains.{name} names no controller; valid: {sorted(CONTROLLERS)}")
        try:  # the model gives every law its joint count, and the model-based ones their model
            make_controller(name, _gain_check_model() if robot is None else robot, **table)
        except T3KRError as err:
            raise ScenarioError(f"{where}: [gains.{name}]: {err}") from None


def load_gains(source: str | Path, robot=None) -> dict:
    """``{controller: {gain: value}}`` from ``source``: a TOML file of ``[gains.NAME]`` tables (e.g. a tuning's
    ``gains.toml``), or the name of shipped gains (:data:`SHIPPED_GAINS`).

    ``robot``: the :class:`~t3kr_pin.interfaces.Robot` the gains are checked on (default the T3KR).

    Raises:
        ScenarioError: unreadable file, malformed TOML, other keys, or a bad gain (checked as in a scenario).
    """
    from pydantic import ValidationError

    from t3kr_pin.experiments.schema import ScenarioFile, format_error

    text, where = _read(source, "gains file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{where}: malformed TOML: {err}") from None
    if set(data) - {"gains"}:
        raise ScenarioError(f"{where}: holds {sorted(set(data) - {'gains'})}; expected only [gains.NAME] tables")
    try:
        f = ScenarioFile.model_validate({"gains": data.get("gains", {})})
    except ValidationError as err:
        raise ScenarioError(format_error(err, where)) from None
    _check_gains(f.gains, where, robot)
    return {k: dict(v) for k, v in f.gains.items()}


def _read(source: str | Path, what: str = "scenario file") -> tuple[str, str]:
    if isinstance(source, str) and what == "gains file" and source in SHIPPED_GAINS:
        ref = resources.files("t3kr_pin").joinpath("scenarios", "gains", f"{source}.toml")
        return ref.read_text(), f"gains '{source}' (shipped)"
    if isinstance(source, str) and source in SHIPPED_SCENARIOS:
        ref = resources.files("t3kr_pin").joinpath("scenarios", f"{source}.toml")
        return ref.read_text(), f"scenario '{source}' (shipped)"
    path = Path(source)
    try:
        return path.read_text(encoding="utf-8"), f"{what} '{path}'"
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{what} '{path}' is not UTF-8 text (byte {err.start}: {err.reason}); save it as UTF-8") from None
    except IsADirectoryError:
        raise ScenarioError(f"{what} '{path}' is a directory; expected a TOML file") from None
    except FileNotFoundError:
        raise ScenarioError(
            f"{what} '{path}' does not exist" + (f" (shipped scenarios: {list(SHIPPED_SCENARIOS)})" if what == "scenario file" else
                                                 f" (shipped gains: {list(SHIPPED_GAINS)})" if what == "gains file" else "")
        ) from None
    except OSError as err:
        raise ScenarioError(f"{what} '{path}' cannot be read: {err}") from None
