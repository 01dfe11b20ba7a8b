"""How the experiments plan, simulate and control each family of robots: one class per family, chosen once.

A scenario's robot is either the T3KR (its closed forms, :class:`~t3kr_pin.params.T3KRParams` and the overrides of
its ``[robot]`` table, the paper's Codourey model and Table 2 gains, the release search, the zero-order-hold
reference) or a loaded closed chain (its files, its exact compiled model with a per-body model error, gains scaled to
it, a :class:`~t3kr_pin.trajectories.ThrowTask`). Everything a run, a plan file, a study or a command does
differently for the two lives here, as the methods of :class:`RobotKind`; the rest of the package calls
``scenario.kind`` and never asks which robot it has. :func:`kind_of` is the one place that looks at the robot's
spec. A new family is a subclass and one line of :func:`kind_of`.
"""

from __future__ import annotations

import dataclasses
import warnings
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from t3kr_pin.chain.identified import cached_identified_chain_model, load_identified_chain_model
from t3kr_pin.control import CONTROLLERS, controller_class, make_controller, scaled_gains
from t3kr_pin.errors import PlanningError, ScenarioError, T3KRError
from t3kr_pin.experiments.perturbations import chain_defaults
from t3kr_pin.params import FeedbackBudget, PlantParams, T3KRParams
from t3kr_pin.robots import RobotSpec, plant_defaults
from t3kr_pin.sim import Plant, zoh_consistent
from t3kr_pin.t3kr.identified import IDENTIFIED_PREFIX, cached_identified_model, identified_path, resolve_identified
from t3kr_pin.t3kr.robot import T3KR
from t3kr_pin.trajectories import (
    CycleSpec,
    Limits,
    OptimalCyclePlan,
    RobotOptimalCyclePlan,
    RobotTimeOptimalPlan,
    ThrowTask,
    TimeOptimalPlan,
    plan_cycle,
    plan_robot_cycle,
)
from t3kr_pin.trajectories.planners import PLANNERS

__all__ = ["RobotKind", "T3KRKind", "ChainKind", "kind_of", "STANDARD_GRAVITY", "chain_torques", "reference_peak_torque",
           "method_of", "resolve_chain_model", "params_of"]

#: One G [m/s²] (the unit of ``motion.acceleration_g``: the standard gravity, whatever the robot's own).
STANDARD_GRAVITY = 9.81


