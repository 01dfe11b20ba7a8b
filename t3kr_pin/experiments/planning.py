"""Plan a scenario's cycle with any planner of the registry (:data:`PLANNERS`), and one file format for every
plan (``plan.json``). Every planner returns a :class:`~t3kr_pin.trajectories.Plan`.

Three planners, three limit sets:

* ``scurve``: the paper's jerk-limited S-curves (per-axis TCP velocity, acceleration and jerk
  caps, the release optimised per object);
* ``toppra``: the S-curve's path re-timed by TOPP-RA under the torque and joint limits, and with
  ``limits="same"`` the S-curve's TCP velocity and acceleration caps too;
* ``casadi``: the minimum-time cycle over a free path (CasADi + IPOPT), under the same limits
  as toppra's, warm-started from toppra's plan.

``limits="torque"`` drops the TCP caps (toppra, CasADi); ``limits="same-jerk"`` holds the
S-curve's jerk cap too, which only CasADi can (warm-started from the S-curve then); the S-curve
always has its own three caps.
A plan file holds the sampled reference and everything needed to track it and to judge the
throws: :func:`write_plan` writes it, :func:`load_plan` reads it back as ``(plan, reference)``
for :func:`~t3kr_pin.experiments.run`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from t3kr_pin.errors import ScenarioError
from t3kr_pin.experiments.kinds import chain_torques, method_of, reference_peak_torque
from t3kr_pin.experiments.scenario import Scenario
from t3kr_pin.output import replace_atomically
from t3kr_pin.params import FeedbackBudget, T3KRParams
from t3kr_pin.t3kr.robot import T3KR
from t3kr_pin.trajectories.plan import Plan
from t3kr_pin.trajectories.planners import LIMIT_SETS, METHODS, PLANNERS, Planner

__all__ = ["chain_torques", "reference_peak_torque", "plan_summary_rows", "load_plan_for", "REFERENCES", "method_of", "LIMIT_SETS", "METHODS", "PLANNERS", "Planner", "LoadedPlan", "PlannedRelease", "load_plan", "plan_record", "plan_with", "write_plan"]

_FORMAT = "t3kr-plan/1"


@dataclass(frozen=True)
class PlannedRelease:
    """A release of a loaded plan: ``point`` [m] and ``velocity`` [m/s] of the TCP (base frame), at ``time`` [s]."""

    time: float
    point: np.ndarray
    velocity: np.ndarray


@dataclass
class LoadedPlan(Plan):
    """A plan read from ``plan.json``: a :class:`~t3kr_pin.trajectories.Plan` (its duration, limits and sampled
    reference), in the shape :func:`~t3kr_pin.experiments.run` takes.

    Attributes:
        method: The planner. held: The limits it held (name -> value, units in the name; :attr:`limits`).
        cycle_time: Cycle time [s] (:attr:`duration`). events: Pick and release events. releases: :class:`PlannedRelease` each.
        target: The landing target [m]. scenario: The scenario's name.
        info: The planner's statistics (solver status, iterations, times), as the file holds them.
        reference: What its accelerations are: ``"sampled"`` or ``"zoh"`` (:data:`REFERENCES`).
        robot: The :class:`~t3kr_pin.robots.RobotSpec` fields of the robot it was planned for (``None``: the T3KR).
        sampled: The file's joint reference (:class:`~t3kr_pin.trajectories.JointReference`); time_step: its period [s].
    """

    method: str
    held: dict
    cycle_time: float
    events: list
    releases: list
    target: np.ndarray
    scenario: str = ""
    info: dict = field(default_factory=dict)
    reference: str = "sampled"
    robot: dict | None = None
    sampled: object = field(default=None, repr=False)
    time_step: float | None = None

    @property
    def duration(self) -> float:
        """Cycle time [s]."""
        return float(self.cycle_time)

    @property
    def limits(self) -> dict:
        """The limits the planner held, by name with units (as the file holds them)."""
        return dict(self.held)

    def sample(self, dt: float | None = None):
        """The file's reference (``dt`` must be its period or ``None``: a plan file is sampled once)."""
        if dt is not None and self.time_step is not None and abs(dt - self.time_step) > 1e-12 * self.time_step:
            raise ScenarioError(f"plan of {self.scenario or 'a scenario'}: sampled every {self.time_step} s; dt = {dt} s was asked")
        return self.sampled


#: The sampled references a plan can hand the controllers: ``sampled``, the plan's accelerations at each
#: sample; ``zoh``, the accelerations a torque held over each control period follows exactly on the
#: nominal plant (:func:`t3kr_pin.sim.zoh_consistent`).
REFERENCES = ("sampled", "zoh")


