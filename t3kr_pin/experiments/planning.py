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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from t3kr_pin.errors import ScenarioError
from t3kr_pin.experiments.run import plan_scenario
from t3kr_pin.experiments.scenario import Scenario
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["plan_summary_rows", "LIMIT_SETS", "METHODS", "PLANNERS", "Planner", "LoadedPlan", "PlannedRelease", "load_plan", "plan_record", "plan_with", "write_plan"]

#: Planner names.
METHODS = ("scurve", "toppra", "casadi")
#: Limit sets, each with the torque and joint limits: ``same`` adds the S-curve's per-axis TCP
#: velocity and acceleration caps (what toppra can hold), ``same-jerk`` its jerk cap too (the
#: S-curve's full set: CasADi only), ``torque`` nothing more.
LIMIT_SETS = ("same", "same-jerk", "torque")
_FORMAT = "t3kr-plan/1"


@dataclass(frozen=True)
class PlannedRelease:
    """A release of a loaded plan: ``point`` [m] and ``velocity`` [m/s] of the TCP (base frame), at ``time`` [s]."""

    time: float
    point: np.ndarray
    velocity: np.ndarray


@dataclass
class LoadedPlan:
    """A plan read from ``plan.json``, in the shape :func:`~t3kr_pin.experiments.run` takes.

    Attributes:
        method, limits: The planner and the limits it held (name -> value, units in the name).
        duration: Cycle time [s]. events: Pick and release events. releases: :class:`PlannedRelease` each.
        target: The landing target [m]. scenario: The scenario's name.
        info: The planner's statistics (solver status, iterations, times), as the file holds them.
    """

    method: str
    limits: dict
    duration: float
    events: list
    releases: list
    target: np.ndarray
    scenario: str = ""
    info: dict = field(default_factory=dict)


def _limits_used(scenario: Scenario, plan, params: T3KRParams) -> dict:
    """Every limit the planner held (the plan's own :attr:`~t3kr_pin.trajectories.Plan.limits`), with the release box and dwell."""
    out = dict(plan.limits)
    lo, hi = T3KR.from_params(params).kinematics.workspace_box()
    out.update(release_box_lower_m=lo[:3].tolist(), release_box_upper_m=hi[:3].tolist(), dwell_s=scenario.dwell)
    return out


class Planner(NamedTuple):
    """A registry entry: what the planner does, the limit sets it can hold, and the function that plans with it.

    ``plan(scenario, scurve_plan, robot, dynamics, tcp_caps, limits, control_period, intervals, torque_margin)``
    returns a :class:`~t3kr_pin.trajectories.Plan` whose events lie on the control grid.
    """

    description: str
    limit_sets: tuple
    plan: Callable


def _scurve(scenario, plan, robot, dyn, caps, limits, T, intervals, torque_margin):
    return plan


def _toppra(scenario, plan, robot, dyn, caps, limits, T, intervals, torque_margin):
    from t3kr_pin.trajectories import time_optimal_cycle

    return time_optimal_cycle(robot.kinematics, plan, dyn, robot.params, tcp_limits=caps, time_step=T, torque_margin=torque_margin)


def _casadi(scenario, plan, robot, dyn, caps, limits, T, intervals, torque_margin):
    from t3kr_pin.trajectories import minimum_time_cycle, time_optimal_cycle

    jerk = limits == "same-jerk"
    warm = plan if jerk else time_optimal_cycle(robot.kinematics, plan, dyn, robot.params, tcp_limits=caps,
                                                torque_margin=torque_margin, time_step=None)
    return minimum_time_cycle(
        robot.kinematics, plan, dyn, robot.params, tcp_limits=caps, hold_jerk=jerk, warm_start=warm, intervals=intervals,
        torque_margin=torque_margin, time_step=T,
    )


#: The planners by name (the CLI's ``t3kr plan --method``, the studies and the plan files read it).
PLANNERS = {
    "scurve": Planner("the paper's jerk-limited S-curves (per-axis TCP caps), the release optimised per object",
                      ("same", "same-jerk", "torque"), _scurve),
    "toppra": Planner("the S-curve's path re-timed by TOPP-RA under the torque and joint limits (and the TCP caps "
                      "with 'same')", ("same", "torque"), _toppra),
    "casadi": Planner("the minimum-time cycle over a free path (CasADi + IPOPT), warm-started from toppra or the "
                      "S-curve", ("same", "same-jerk", "torque"), _casadi),
}
#: Planner names, in the registry's order.
METHODS = tuple(PLANNERS)


def plan_with(scenario: Scenario, method: str = "scurve", limits: str = "same", params: T3KRParams | None = None,
              intervals: int = 24, torque_margin: float = 0.99):
    """``(plan, reference)`` of ``scenario``'s cycle by ``method`` under ``limits``, events on the control grid.

    Args:
        scenario: The scenario (task, TCP caps, control period).
        method: A name of :data:`PLANNERS`. limits: One of :data:`LIMIT_SETS` (ignored by ``scurve``).
        params: The robot (default :class:`T3KRParams`).
        intervals: CasADi's constant-jerk intervals per phase.
        torque_margin: Fraction of the torque limit toppra and CasADi may use (1 − the reserve
            left for feedback).

    Raises:
        ScenarioError: an unknown method or limit set, or one the planner cannot hold (the message lists the valid ones).
        PlanningError, TrajectoryError, WorkspaceError: the planner's own failures.
    """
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
    params = params or T3KRParams()
    plan, ref = plan_scenario(scenario, params)
    if method == "scurve":
        return plan, ref
    robot = T3KR.from_params(params)
    dyn = robot.dynamics("exact", backend="closed_form")
    caps = plan.spec.limits if limits != "torque" else None
    T = scenario.plant.control_period
    timed = planner.plan(scenario, plan, robot, dyn, caps, limits, T, intervals, torque_margin)
    return timed, timed.sample(T)