class RobotKind(ABC):
    """What the experiments do differently for one family of robots (see the module docstring).

    Attributes:
        name: The family's name (``"t3kr"``, ``"chain"``).
        references: The reference kinds a plan of this family can hand the controllers
            (:data:`~t3kr_pin.experiments.planning.REFERENCES`).
    """

    name: str = "robot"
    references: tuple[str, ...] = ("sampled",)
    #: Whether the family's cycle plans each throw against its object's known drag (``motion.drag_areas``).
    plans_drag: bool = False
    #: Whether its planners can hold the torque limits on an identified model (``Scenario.with_plan_model``).
    plans_identified: bool = False

    # ---- the scenario file ----------------------------------------------------------------------
    @abstractmethod
    def read_tables(self, f, spec: RobotSpec, where: str) -> tuple:
        """``(plant, robot_overrides, robot, derived)`` of a validated scenario file ``f``: the plant's
        :class:`~t3kr_pin.params.PlantParams`, the ``[robot]`` table's T3KRParams overrides (a dict), the loaded
        :class:`~t3kr_pin.interfaces.Robot` whose gains and model files are checked on (``None``: the T3KR's default
        check model) and the plant defaults derived from the robot (``(field, value, reason)`` each)."""

    @abstractmethod
    def default_controller_model(self, f) -> str:
        """The controllers' model when the file names none."""

    def check(self, scenario, robot, where: str) -> None:
        """Checks of the whole scenario once it is built (none by default)."""

    @abstractmethod
    def resolve_model(self, name: str, base, robot) -> str:
        """``"identified:PATH"`` with ``PATH`` absolute against the folder ``base``, the file read and checked to be this
        robot's (``robot`` the loaded one, or ``None``)."""

    @abstractmethod
    def perturbation_defaults(self, scenario) -> dict | None:
        """The Monte-Carlo distributions a ``[montecarlo]`` table does not give (``None``: the T3KR's
        :data:`~t3kr_pin.experiments.perturbations.PERTURBATIONS`)."""

    @abstractmethod
    def throw_task(self, scenario) -> ThrowTask:
        """The scenario's cycle as a :class:`~t3kr_pin.trajectories.ThrowTask`, or a :class:`ScenarioError` saying why not."""

    # ---- runs -----------------------------------------------------------------------------------
    def cycle(self, scenario, params: T3KRParams | None):
        """:meth:`plan_cycle`, its errors naming the scenario's file (a pick outside the workspace, a target too far)."""
        try:
            return self.plan_cycle(scenario, params)
        except T3KRError as err:
            if scenario.source and not str(err).startswith(scenario.source):
                err.args = (f"{scenario.source}: {err}",) + err.args[1:]
            raise

    @abstractmethod
    def plan_cycle(self, scenario, params: T3KRParams | None):
        """``(plan, reference)`` of the scenario's S-curve cycle, events on the control grid."""

    @abstractmethod
    def plant(self, scenario, params: T3KRParams | None) -> Plant:
        """The simulated robot with the scenario's perturbations."""

    @abstractmethod
    def controller(self, scenario, name: str, params: T3KRParams | None):
        """Controller ``name`` as the scenario sets it up for this robot."""

    @abstractmethod
    def controller_dynamics(self, scenario, params: T3KRParams | None):
        """The model-based controllers' dynamics model."""

    @abstractmethod
    def gravity(self, scenario, params: T3KRParams | None) -> float:
        """Gravity [m/s²] the thrown objects fly under."""

    @abstractmethod
    def plant_label(self, scenario, result) -> str:
        """How a run's record names the plant model it ran."""

    # ---- plans ----------------------------------------------------------------------------------
    @abstractmethod
    def plan(self, scenario, method: str, limits: str, budget: FeedbackBudget, reference: str, params):
        """``(plan, reference)`` of ``method`` under ``limits`` (checked by ``plan_with`` first), the torque within the
        budget's reserve."""

    @abstractmethod
    def plan_torques(self, scenario, plan, ref, params, budget: FeedbackBudget) -> tuple:
        """``(tau, gear_ratio, limits_used)`` of a plan file: joint torques (n, dof) [N·m] by the exact model at the
        samples, the gear ratio, and every limit the planner held by name with its unit."""

    @abstractmethod
    def plan_file_robot(self, scenario) -> dict | None:
        """The ``robot`` entry of this scenario's plan files (``None``: none, the T3KR's)."""

    @abstractmethod
    def controller_export(self, scenario, name: str) -> dict:
        """What ``t3kr export-controller`` bakes into the C library: ``controller`` (built as runs build it),
        ``gear_ratio``, ``joint_torque_limit`` [N·m], ``pose_guess`` (the closure's first guess, or ``None``),
        ``start_angles`` [rad] (where the cycle starts) and ``provenance`` (the model error's settings)."""

    # ---- studies --------------------------------------------------------------------------------
    @abstractmethod
    def study_key(self, scenario) -> dict:
        """What a Monte-Carlo study's identity adds for this robot (a resume must match it)."""

    @abstractmethod
    def without_model_error(self, scenario):
        """``scenario`` with no error on its controllers' model parameters (the landing budget's "model error off"; an
        identified model becomes the exact one; a true robot that differs from the nominal in ``[robot]`` still does)."""

    @abstractmethod
    def without_model_structure(self, scenario):
        """``scenario`` with its controllers on the exact model's structure, or ``None`` if they are already."""

    @abstractmethod
    def frontier_space(self, scenario, space: dict, releases: tuple) -> tuple[dict, tuple]:
        """``(plan space, release bounds)`` the frontier searches, from the T3KR's ``space`` and ``releases``."""