def plan_with(scenario: Scenario, method: str = "scurve", limits: str = "same", params: T3KRParams | None = None,
              budget: FeedbackBudget | None = None, reference: str = "sampled"):
    """``(plan, reference)`` of ``scenario``'s cycle by ``method`` under ``limits``, events on the control grid.

    Every plan's torque, recomputed with the exact model on a 20 µs grid, stays within
    ``(1 − budget.torque_reserve)`` times the limit, to the 0.1 % by which grids at other instants differ
    (else :class:`PlanningError`).

    Args:
        scenario: The scenario (task, TCP caps, control period).
        method: A name of :data:`PLANNERS`. limits: One of :data:`LIMIT_SETS` (ignored by ``scurve``).
        params: The robot (default :class:`T3KRParams`).
        budget: The :class:`~t3kr_pin.params.FeedbackBudget` (default ``FeedbackBudget()``: its default torque
            reserve, no further jerk or release bound).
        reference: ``"sampled"`` (default) or ``"zoh"`` (:data:`REFERENCES`): the reference's accelerations
            [rad/s²]; ``"zoh"`` solves them on the nominal plant of ``scenario`` (no friction, noise or
            model error), with the planned masses.

    Raises:
        ScenarioError: an unknown method or limit set, one the planner cannot hold, or a bad budget
            (the message lists the valid ones).
        PlanningError, TrajectoryError, WorkspaceError: the planner's own failures, and a plan over
            the reserved torque.
    """
    budget = budget or FeedbackBudget()
    if reference not in REFERENCES:
        raise ScenarioError(f"reference {reference!r}; expected one of {', '.join(REFERENCES)}")
    if method not in PLANNERS:
        raise ScenarioError(f"planning method {method!r}; expected one of {', '.join(METHODS)}")
    if limits not in LIMIT_SETS:
        raise ScenarioError(f"limits {limits!r}; expected one of {', '.join(LIMIT_SETS)}")
    planner = PLANNERS[method]
    if limits not in planner.limit_sets:
        why = {("toppra", "same-jerk"): "toppra cannot hold the S-curve's jerk cap (TOPP-RA's constraints are linear in "
                                        "(s'', s'^2))"}.get((method, limits), f"{method} cannot hold the limit set {limits!r}")
        others = [m for m, p in PLANNERS.items() if limits in p.limit_sets]
        raise ScenarioError(f"{why}; use limits {' or '.join(repr(x) for x in planner.limit_sets)}, or method "
                            f"{' or '.join(repr(m) for m in others)}")
    if method == "toppra" and budget.jerk_cap is not None:
        raise ScenarioError("toppra cannot hold a jerk cap (TOPP-RA's constraints are linear in (s'', s'^2)); "
                            "use method 'casadi' or 'scurve', or no jerk cap")
    if method == "scurve" and budget.jerk_cap is not None:  # the S-curve's jerk: its acceleration over its ramp time
        accel = scenario.acceleration_g * 9.81
        scenario = scenario.replace(jerk_ramp_time=max(scenario.jerk_ramp_time, accel / budget.jerk_cap))
    return scenario.kind.plan(scenario, method, limits, budget, reference, params)


def plan_record(scenario: Scenario, method: str, limits: str, plan, ref, params: T3KRParams | None = None,
                budget: FeedbackBudget | None = None, reference: str = "sampled") -> dict:
    """The JSON-ready content of ``plan.json`` for ``(plan, ref)`` from :func:`plan_with` (see :func:`write_plan`):
    ``scenario``'s cycle planned by ``method`` under the ``limits`` set and the feedback ``budget`` it was given
    (default ``FeedbackBudget()``), with the ``reference`` kind its accelerations are (:data:`REFERENCES`), its motor torques recomputed with the exact model of the robot ``params`` (default
    :class:`T3KRParams`)."""
    budget = budget or FeedbackBudget()
    tau, gear, used = scenario.kind.plan_torques(scenario, plan, ref, params, budget)
    robot = scenario.kind.plan_file_robot(scenario)
    releases = []
    for e, r in zip((e for e in plan.events if e.kind == "release"), plan.releases):
        releases.append({"t": e.time, "index": e.index, "X": np.asarray(r.point).tolist(), "Xd": np.asarray(r.velocity).tolist()})
    info = {}
    for key in ("warm_start_duration", "fell_back", "solver", "alignment_padding", "peak_torque"):
        if hasattr(plan, key):
            value = getattr(plan, key)
            info[key] = value if not isinstance(value, float) or math.isfinite(value) else None
    return {
        "format": _FORMAT,
        "scenario": scenario.name,
        "method": method,
        "limits": {"set": "same-jerk" if method == "scurve" else limits, **used},
        "reference": reference,
        "cycle_time_s": float(plan.duration),
        "control_period_s": float(scenario.plant.control_period),
        "target": list(map(float, scenario.target)),
        "t": ref.t.tolist(),
        "q": ref.q.tolist(),
        "qd": ref.qd.tolist(),
        "qdd": ref.qdd.tolist(),
        "payload_kg": ref.payload.tolist(),
        "tau_motor_nm": (tau / gear).tolist(),
        "X": ref.X.tolist(),
        # another robot's tool rates are in the file (the T3KR's are recomputed by its closed forms)
        **({} if robot is None else {"robot": robot, "Xd": ref.Xd.tolist(), "Xdd": ref.Xdd.tolist()}),
        "releases": releases,
        "events": [{"kind": e.kind, "index": e.index, "t": e.time, "mass_kg": e.mass} for e in plan.events],
        "planner": info,
    }