def plan_record(scenario: Scenario, method: str, limits: str, plan, ref, params: T3KRParams | None = None) -> dict:
    """The JSON-ready content of ``plan.json`` for ``(plan, ref)`` from :func:`plan_with` (see :func:`write_plan`):
    ``scenario``'s cycle planned by ``method`` under the ``limits`` set, its motor torques recomputed with the
    exact model of the robot ``params`` (default :class:`T3KRParams`)."""
    params = params or T3KRParams()
    robot = T3KR.from_params(params)
    dyn = robot.dynamics("exact", backend="closed_form")
    models = {m: dyn.with_payload(m) for m in np.unique(ref.payload)}
    tau = np.empty_like(ref.q)
    for m, model in models.items():
        sel = ref.payload == m
        tau[sel] = model.inverse_dynamics(ref.q[sel], ref.qd[sel], ref.qdd[sel], ref.X[sel])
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
        "limits": {"set": "same-jerk" if method == "scurve" else limits, **_limits_used(scenario, plan, params)},
        "cycle_time_s": float(plan.duration),
        "control_period_s": float(scenario.plant.control_period),
        "target": list(map(float, scenario.target)),
        "t": ref.t.tolist(),
        "q": ref.q.tolist(),
        "qd": ref.qd.tolist(),
        "qdd": ref.qdd.tolist(),
        "payload_kg": ref.payload.tolist(),
        "tau_motor_nm": (tau / params.gear_ratio).tolist(),
        "X": ref.X.tolist(),
        "releases": releases,
        "events": [{"kind": e.kind, "index": e.index, "t": e.time, "mass_kg": e.mass} for e in plan.events],
        "planner": info,
    }


def write_plan(path, record: dict) -> Path:
    """Write ``record`` (from :func:`plan_record`) to ``path`` as JSON; returns the path.

    The file's keys: ``method``, ``limits`` (every limit used, named with its unit),
    ``cycle_time_s``, sampled ``t`` [s], ``q``, ``qd``, ``qdd`` [rad, rad/s, rad/s²] (n × 4),
    ``payload_kg`` (n), ``tau_motor_nm`` (n × 4, exact model, motor side), ``X`` (n × 4) [m, rad],
    ``releases`` (``{t, X, Xd}`` with the TCP's release position [m] and velocity [m/s]),
    ``target`` [m], ``events``, ``control_period_s``, ``scenario`` and ``planner`` (solver
    statistics where the planner has them).
    """
    path = Path(path)
    path.write_text(json.dumps(record, indent=None, separators=(",", ":")))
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
    q, qd, qdd = (_field(data, k, path, (n, 4)) for k in ("q", "qd", "qdd"))
    X = _field(data, "X", path, (n, 4))
    payload = _field(data, "payload_kg", path, (n,))
    kin = kinematics or T3KR.load().kinematics
    J = kin.jacobian(q, X)
    Xd = np.einsum("nij,nj->ni", J, qd)
    Xdd = np.einsum("nij,nj->ni", J, qdd) + kin.acceleration_bias(q, qd, X)
    try:
        events = [Event(str(e["kind"]), int(e["index"]), float(e["t"]), float(e["mass_kg"])) for e in _field(data, "events", path)]
        releases = [
            PlannedRelease(float(r["t"]), np.asarray(r["X"], float).reshape(3), np.asarray(r["Xd"], float).reshape(3))
            for r in _field(data, "releases", path)
        ]
    except (KeyError, TypeError, ValueError) as err:
        raise ScenarioError(f"{path}: bad 'events' or 'releases' entry ({err})") from None
    plan = LoadedPlan(
        str(data.get("method", "")), dict(data.get("limits", {})), float(_field(data, "cycle_time_s", path)), events,
        releases, _field(data, "target", path, (3,)), str(data.get("scenario", "")), dict(data.get("planner", {})),
    )
    return plan, JointReference(t, q, qd, qdd, X, Xd, Xdd, payload, list(events))


def plan_summary_rows(scenario: Scenario, entries) -> list[dict]:
    """One summary row per plan of ``entries`` (``((method, limits), (plan, reference), record)``, the
    record from :func:`plan_record`): cycle time [s], peak TCP speed [m/s] and acceleration [m/s²], peak
    motor torque [N·m], the largest landing miss of the sampled reference's throws [mm] onto
    ``scenario``'s target, and a planner's note (why it fell back to its warm start)."""
    from t3kr_pin.trajectories import fly

    rows = []
    for (method, limits), (plan, ref), record in entries:
        T = scenario.plant.control_period
        misses = []
        for e in (e for e in ref.events if e.kind == "release"):
            k = int(round(e.time / T))
            misses.append(fly(ref.X[k, :3], ref.Xd[k, :3], np.asarray(scenario.target)).miss)
        rows.append({
            "method": method, "limits": limits, "cycle_time_s": plan.duration,
            "peak_tcp_speed_m_s": float(np.linalg.norm(ref.Xd[:, :3], axis=1).max()),
            "peak_tcp_acceleration_m_s2": float(np.linalg.norm(ref.Xdd[:, :3], axis=1).max()),
            "peak_motor_torque_nm": float(np.abs(record["tau_motor_nm"]).max()),
            "max_landing_miss_mm": 1e3 * max(misses),
            "note": getattr(plan, "fell_back", "") or "",
        })
    return rows