# ---------------------------------------------------------------------------------------------------------------
class T3KRKind(RobotKind):
    """The T3KR: T3KRParams, its closed forms, the paper's models and gains."""

    name = "t3kr"
    references = ("sampled", "zoh")
    plans_identified = True

    def read_tables(self, f, spec, where):
        from t3kr_pin.experiments.schema import ROBOT_KEYS

        _, plant = params_of(f.plant, PlantParams, "plant", where, skip=("model", "seed"))
        robot, _ = params_of(f.robot, T3KRParams, "robot", where, skip=ROBOT_KEYS)
        if f.motion.releases is not None:
            raise ScenarioError(f"{where}: motion.releases is for robots other than the T3KR, whose release search places "
                                "each release (remove it, or name another robot in [robot])")
        return plant, robot, None, ()

    def default_controller_model(self, f):
        return f.controllers.model

    def resolve_model(self, name, base, robot):
        return resolve_identified(name, base)

    def perturbation_defaults(self, scenario):
        return None

    def throw_task(self, scenario):
        raise ScenarioError(f"{scenario.name}: the T3KR's cycle is planned by plan_cycle (its release search), not a ThrowTask")

    def plan_cycle(self, scenario, params):
        robot = T3KR.from_params(params or T3KRParams())
        spec = CycleSpec(home=scenario.home, picks=scenario.picks, masses=scenario.masses, target=scenario.target,
                         limits=Limits.at(scenario.acceleration_g, scenario.velocity, scenario.jerk_ramp_time),
                         dwell=scenario.dwell, ballistic_window=scenario.ballistic_window, release_lead=scenario.release_lead,
                         drags=tuple(scenario.drags()) if any(scenario.drags()) else ())
        T = scenario.plant.control_period
        plan = plan_cycle(robot.kinematics, spec, time_step=T)
        return plan, plan.sample(T)

    def plant(self, scenario, params):
        return Plant.of(scenario.true_robot(params or T3KRParams()), scenario.plant, scenario.plant_model)

    def controller(self, scenario, name, params):
        params = params or T3KRParams()
        gains = dict(scenario.gains.get(name, {}))
        cls = CONTROLLERS.get(name)
        if cls is not None and "feedback_scale" not in gains and any(s.name == "feedback_scale" for s in cls.GAINS):
            gains["feedback_scale"] = params.gear_ratio if scenario.gain_side == "motor" else 1.0
        model = self.controller_dynamics(scenario, params) if cls is not None and cls.model_based else None
        return make_controller(name, model, dof=T3KR.DOF, **gains)

    def controller_dynamics(self, scenario, params):
        params = params or T3KRParams()
        name = scenario.controller_model
        path = identified_path(name)
        if path is not None:
            return cached_identified_model(path).dynamics(params)
        backend = "closed_form" if name == "exact" else "pinocchio"
        return T3KR.from_params(params).dynamics(name, arm_inertia_error=scenario.plant.arm_inertia_error, backend=backend)

    def gravity(self, scenario, params):
        return float((params or T3KRParams()).gravity)

    def plant_label(self, scenario, result):
        return result.plant_model

    def plan(self, scenario, method, limits, budget, reference, params):
        params = params or T3KRParams()
        plan, ref = self.cycle(scenario, params)
        robot = T3KR.from_params(params)
        dyn = self.plan_dynamics(scenario, params)
        if method != "scurve":
            caps = plan.spec.limits if limits != "torque" else None
            T = scenario.plant.control_period
            plan = PLANNERS[method].plan_t3kr(plan, robot, dyn, caps, limits, T, budget)
            ref = plan.sample(T)
        peak = reference_peak_torque(plan, dyn)
        reserved = params.joint_torque_limit * (1.0 - budget.torque_reserve)
        if peak > reserved * (1.0 + 1e-3):  # the planners check on their own grids: 0.1 % for another grid's instants
            raise PlanningError(
                f"{scenario.name}: the {method} plan needs {peak / params.gear_ratio:.3f} N m at the motor, over the "
                f"{reserved / params.gear_ratio:.3f} N m left by a torque reserve of {budget.torque_reserve:g} (limit "
                f"{params.motor_torque_limit} N m)" + ("; lower the acceleration cap or the reserve" if method == "scurve" else "")
            )
        if reference == "zoh":
            ref = zoh_consistent(ref, Plant.of(params, scenario.plant.nominal()))
        return plan, ref

    def plan_dynamics(self, scenario, params):
        """The model the planners hold the torque limits on: the nominal robot's closed form, or the identified one
        (``scenario.plan_model``) on the nominal geometry."""
        path = identified_path(scenario.plan_model)
        params = params or T3KRParams()
        if path is not None:
            return cached_identified_model(path).dynamics(params)
        return T3KR.from_params(params).dynamics("exact", backend="closed_form")

    def plan_torques(self, scenario, plan, ref, params, budget):
        params = params or T3KRParams()
        robot = T3KR.from_params(params)
        dyn = self.plan_dynamics(scenario, params)
        tau = np.empty_like(ref.q)
        for m in np.unique(ref.payload):
            sel = ref.payload == m
            tau[sel] = dyn.with_payload(m).inverse_dynamics(ref.q[sel], ref.qd[sel], ref.qdd[sel], ref.X[sel])
        used = dict(plan.limits)
        used.update(torque_reserve=budget.torque_reserve, jerk_cap_per_axis_m_s3=budget.jerk_cap,
                    release_acceleration_per_axis_m_s2=budget.release_acceleration)
        if method_of(plan) == "toppra" and budget.release_acceleration is not None:
            used["release_window_s"] = budget.release_window
        lo, hi = robot.kinematics.workspace_box()
        used.update(release_box_lower_m=lo[:3].tolist(), release_box_upper_m=hi[:3].tolist(), dwell_s=scenario.dwell)
        if scenario.plan_model != "exact":  # the torques above and the limits held are the identified robot's
            used["plan_model"] = scenario.plan_model
        return tau, params.gear_ratio, used

    def plan_file_robot(self, scenario):
        return None

    def controller_export(self, scenario, name):
        params = T3KRParams()
        home = np.array([*scenario.home, 0.0])  # the cycle starts and ends there (x, y, z [m], psi [rad])
        return {"controller": self.controller(scenario, name, params), "gear_ratio": params.gear_ratio,
                "joint_torque_limit": params.joint_torque_limit, "pose_guess": home,
                "start_angles": T3KR.from_params(params).kinematics.inverse_kinematics(home),
                "provenance": {"arm_inertia_error": scenario.plant.arm_inertia_error, "gain_side": scenario.gain_side}}

    def study_key(self, scenario):
        path = identified_path(scenario.controller_model)
        key = {"drag_areas": list(scenario.drag_areas)} if scenario.drag_areas else {}
        return key if path is None else {**key, "controller_constants": cached_identified_model(path).constants}

    def without_model_error(self, scenario):
        mc = {**scenario.montecarlo, "arm_inertia_error": {"fixed": 0.0}}
        model = "exact" if identified_path(scenario.controller_model) is not None else scenario.controller_model
        return scenario.replace(controller_model=model, plant={"arm_inertia_error": 0.0}, montecarlo=mc)

    def without_model_structure(self, scenario):
        # the paper's Codourey model lumps the forearms and the nacelle; the exact one is the closed chain's
        return scenario.replace(controller_model="exact") if scenario.controller_model == "codourey" else None

    def frontier_space(self, scenario, space, releases):
        return space, releases