def write_plan(path, record: dict) -> Path:
    """Write ``record`` (from :func:`plan_record`) to ``path`` as JSON; returns the path.

    The file's keys: ``method``, ``limits`` (every limit used, named with its unit),
    ``reference`` (what ``qdd`` is: the plan's sampled accelerations or the zero-order-hold-consistent
    ones), ``cycle_time_s``, sampled ``t`` [s], ``q``, ``qd``, ``qdd`` [rad, rad/s, rad/s²] (n × 4),
    ``payload_kg`` (n), ``tau_motor_nm`` (n × 4, exact model, motor side), ``X`` (n × 4) [m, rad],
    ``releases`` (``{t, X, Xd}`` with the TCP's release position [m] and velocity [m/s]),
    ``target`` [m], ``events``, ``control_period_s``, ``scenario`` and ``planner`` (solver
    statistics where the planner has them).
    """
    path = Path(path)
    text = json.dumps(record, indent=None, separators=(",", ":"))
    replace_atomically(path, lambda fh: fh.write(text))  # a reader (another worker) never sees half a plan
    return path


def _field(data: dict, key: str, path, shape=None):
    if key not in data:
        raise ScenarioError(f"{path}: plan file has no '{key}' (is it a t3kr plan.json?)")
    value = data[key]
    if shape is not None:
        arr = np.asarray(value, dtype=float)
        if arr.ndim != len(shape) or any(s is not None and arr.shape[i] != s for i, s in enumerate(shape)) or not np.isfinite(arr).all():
            raise ScenarioError(f"{path}: '{key}' has shape {arr.shape}; expected {tuple(s or 'n' for s in shape)} finite numbers")
        return arr
    return value


def load_plan(path, kinematics=None):
    """``(plan, reference)`` from the ``plan.json`` at ``path``, written by :func:`write_plan`.

    The reference's Cartesian rates are recomputed from the joint state (``Ẋ = J q̇``,
    ``Ẍ = J q̈ + J̇ q̇``) by the robot's ``kinematics`` (default: the default robot's).

    Raises:
        ScenarioError: the file is missing, not JSON, or lacks a field or has one of the wrong
            shape (the message names the file and the field).
    """
    from t3kr_pin.trajectories import JointReference
    from t3kr_pin.trajectories.cycle import Event

    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"plan file {path} does not exist (write one with `t3kr plan SCENARIO --out DIR`)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: not a JSON plan file ({err})") from None
    if not isinstance(data, dict) or data.get("format") != _FORMAT:
        raise ScenarioError(f"{path}: format {data.get('format') if isinstance(data, dict) else None!r}; expected {_FORMAT!r}")
    t = _field(data, "t", path, (None,))
    n = len(t)
    robot = data.get("robot")
    if robot is None:  # the T3KR's
        q, qd, qdd = (_field(data, k, path, (n, 4)) for k in ("q", "qd", "qdd"))
        X = _field(data, "X", path, (n, 4))
        kin = kinematics or T3KR.load().kinematics
        J = kin.jacobian(q, X)
        Xd = np.einsum("nij,nj->ni", J, qd)
        Xdd = np.einsum("nij,nj->ni", J, qdd) + kin.acceleration_bias(q, qd, X)
    else:
        q = _field(data, "q", path, (n, None))
        qd, qdd = (_field(data, k, path, q.shape) for k in ("qd", "qdd"))
        X, Xd, Xdd = (_field(data, k, path, (n, 3)) for k in ("X", "Xd", "Xdd"))
    payload = _field(data, "payload_kg", path, (n,))
    try:
        events = [Event(str(e["kind"]), int(e["index"]), float(e["t"]), float(e["mass_kg"])) for e in _field(data, "events", path)]
        releases = [
            PlannedRelease(float(r["t"]), np.asarray(r["X"], float).reshape(3), np.asarray(r["Xd"], float).reshape(3))
            for r in _field(data, "releases", path)
        ]
    except (KeyError, TypeError, ValueError) as err:
        raise ScenarioError(f"{path}: bad 'events' or 'releases' entry ({err})") from None
    sampled = JointReference(t, q, qd, qdd, X, Xd, Xdd, payload, list(events))
    plan = LoadedPlan(
        str(data.get("method", "")), dict(data.get("limits", {})), float(_field(data, "cycle_time_s", path)), events,
        releases, _field(data, "target", path, (3,)), str(data.get("scenario", "")), dict(data.get("planner", {})),
        str(data.get("reference", "sampled")), dict(robot) if isinstance(robot, dict) else None, sampled,
        float(t[1] - t[0]) if len(t) > 1 else None,
    )
    return plan, sampled


