"""Time-optimal re-timing of any robot's pick-and-throw cycle under its torque limit (toppra).

The geometric path is the robot's S-curve cycle's (:func:`~t3kr_pin.trajectories.plan_robot_cycle`): each of its
ruckig segments becomes a joint spline ``q(s)`` through the robot's inverse kinematics at knots uniform in the
tool's arc length ``s`` [m] (in its task coordinates), clamped to the exact end derivatives ``dq/ds = J⁺ u``. The
release velocity is tangent to the path, so a throw ends at ``ṡ = |v_r|`` and the brake after it starts there:
the object leaves with the S-curve's release state. TOPP-RA then finds the fastest ``s(t)`` under the joint torque
of the robot's exact model (carrying the segment's payload) within ``(1 − torque_reserve)`` of its limit and its
joint speed limit when its files give one (the ``torque`` limit set). Each piece's torque is re-checked on a fine
time grid and re-solved with the limit lowered by the overshoot, as for the T3KR
(:mod:`~t3kr_pin.trajectories.toppra_cycle`).

Not here: the task's per-axis tool caps (the ``same`` limit set). Added as toppra rows (``Ẋ = J q′ ṡ``,
``Ẍ = J q′ s̈ + (J q″ + J̇(q′) q′) ṡ²``) they time the Delta's moves (its first: 0.1005 s against ruckig's 0.110 s)
but no throw: at the release the speed is fixed, and the spline's curvature there times that speed squared
exceeds the acceleration cap (ruckig releases on a straight end, zero acceleration). The T3KR's closed-form
re-timing holds them; for another robot they are the S-curve's.

Events on the control grid: each pick waits for the first sample at or after the robot's arrival, and the dwell
before a throw is lengthened until the throw ends on a sample (waiting at rest is always feasible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

from t3kr_pin.errors import PlanningError, WorkspaceError
from t3kr_pin.interfaces import Robot
from t3kr_pin.trajectories.cycle import Event
from t3kr_pin.trajectories.reference import JointReference
from t3kr_pin.trajectories.robot_cycle import RobotCyclePlan, SampledRobotPlan
from t3kr_pin.trajectories.timed_cycle import on_grid
from t3kr_pin.trajectories.toppra_cycle import check_reserve

__all__ = ["RobotTimeOptimalPlan", "assemble_robot_cycle", "time_optimal_robot_cycle"]

ta.setup_logging("ERROR")

#: The largest torque-limited path acceleration [m/s², in the spline's scaled units] handed to toppra (see ``_spline``).
PATH_ACCELERATION = 100.0


@dataclass
class RobotTimeOptimalPlan(SampledRobotPlan):
    """toppra's re-timing of a robot's S-curve cycle: its reference on the control grid and the events on it.

    Attributes:
        robot_name: The robot it was planned for. reference: The sampled joint reference (``X`` the tool frame's
            origin (n, 3) [m]). events: Picks and releases on the grid. time_step: The grid [s].
        scurve_duration: The S-curve cycle's time [s] it re-timed. peak_torque: The largest |joint torque| [N·m] on
            the check grid. torque_margin: The smallest fraction of the reserved limit toppra was given.
        held: The limits it held, by name with units.
        moving: ``(start [s], trajectory)`` of each re-timed segment, in order (toppra's trajectories, what a free-path
            planner starts from); empty for a plan read from a file.
    """

    robot_name: str
    reference: JointReference
    events: list
    time_step: float
    scurve_duration: float
    peak_torque: float
    torque_margin: float
    held: dict = field(default_factory=dict)
    moving: list = field(default_factory=list, repr=False, compare=False)

    @property
    def limits(self) -> dict:
        return dict(self.held)


def _spline(robot: Robot, X, q_samples, axes, n: int, dyn, limit: float):
    """``(path, length, k)``: the joint spline over the segment's scaled arc length ``k s`` [m], knots by inverse
    kinematics. ``k ≤ 1`` keeps the torque-limited path acceleration within :data:`PATH_ACCELERATION` in the
    spline's units: toppra's seidel solver returns no solution once the admissible ``s̈`` reaches a few thousand
    (measured on the Delta: 100 N m on its 0.03 kg m² arms allows ~2600 m/s² along the path; scaled by 0.3 .. 0.01
    the same segment times to 17.925 ms within 3e-5)."""
    P = X[:, axes]
    ds = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    keep = np.concatenate([[True], ds > 1e-12 * max(s[-1], 1e-12)])
    s, P, q_samples = s[keep], P[keep], q_samples[keep]
    knots = np.linspace(0.0, s[-1], n)
    q = np.empty((n, robot.dof))
    for i, sk in enumerate(knots):
        target = np.array([np.interp(sk, s, P[:, a]) for a in range(P.shape[1])])
        guess = np.array([np.interp(sk, s, q_samples[:, j]) for j in range(robot.dof)])
        q[i] = robot.inverse_kinematics(target, guess=guess)
    ends = []
    for i, (a, b) in ((0, (0, 1)), (-1, (-2, -1))):
        u = P[b] - P[a]
        ends.append(np.linalg.pinv(robot.jacobian(q[i])) @ (u / np.linalg.norm(u)))
    # the path acceleration the torque allows at the start: the limit over the smallest |M q'| (s̈'s coefficient)
    coeff = np.abs(dyn.mass_matrix(q[0]) @ ends[0]).min()
    k = min(1.0, PATH_ACCELERATION * coeff / limit) if coeff > 0 else 1.0
    path = ta.SplineInterpolator(k * knots, q, bc_type=((1, ends[0] / k), (1, ends[1] / k)))
    return path, float(s[-1]), k


def _task_rates(robot: Robot, q, v, a, h: float = 1e-6):
    """``(Ẋ, Ẍ)`` of the tool along the task axes at ``q``, ``q̇ = v``, ``q̈ = a``: ``J v`` and ``J a + J̇ v`` with
    ``J̇ v`` the central difference of ``J`` along ``v`` over ``±h/|v|`` (error ~1e-10 of the terms)."""
    J = robot.jacobian(q)
    speed = float(np.linalg.norm(v))
    if speed == 0.0:
        return J @ v, J @ a
    e = h / speed
    Jd_v = (robot.jacobian(q + e * v) - robot.jacobian(q - e * v)) @ v / (2 * e)
    return J @ v, J @ a + Jd_v


def time_optimal_robot_cycle(
    robot: Robot,
    plan: RobotCyclePlan,
    torque_reserve: float = 0.0,
    gridpoints_per_second: float = 2000.0,
    path_points: int = 120,
    max_rounds: int = 5,
    torque_margin: float = 0.99,
) -> RobotTimeOptimalPlan:
    """Re-time ``plan`` (a :func:`~t3kr_pin.trajectories.plan_robot_cycle` cycle of ``robot``) along its own path.

    Args:
        robot: The robot (its inverse kinematics, Jacobian, exact dynamics and limits).
        plan: Its S-curve cycle.
        torque_reserve: Fraction of the joint torque limit kept for feedback, in [0, 0.5).
        gridpoints_per_second: TOPP-RA gridpoints per second of the segment's S-curve duration.
        path_points: Spline knots per segment.
        max_rounds: Re-solves allowed per segment when the fine-grid torque check overshoots.
        torque_margin: The fraction of the reserved limit first given to toppra.

    Raises:
        PlanningError: a segment toppra cannot time (the release speed beyond the limits), or a torque check still
            failing after ``max_rounds``; TrajectoryError: a bad reserve.
    """
    check_reserve(torque_reserve)
    if not isinstance(plan, RobotCyclePlan) or not plan.segments:
        raise PlanningError(f"{robot.name}: time_optimal_robot_cycle re-times a plan_robot_cycle plan (with its segments); got "
                            f"{type(plan).__name__}")
    if plan.task.ballistic_window > 0 or plan.release_lead > 0:
        raise PlanningError(f"{robot.name}: time_optimal_robot_cycle re-times segments that end at a release; this plan's releases lie on "
                            "free-flight arcs or are commanded early (ballistic_window, release_lead), which it does not "
                            "re-time yet: plan it with the S-curve, or without them")
    ref, dt = plan.reference, plan.time_step
    axes = [{"x": 0, "y": 1, "z": 2}[a] for a in robot.task_axes]
    limit = robot.limits.joint_torque * (1.0 - torque_reserve)
    n = robot.dof
    speed = robot.limits.joint_speed
    vlim = np.tile([-1.0, 1.0], (n, 1)) * (speed if speed is not None else 1e6)
    F = np.vstack([np.eye(n), -np.eye(n)])  # |τ| within the reserved limit
    releases = {int(round(e.time / dt)): e for e in plan.events if e.kind == "release"}
    picks = {int(round(e.time / dt)): e for e in plan.events if e.kind == "pick"}
    pieces, worst, margins = [], 0.0, []
    for i0, i1 in plan.segments:
        carried = float(ref.payload[i0]) if i0 not in releases else 0.0
        if i0 in picks:
            carried = picks[i0].mass
        dyn = robot.dynamics("exact", payload=carried)
        try:
            path, length, k = _spline(robot, ref.X[i0:i1 + 1], ref.q[i0:i1 + 1], axes, path_points, dyn, limit)
        except WorkspaceError as err:
            raise PlanningError(f"{robot.name}: the segment from t = {i0 * dt:.4f} s cannot be splined: {err}") from None
        length *= k  # the spline's parameter is k s: its boundary speeds too
        sd_start = k * float(np.linalg.norm(ref.Xd[i0, axes])) if i0 in releases else 0.0
        sd_end = k * float(np.linalg.norm(ref.Xd[i1, axes])) if i1 in releases else 0.0

        def inv_dyn(q, v, a, dyn=dyn):
            return dyn.inverse_dynamics(q, v, a)

        grid_n = max(50, int(gridpoints_per_second * (i1 - i0) * dt))
        grid = 0.5 * length * (1.0 - np.cos(np.pi * np.arange(grid_n + 1) / grid_n))
        margin = torque_margin
        for _ in range(max_rounds):
            g = np.full(2 * n, limit * margin)
            cons = [constraint.JointVelocityConstraint(vlim),
                    constraint.SecondOrderConstraint(inv_dyn, lambda _q, F=F: F, lambda _q, g=g: g, n)]
            traj = algo.TOPPRA(cons, path, gridpoints=grid, parametrizer="ParametrizeConstAccel").compute_trajectory(sd_start, sd_end)
            if traj is None:
                raise PlanningError(f"{robot.name}: toppra found no feasible timing for the segment from t = {i0 * dt:.4f} s "
                                    f"(path speeds {sd_start / k:.3f} -> {sd_end / k:.3f} m/s under {limit:.4g} N m)")
            t = np.linspace(0.0, traj.duration, max(50, int(math.ceil(traj.duration / (dt / 4)))) + 1)
            q, qd, qdd = traj(t), traj(t, 1), traj(t, 2)
            peak = max(float(np.abs(dyn.inverse_dynamics(q[j], qd[j], qdd[j])).max()) for j in range(t.size))
            if peak <= limit:
                break
            margin *= 0.999 * limit / peak
        else:
            raise PlanningError(f"{robot.name}: the segment from t = {i0 * dt:.4f} s still needs {peak:.4g} N m after "
                                f"{max_rounds} re-solves (limit {limit:.4g} N m with the reserve {torque_reserve:g})")
        worst, margins = max(worst, peak), margins + [margin]
        pieces.append((i0, i1, traj, carried))
    reference, events, moving = _assemble(robot, plan, pieces)
    held = {"joint_torque_nm": robot.limits.joint_torque, "torque_reserve": float(torque_reserve), "torque_margin": min(margins),
            "joint_speed_rad_s": robot.limits.joint_speed}
    return RobotTimeOptimalPlan(robot.name, reference, events, plan.time_step, plan.duration, worst, min(margins), held, moving)


def assemble_robot_cycle(robot: Robot, plan: RobotCyclePlan, pieces) -> tuple[JointReference, list]:
    """Timed moving pieces of ``plan``'s segments on its control grid: ``(reference, events)``.

    Args:
        robot: The robot (its tool's position and rates for the reference's task columns).
        plan: The S-curve cycle the pieces re-time (its task's dwell, its events by segment end).
        pieces: ``(first, last, trajectory, payload)`` per segment of ``plan.segments``, in order: ``trajectory(t, order)``
            the joint angles [rad] / rates / accelerations at ``t`` [s] from the piece's start, with a ``duration`` [s].

    Each pick waits at rest for the first sample at or after the arrival, then dwells; the rest before a throw is
    lengthened until the throw ends on a sample (see the module docstring).
    """
    reference, events, _ = _assemble(robot, plan, pieces)
    return reference, events


def _assemble(robot, plan, pieces):
    """The re-timed segments on the control grid: rests where the robot waits for a sample, events on samples;
    ``(reference, events, moving)`` with ``moving`` the ``(start [s], trajectory)`` of each piece."""
    dt, task = plan.time_step, plan.task
    dwell = int(math.ceil(task.dwell / dt - 1e-9)) * dt
    by_index = {int(round(e.time / dt)): e for e in plan.events}
    moving, events, t = [], [], 0.0  # moving pieces (start [s], trajectory); the robot rests between them
    for _i0, i1, traj, _carried in pieces:
        end_event = by_index.get(i1)
        start = on_grid(t + traj.duration, dt) - traj.duration if end_event is not None and end_event.kind == "release" else t
        moving.append((max(start, t), traj))
        t = max(start, t) + traj.duration
        if end_event is not None and end_event.kind == "pick":
            t = on_grid(t, dt)  # the pick waits for a sample, then the dwell
            events.append(Event("pick", end_event.index, t, end_event.mass))
            t += dwell
        elif end_event is not None:
            t = round(t / dt) * dt  # on the grid by construction
            events.append(Event("release", end_event.index, t, end_event.mass))
    m = int(round(on_grid(t, dt) / dt)) + 1
    times = dt * np.arange(m)
    q, qd, qdd = np.zeros((m, robot.dof)), np.zeros((m, robot.dof)), np.zeros((m, robot.dof))
    payload = np.zeros(m)
    j = 0
    for k, tk in enumerate(times):
        while j + 1 < len(moving) and tk >= moving[j + 1][0] - 1e-12:
            j += 1  # a sample on a boundary takes the next piece's state
        start, traj = moving[j]
        if tk <= start + traj.duration + 1e-12:
            s = min(max(tk - start, 0.0), traj.duration)
            q[k], qd[k], qdd[k] = traj(s), traj(s, 1), traj(s, 2)
        else:  # at rest after the piece, waiting for the grid or dwelling
            q[k] = traj(traj.duration)
    picks = {e.index: e for e in events if e.kind == "pick"}
    for e in events:
        if e.kind == "release":
            payload[(times >= picks[e.index].time - 1e-9) & (times < e.time - 1e-9)] = e.mass
    dyn = robot.dynamics("exact")
    X, Xd = dyn.points(q, qd)
    Xdd = np.zeros_like(X)
    axes = [{"x": 0, "y": 1, "z": 2}[a] for a in robot.task_axes]
    for k in range(m):
        Xdd[k, axes] = _task_rates(robot, q[k], qd[k], qdd[k])[1]
    return JointReference(times, q, qd, qdd, X, Xd, Xdd, payload, list(events)), events, moving