# ---------------------------------------------------------------------------------------------------------------
class ChainKind(RobotKind):
    """A loaded closed chain: its files, its exact compiled model, gains and defaults derived from it."""

    name = "chain"
    plans_drag = True

    def read_tables(self, f, spec, where):
        robot = _load_robot(spec, where)
        given_plant = {k for k, v in f.plant.model_dump().items() if v is not None}
        _check_chain_tables(f, given_plant, where)
        fields = plant_defaults(robot, params_of(f.plant, PlantParams, "plant", where, skip=("model", "seed"))[1])
        derived = tuple((k, v, why) for k, (v, why) in fields.items() if k not in given_plant)
        base = {k: v for k, (v, _) in fields.items()}
        given = {k: v for k, v in f.plant.model_dump().items() if v is not None and k not in ("model", "seed")}
        try:
            plant = PlantParams(**{**base, **given})
        except T3KRError as err:
            raise ScenarioError(f"{where}: [plant]: {err}") from None
        return plant, {}, robot, derived

    def default_controller_model(self, f):
        return f.controllers.model if "model" in f.controllers.model_fields_set else "exact"

    def check(self, scenario, robot, where):
        try:
            robot.dynamics_with_error(scenario.model_error, scenario.link_errors)
        except T3KRError as err:
            raise ScenarioError(f"{where}: [robot]: {err}") from None

    def resolve_model(self, name, base, robot):
        return resolve_chain_model(name, base, robot)

    def perturbation_defaults(self, scenario):
        return chain_defaults(scenario.plant, scenario.masses)

    def throw_task(self, scenario):
        a = scenario.acceleration_g * STANDARD_GRAVITY
        return ThrowTask(scenario.picks, scenario.releases, scenario.target, scenario.masses, scenario.flight_time,
                         scenario.velocity, a, a / scenario.jerk_ramp_time, scenario.dwell, scenario.load_robot().gravity,
                         scenario.drags(), scenario.ballistic_window, scenario.release_lead)

    def plan_cycle(self, scenario, params):
        if params is not None:
            raise ScenarioError(f"{scenario.name}: T3KRParams given for robot {scenario.robot_spec.name!r}")
        T = scenario.plant.control_period
        plan = plan_robot_cycle(scenario.load_robot(), self.throw_task(scenario), time_step=T)
        return plan, plan.sample(T)

    def plant(self, scenario, params):
        return Plant.of(scenario.load_robot(), scenario.plant)

    def controller(self, scenario, name, params):
        robot = scenario.load_robot()
        gains = {**scaled_gains(name, robot), **dict(scenario.gains.get(name, {}))}
        if controller_class(name).model_based:
            return make_controller(name, self.controller_dynamics(scenario, params), **gains)
        return make_controller(name, dof=robot.dof, **gains)

    def controller_dynamics(self, scenario, params):
        path = identified_path(scenario.controller_model)
        if path is not None:  # the identified inertias as they are, like the T3KR's identified model
            return cached_identified_chain_model(path).dynamics(scenario.load_robot())
        return scenario.load_robot().dynamics_with_error(scenario.model_error, scenario.link_errors)

    def gravity(self, scenario, params):
        return float(scenario.load_robot().gravity)

    def plant_label(self, scenario, result):
        return f"exact {scenario.robot_spec.name}"

    def plan(self, scenario, method, limits, budget, reference, params):
        robot = scenario.load_robot()
        if params is not None:
            raise ScenarioError(f"{scenario.name}: T3KRParams given for robot {robot.name!r}")
        if reference not in self.references:
            raise PlanningError(f"{scenario.name}: reference {reference!r} is solved on the T3KR's plant only; robot "
                                f"{robot.name!r} takes 'sampled'")
        if method == "scurve" and budget.release_acceleration is not None:
            raise PlanningError(f"{scenario.name}: a release acceleration bound is for toppra and CasADi; robot {robot.name!r}'s "
                                "S-curve releases at zero tool acceleration already")
        cycle, _ = self.cycle(scenario, None)
        try:
            plan = PLANNERS[method].plan_robot(cycle, robot, limits, budget)
        except PlanningError as err:
            raise PlanningError(f"{scenario.name}: {err}") from None
        ref = plan.sample()
        peak = float(np.abs(chain_torques(robot, ref)).max())
        limit = robot.limits.joint_torque
        reserved = limit * (1.0 - budget.torque_reserve)
        if peak > reserved * (1.0 + 1e-3):
            raise PlanningError(
                f"{scenario.name}: the {method} plan needs {peak:.4g} N m at a joint of {robot.name}, over the {reserved:.4g} N m "
                f"left by a torque reserve of {budget.torque_reserve:g} (limit {limit:.4g} N m); lower the acceleration cap or "
                "the reserve"
            )
        return plan, ref

    def plan_torques(self, scenario, plan, ref, params, budget):
        robot = scenario.load_robot()
        used = {**plan.limits, "torque_reserve": budget.torque_reserve, "jerk_cap_per_axis_m_s3": budget.jerk_cap,
                "dwell_s": scenario.dwell, "flight_time_s": scenario.flight_time}
        return chain_torques(robot, ref), robot.limits.gear_ratio, used

    def plan_file_robot(self, scenario):
        return dataclasses.asdict(scenario.robot_spec)

    def controller_export(self, scenario, name):
        robot = scenario.load_robot()  # its closure starts at its home, where its cycle starts
        return {"controller": self.controller(scenario, name, None), "gear_ratio": robot.limits.gear_ratio,
                "joint_torque_limit": robot.limits.joint_torque, "pose_guess": None, "start_angles": robot.home,
                "provenance": {"model_error": scenario.model_error, "link_errors": dict(scenario.link_errors)}}

    def study_key(self, scenario):
        key = {"robot_spec": dataclasses.asdict(scenario.robot_spec), "releases": [list(p) for p in scenario.releases],
               "flight_time": scenario.flight_time, "model_error": [scenario.model_error, scenario.link_errors],
               **({"drag_areas": list(scenario.drag_areas)} if scenario.drag_areas else {})}
        path = identified_path(scenario.controller_model)
        if path is not None:
            m = cached_identified_chain_model(path)
            key.update(controller_bodies={k: list(v) for k, v in m.bodies.items()},
                       controller_motors={k: list(v) for k, v in m.motors.items()})
        return key

    def without_model_error(self, scenario):
        mc = {**scenario.montecarlo, "model_error": {"fixed": 0.0}}
        return scenario.replace(controller_model="exact", model_error=0.0, link_errors={}, montecarlo=mc)

    def without_model_structure(self, scenario):
        return None  # its controllers' model is the chain's own

    def frontier_space(self, scenario, space, releases):
        # nothing of the T3KR's 6-14 G applies: half to twice the scenario's cap, in eighths of it; no release bound
        # (its S-curve releases at zero acceleration)
        a = float(scenario.acceleration_g)
        return {**space, "acceleration_g": (0.5 * a, 2.0 * a, a / 8.0)}, (0.0,)


