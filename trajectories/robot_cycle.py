"""Pick-and-throw cycles for any robot with a tool frame (a :class:`~t3kr_pin.interfaces.Robot`).

Each object is picked at rest at its pick point, carried to its release point, released there with the
velocity that flies it ballistically onto the target in the given flight time (``release_velocity``,
zero tool acceleration at the release), and the tool then comes to rest at the next pick (the last: home).
Every segment is ruckig's time-optimal jerk-limited profile in the task coordinates
(``robot.task_axes``), per-axis velocity, acceleration and jerk caps, with its duration rounded up to whole
control periods, so that each pick and release falls on a sample where the simulated plant changes payload.
The joint reference follows by the robot's own inverse kinematics, ``q̇ = J⁺ Ẋ`` and
``q̈ = J⁺ (Ẍ − J̇ q̇)``.

With ``ThrowTask.ballistic_window`` > 0 the tool follows each object's free-flight arc for ± the window around its
release (acceleration gravity, the segments around it ending and starting with it), so that the gripper's timing
does not move the landing; ``release_lead`` commands each release that long before its planned instant (the
gripper's mean delay). See :mod:`t3kr_pin.trajectories.cycle`.

The throw lies in the directions the tool can move: a robot whose task has no vertical axis cannot throw
under gravity (refused), and the pick, release and target points must lie in its task's span.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from t3kr_pin.errors import PlanningError, TrajectoryError, WorkspaceError
from t3kr_pin.interfaces import Robot
from t3kr_pin.trajectories.ballistic import release_velocity
from t3kr_pin.trajectories.cycle import Event, FreeFlight, arc_ends
from t3kr_pin.trajectories.plan import CONTROL_PERIOD, Plan
from t3kr_pin.trajectories.reference import JointReference

__all__ = ["ThrowTask", "SampledRobotPlan", "RobotCyclePlan", "PlannedThrow", "plan_robot_cycle"]

_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class ThrowTask:
    """What a robot's pick-and-throw cycle must do, in the base frame [m, s, kg].

    Attributes:
        picks: Pick points, one per object (3,) each [m]: the tool rests there to pick.
        releases: Release points, one per object [m].
        target: Where every object must land [m] (its height is the landing plane).
        masses: The objects' masses [kg].
        flight_time: Each object's flight from release to target [s].
        velocity, acceleration, jerk: Per-axis caps of the tool [m/s, m/s², m/s³].
        dwell: Rest at each pick [s] (rounded up to whole periods).
        gravity: [m/s²], along −z.
        drags: Each object's quadratic drag per unit mass [1/m] (:func:`~t3kr_pin.trajectories.ballistic.drag_per_mass`);
            ``()``: flights in vacuum. The release velocity is solved against it.
        ballistic_window: Half-width [s] of the free-flight arc the tool follows around each release (whole periods,
            rounded up); 0: a release at zero tool acceleration.
        release_lead: How long [s] before the planned release the gripper is told to open (whole periods, rounded).
    """

    picks: tuple
    releases: tuple
    target: tuple
    masses: tuple
    flight_time: float = 0.3
    velocity: float = 2.0
    acceleration: float = 20.0
    jerk: float = 2000.0
    dwell: float = 0.05
    gravity: float = 9.81
    drags: tuple = ()
    ballistic_window: float = 0.0
    release_lead: float = 0.0


@dataclass(frozen=True)
class PlannedThrow:
    """A planned release: at ``time`` [s] the tool is at ``point`` [m] with ``velocity`` [m/s] (base frame)."""

    time: float
    point: np.ndarray
    velocity: np.ndarray


class SampledRobotPlan(Plan):
    """A robot's plan held as its sampled reference (``robot_name``, ``reference``, ``events``, ``time_step``
    attributes): its duration, its releases and its sampling, shared by the S-curve cycle and its re-timings."""

    robot_name: str
    reference: JointReference
    events: list
    time_step: float
    release_lead: float = 0.0  # the commanded release precedes the planned one by this [s]

    @property
    def duration(self) -> float:
        """Cycle time [s]."""
        return float(self.reference.t[-1])

    @property
    def releases(self) -> list[PlannedThrow]:
        """Each object's planned release (in object order): the reference's tool state at its release sample."""
        out = []
        for e in sorted((e for e in self.events if e.kind == "release"), key=lambda e: e.index):
            k = int(round((e.time + self.release_lead) / self.time_step))
            out.append(PlannedThrow(k * self.time_step, self.reference.X[k].copy(), self.reference.Xd[k].copy()))
        return out

    def sample(self, dt: float | None = None) -> JointReference:
        """The reference on its own grid (``dt`` must be :attr:`time_step` or ``None``: the plan is sampled once)."""
        if dt is not None and abs(dt - self.time_step) > 1e-12 * self.time_step:
            raise TrajectoryError(f"{self.robot_name}: this plan is sampled every {self.time_step} s; dt = {dt} s was asked")
        return self.reference


@dataclass
class RobotCyclePlan(SampledRobotPlan):
    """A robot's pick-and-throw cycle: its joint reference on the control grid and the events on it.

    Attributes:
        robot_name: The robot it was planned for.
        task: The :class:`ThrowTask`.
        reference: The sampled joint reference (:class:`~t3kr_pin.trajectories.JointReference`; ``X`` the tool
            frame's origin (n, 3) [m], base frame).
        events: Picks and releases on the grid.
        time_step: The grid [s].
        release_velocities: The planned release velocity of each object (3,) [m/s].
        segments: ``(first, last)`` sample of each ruckig segment, in order (the moving pieces between the rests
            and releases: what a re-timing keeps the path of).
        release_lead: The commanded release precedes the planned one by this [s] (the task's, on the grid).
    """

    robot_name: str
    task: ThrowTask
    reference: JointReference
    events: list
    time_step: float
    release_velocities: list = field(default_factory=list)
    segments: list = field(default_factory=list)
    release_lead: float = 0.0

    @property
    def limits(self) -> dict:
        return {"tcp_velocity_per_axis_m_s": self.task.velocity, "tcp_acceleration_per_axis_m_s2": self.task.acceleration,
                "tcp_jerk_per_axis_m_s3": self.task.jerk}


def _vec(value, what: str, robot: Robot) -> np.ndarray:
    p = np.asarray(value, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise PlanningError(f"{robot.name}: {what} = {value!r}; expected a finite point (x, y, z) [m]")
    return p


def plan_robot_cycle(robot: Robot, task: ThrowTask, time_step: float = CONTROL_PERIOD) -> RobotCyclePlan:
    """Plan ``task`` for ``robot``: ruckig segments in its task coordinates, releases on the ballistic velocity,
    the joint reference by its inverse kinematics, every event on the ``time_step`` [s] grid.

    Raises:
        PlanningError: a task the robot cannot do (no tool frame, no vertical task axis, a point off its task's
            plane, a release velocity beyond the velocity cap, ruckig failing), or bad input; the message names it.
        WorkspaceError: a sample the inverse kinematics cannot reach (its time).
    """
    if robot.tool_frame is None:
        raise PlanningError(f"{robot.name} has no tool frame: a pick-and-throw cycle needs one (tool_frame= or a payload_frame)")
    names = robot.task_axes
    if "z" not in names:
        raise PlanningError(f"{robot.name} moves its tool along {list(names)} only: without the vertical axis it cannot "
                            "throw under gravity (a planar robot throws in a vertical plane)")
    axes = [_AXIS[a] for a in names if a in _AXIS]
    if len(axes) != len(names):
        raise PlanningError(f"{robot.name}: task axes {list(names)}; this planner moves the tool's position (x, y, z) only")
    n_obj = len(task.picks)
    if not (len(task.releases) == len(task.masses) == n_obj >= 1):
        raise PlanningError(f"{robot.name}: {n_obj} picks, {len(task.releases)} releases, {len(task.masses)} masses; "
                            "expected one of each per object")
    for name in ("flight_time", "velocity", "acceleration", "jerk", "gravity"):
        v = getattr(task, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise PlanningError(f"{robot.name}: ThrowTask.{name} = {v!r}; expected a finite number > 0")
    for name in ("ballistic_window", "release_lead"):
        v = getattr(task, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 0.05):
            raise PlanningError(f"{robot.name}: ThrowTask.{name} = {v!r} s; expected a time in [0, 0.05] s")
    if task.ballistic_window > 0 and task.acceleration < task.gravity:
        raise PlanningError(f"{robot.name}: ThrowTask.ballistic_window = {task.ballistic_window} s: the tool's acceleration cap "
                            f"{task.acceleration:g} m/s^2 per axis is below gravity, so it cannot follow a free-flight arc")
    if not (time_step > 0 and math.isfinite(time_step)):
        raise PlanningError(f"{robot.name}: time_step = {time_step!r} s; expected a period > 0")
    dyn = robot.dynamics("exact")
    home3 = dyn.points(robot.home[None, :])[0][0]
    off = [a for a in range(3) if a not in axes]
    target = _vec(task.target, "target", robot)
    points = [home3]
    for k in range(n_obj):
        points += [_vec(task.picks[k], f"picks[{k}]", robot), _vec(task.releases[k], f"releases[{k}]", robot)]
    for p in [*points, target]:
        if off and np.abs(p[off] - home3[off]).max() > 1e-9:
            raise PlanningError(f"{robot.name}: the point {p} leaves the plane of its task {list(names)} (at "
                                f"{dict(zip('xyz', home3))}); a planar robot picks, releases and throws in its plane")
    # the segments' states in task coordinates: (position, velocity) at rest or at a release
    drags = tuple(task.drags) or (0.0,) * n_obj
    if len(drags) != n_obj or not all(isinstance(d, (int, float)) and math.isfinite(d) and d >= 0 for d in drags):
        raise PlanningError(f"{robot.name}: ThrowTask.drags = {task.drags!r}; expected one drag >= 0 [1/m] per object (or none)")
    v_rel = [release_velocity(task.releases[k], target, task.flight_time, task.gravity, drags[k]) for k in range(n_obj)]
    for k, v in enumerate(v_rel):
        if np.abs(v).max() > task.velocity:
            raise PlanningError(f"{robot.name}: object {k}'s release velocity {np.round(v, 3)} m/s (flight "
                                f"{task.flight_time} s) exceeds the tool's {task.velocity} m/s per axis: a longer flight or a "
                                "nearer release")
    states = [(home3, np.zeros(3), None)]
    for k in range(n_obj):
        states += [(points[1 + 2 * k], np.zeros(3), ("pick", k)), (points[2 + 2 * k], v_rel[k], ("release", k))]
    states.append((home3, np.zeros(3), None))
    window = math.ceil(task.ballistic_window / time_step - 1e-9)  # half-window, in periods
    lead = int(round(task.release_lead / time_step))
    P, V, A, events, payload, segments = _sample_segments(robot, task, states, axes, time_step, window, lead)
    t = time_step * np.arange(len(P))
    q, qd, qdd = _joint_path(robot, P, V, A, axes, t)
    X, Xd = dyn.points(q, qd)
    Xdd = np.zeros_like(X)
    Xdd[:, axes] = A
    ref = JointReference(t, q, qd, qdd, X, Xd, Xdd, payload, events)
    return RobotCyclePlan(robot.name, task, ref, events, time_step, [np.asarray(v) for v in v_rel], segments,
                          lead * time_step)


def _sample_segments(robot, task, states, axes, dt, window=0, lead=0):
    """Positions, velocities, accelerations (m, k) in task coordinates, the events and the payload per sample; with
    ``window`` > 0 periods, each release on a free-flight arc of ± that many samples, its event ``lead`` samples early."""
    k = len(axes)
    otg, traj = Ruckig(k), Trajectory(k)
    hold = int(math.ceil(task.dwell / dt - 1e-9))
    P, V, A, pay = [states[0][0][axes]], [np.zeros(k)], [np.zeros(k)], [0.0]
    events, carried, segments = [], 0.0, []
    g3 = np.array([0.0, 0.0, -task.gravity])
    w = window * dt
    a_start = np.zeros(3)  # the acceleration the next segment starts with (gravity after an arc)
    p_start, v_start = states[0][0], states[0][1]
    for i in range(1, len(states)):
        p0, v0 = p_start, v_start
        p1, v1, what = states[i]
        a1 = np.zeros(3)
        if what is not None and what[0] == "release" and window:
            (p1, v1), _ = arc_ends(p1, v1, g3, w)  # the segment ends where the arc starts
            a1 = g3
        inp = InputParameter(k)
        inp.current_position, inp.current_velocity, inp.current_acceleration = list(p0[axes]), list(v0[axes]), list(a_start[axes])
        inp.target_position, inp.target_velocity, inp.target_acceleration = list(p1[axes]), list(v1[axes]), list(a1[axes])
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [task.velocity] * k, [task.acceleration] * k, [task.jerk] * k
        result = otg.calculate(inp, traj)
        if result != Result.Working:
            raise PlanningError(f"{robot.name}: ruckig could not plan segment {i} ({np.round(p0, 4)} -> {np.round(p1, 4)}): {result}")
        steps = max(1, int(math.ceil(traj.duration / dt - 1e-9)))
        inp.minimum_duration = steps * dt  # the segment ends on a sample: picks and releases fall on the grid
        if otg.calculate(inp, traj) != Result.Working:
            raise PlanningError(f"{robot.name}: ruckig could not stretch segment {i} to {steps * dt:.6f} s")
        first = len(P) - 1
        for s in range(1, steps + 1):
            p, v, a = traj.at_time(min(s * dt, traj.duration))
            P.append(np.array(p))
            V.append(np.array(v))
            A.append(np.array(a))
            pay.append(carried)
        segments.append((first, len(P) - 1))
        p_start, v_start, a_start = p1, v1, np.zeros(3)
        if what is not None and what[0] == "release" and window:
            arc = FreeFlight(p1, v1, g3, 2 * w)  # sampled exactly
            ps, vs, as_ = arc.sample(dt * np.arange(1, 2 * window + 1))
            P += list(ps[:, axes])
            V += list(vs[:, axes])
            A += list(as_[:, axes])
            pay += [carried] * (2 * window)
            p_start, v_start, a_start = ps[-1], vs[-1], g3
        if what is not None:
            kind, obj = what
            index = len(P) - 1
            if kind == "release":
                index -= window + lead  # the arc's middle, commanded lead samples early
                if index <= segments[-1][0]:
                    raise PlanningError(f"{robot.name}: ThrowTask.release_lead = {task.release_lead} s: object {obj}'s gripper "
                                        "would be told to open before its throw starts")
            mass = float(task.masses[obj])
            events.append(Event(kind, obj, index * dt, mass))
            if kind == "pick":
                carried = mass
                pay[index] = mass  # the plant carries it from the pick sample on
                for _ in range(hold):
                    P.append(P[-1].copy())
                    V.append(np.zeros(k))
                    A.append(np.zeros(k))
                    pay.append(carried)
            else:
                carried = 0.0
                for j in range(index, len(pay)):
                    pay[j] = 0.0  # gone from the release sample on (the plant drops it there)
    return np.array(P), np.array(V), np.array(A), events, np.array(pay), segments


def _joint_path(robot, P, V, A, axes, t):
    """``q``, ``q̇ = J⁺ Ẋ``, ``q̈ = J⁺ (Ẍ − J̇ q̇)`` along the task samples; ``J̇ q̇`` as the central difference of ``J``
    along ``q̇`` over ±1e-5 s (its error ~1e-10 of the terms; the closure behind J converges to ~1e-13)."""
    n = len(P)
    q, qd, qdd = np.zeros((n, robot.dof)), np.zeros((n, robot.dof)), np.zeros((n, robot.dof))
    eps = 1e-5
    for i in range(n):
        # the guess is the last sample's second-order prediction: one Newton step from it reaches the tolerance
        guess = robot.home if i == 0 else q[i - 1] + (t[i] - t[i - 1]) * qd[i - 1] + 0.5 * (t[i] - t[i - 1]) ** 2 * qdd[i - 1]
        try:
            q[i] = robot.inverse_kinematics(P[i], guess=guess)
        except WorkspaceError as err:
            raise WorkspaceError(f"{robot.name}: the cycle's sample at t = {t[i]:.4f} s is unreachable: {err}") from None
        J = robot.jacobian(q[i])
        pinv = np.linalg.pinv(J)
        qd[i] = pinv @ V[i]
        Jdq = (robot.jacobian(q[i] + eps * qd[i]) - robot.jacobian(q[i] - eps * qd[i])) @ qd[i] / (2 * eps)
        qdd[i] = pinv @ (A[i] - Jdq)
    return q, qd, qdd