def load_plan_for(sc: Scenario, path):
    """``(plan, reference)`` of the plan file at ``path`` (:func:`load_plan`), checked against the scenario ``sc``
    it is to be tracked in: the same control period, target, picks and masses.

    Raises:
        ScenarioError: the file cannot be read (:func:`load_plan`), or it was planned for another task
            (the message names both and the command that plans this one).
    """
    plan, ref = load_plan(path)
    mine = sc.kind.plan_file_robot(sc)
    if plan.robot != mine:
        of = "the T3KR" if plan.robot is None else f"robot {plan.robot.get('name')!r}"
        raise ScenarioError(f"{path}: planned for {of}, but scenario {sc.name} runs "
                            f"{'the T3KR' if mine is None else repr(sc.robot_spec.name)}; plan it for this scenario "
                            f"(`t3kr plan {sc.name} ...`)")
    period = float(ref.t[1] - ref.t[0]) if len(ref.t) > 1 else float("nan")
    if not abs(period - sc.plant.control_period) <= 1e-12:
        raise ScenarioError(
            f"{path}: sampled every {period:g} s, but scenario {sc.name} runs at a control period of "
            f"{sc.plant.control_period:g} s; plan it for this scenario (`t3kr plan {sc.name} ...`)"
        )
    if not np.allclose(plan.target, sc.target, atol=1e-12):
        raise ScenarioError(
            f"{path}: throws at target {plan.target.tolist()} m, but scenario {sc.name}'s target is {list(sc.target)} m"
        )
    # the same task: the objects picked where the scenario puts them, with its masses
    picks = [e for e in ref.events if e.kind == "pick"]
    at = [ref.X[int(np.argmin(np.abs(ref.t - e.time))), :3] for e in picks]
    same = len(picks) == len(sc.picks) and all(
        np.allclose(x, p, atol=1e-6) and abs(e.mass - m) <= 1e-12 for x, p, e, m in zip(at, sc.picks, picks, sc.masses)
    )
    if not same:
        raise ScenarioError(
            f"{path}: picks {[np.round(x, 4).tolist() for x in at]} m with masses {[e.mass for e in picks]} kg (planned for "
            f"scenario '{plan.scenario}'), but scenario {sc.name} picks {[list(p) for p in sc.picks]} m with "
            f"{list(sc.masses)} kg; plan it for this scenario (`t3kr plan {sc.name} ...`)"
        )
    return plan, ref


def plan_summary_rows(scenario: Scenario, entries) -> list[dict]:
    """One summary row per plan of ``entries`` (``((method, limits), (plan, reference), record)``, the
    record from :func:`plan_record`): cycle time [s], peak TCP speed [m/s] and acceleration [m/s²], peak
    motor torque [N·m], the largest landing miss of the sampled reference's throws [mm] onto
    ``scenario``'s target (each flown from the planned instant, the commanded release plus the lead, with the
    known drag), and a planner's note (why it fell back to its warm start)."""
    from t3kr_pin.trajectories import fly

    rows = []
    drags, gravity = scenario.drags(), scenario.kind.gravity(scenario, None)
    for (method, limits), (plan, ref), record in entries:
        T = scenario.plant.control_period
        lead = int(round(scenario.release_lead / T))
        misses = []
        for e in (e for e in ref.events if e.kind == "release"):
            k = int(round(e.time / T)) + lead
            misses.append(fly(ref.X[k, :3], ref.Xd[k, :3], np.asarray(scenario.target), gravity=gravity, drag=drags[e.index]).miss)
        rows.append({
            "method": method, "limits": limits, "cycle_time_s": plan.duration,
            "peak_tcp_speed_m_s": float(np.linalg.norm(ref.Xd[:, :3], axis=1).max()),
            "peak_tcp_acceleration_m_s2": float(np.linalg.norm(ref.Xdd[:, :3], axis=1).max()),
            "peak_motor_torque_nm": float(np.abs(record["tau_motor_nm"]).max()),
            "max_landing_miss_mm": 1e3 * max(misses),
            "note": getattr(plan, "fell_back", "") or "",
        })
    return rows