_T3KR, _CHAIN = T3KRKind(), ChainKind()


def kind_of(spec: RobotSpec) -> RobotKind:
    """The family of the robot ``spec`` names: the one place the experiments look at which robot they have."""
    return _T3KR if spec.is_t3kr else _CHAIN


# ---- helpers the families share ------------------------------------------------------------------------------
def chain_torques(robot, ref) -> np.ndarray:
    """Joint torques (n, dof) [N·m] of ``robot``'s exact model along ``ref`` (each sample with its payload)."""
    tau = np.empty_like(ref.q)
    models = {}
    for k in range(len(ref.t)):
        m = float(ref.payload[k])
        dyn = models.get(m) or models.setdefault(m, robot.dynamics("exact", payload=m))
        tau[k] = dyn.inverse_dynamics(ref.q[k], ref.qd[k], ref.qdd[k])
    return tau


def reference_peak_torque(plan, dynamics, step: float = 2e-5) -> float:
    """Largest |joint torque| [N·m] of ``plan`` sampled every ``step`` [s], each sample with its payload, by ``dynamics``."""
    ref = plan.sample(step)
    peak = 0.0
    for m in np.unique(ref.payload):
        sel = ref.payload == m
        tau = dynamics.with_payload(float(m)).inverse_dynamics(ref.q[sel], ref.qd[sel], ref.qdd[sel], ref.X[sel])
        peak = max(peak, float(np.abs(tau).max()))
    return peak


def method_of(plan) -> str:
    """The registry name of the planner that made ``plan`` (by its type)."""
    if isinstance(plan, (OptimalCyclePlan, RobotOptimalCyclePlan)):
        return "casadi"
    return "toppra" if isinstance(plan, (TimeOptimalPlan, RobotTimeOptimalPlan)) else "scurve"


def resolve_chain_model(name: str, base, robot) -> str:
    """``"identified:PATH"`` of a chain's model file (``t3kr identify`` on a loaded chain), ``PATH`` made absolute
    against the folder ``base``, the file read and checked to fit ``robot``.

    Raises:
        ModelFileError: the file is missing or bad, or it is another robot's.
    """
    path = (Path(base) / identified_path(name).expanduser()).resolve()
    load_identified_chain_model(path).dynamics(robot)
    return IDENTIFIED_PREFIX + str(path)


def params_of(table, params_cls, section: str, where: str, skip=()):
    """``(fields given, params_cls(**fields))`` of a validated table; a value out of range names the file and the table."""
    given = {k: v for k, v in table.model_dump().items() if v is not None and k not in skip}
    try:
        return given, params_cls(**given)
    except T3KRError as err:
        raise ScenarioError(f"{where}: [{section}]: {err}") from None


def _load_robot(spec: RobotSpec, where: str):
    """The scenario's robot, its loader's warnings shown here (once per process, where the files are checked)."""
    try:
        robot = spec.load()
    except T3KRError as err:
        raise ScenarioError(f"{where}: [robot]: {err}") from None
    if spec not in _ANNOUNCED:
        _ANNOUNCED.add(spec)
        for w in spec.load_warnings():
            warnings.warn(w.message, w.category, stacklevel=5)
    return robot


_ANNOUNCED: set = set()


def _check_chain_tables(f, given_plant: set, where: str) -> None:
    """What only the T3KR has, refused for another robot in one line each."""
    name = "this scenario's robot"
    if f.plant.model != "exact":
        raise ScenarioError(f"{where}: plant.model = {f.plant.model!r}: the Codourey model is the T3KR's; {name} has 'exact'")
    if "arm_inertia_error" in given_plant:
        raise ScenarioError(f"{where}: plant.arm_inertia_error is the T3KR's I_arm error; {name}'s controllers' model error "
                            "is robot.model_error (every body) or robot.link_errors (per link)")
    if "model" in f.controllers.model_fields_set and f.controllers.model != "exact" and identified_path(f.controllers.model) is None:
        raise ScenarioError(f"{where}: controllers.model = {f.controllers.model!r}: {name} has the 'exact' model (with "
                            "robot.model_error) or an identified one ('identified:PATH', from t3kr identify); 'codourey' is the T3KR's")
    if "gain_side" in f.controllers.model_fields_set:
        raise ScenarioError(f"{where}: controllers.gain_side is for the paper's Table 2 gains of the T3KR; {name}'s gains are "
                            "joint side, scaled to its inertia (t3kr_pin.control.scaled_gains) or given in [gains.NAME]")
    moved = sorted(k for k in ("home",) if k in f.motion.model_fields_set)
    if moved:
        raise ScenarioError(f"{where}: motion.home: {name} starts and ends each cycle at its YAML home")
    missing = [k for k in ("picks", "masses", "target", "releases") if k not in f.motion.model_fields_set]
    if missing:
        raise ScenarioError(f"{where}: [motion] needs {', '.join(missing)} for {name} (the defaults are the T3KR's "
                            "workspace): points [m] in its base frame")
