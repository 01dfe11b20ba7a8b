"""Minimum-time pick-and-throw cycles of any robot over a free path (CasADi + IPOPT on its exact dynamics).

The T3KR's free-path cycle (:mod:`.casadi_cycle`) writes its closed-form dynamics as CasADi expressions. A loaded
chain has no closed form: its actuated dynamics come from closing the loops numerically (Newton on the tree, the
idle freedoms' least-momentum projection, spherical joints on quaternions). Here that exact computation is the NLP's
function: the compiled :class:`~t3kr_pin.chain.compiled.ChainDynamics` behind CasADi callbacks, so the torque IPOPT
bounds *is* the torque the simulator and the compiled controllers compute (no second model to keep in step).

**Transcription.** The actuated joint angles are the state, in joint space (the tool's path is free): ``q, q̇, q̈``
(dof each) at ``intervals + 1`` nodes per phase and a constant joint jerk per interval, integrated exactly, so the
joint trajectory is a C² piecewise cubic. Phases as the S-curve cycle's segments: home → pick 1, then per object
throw (pick → release) and brake (release → next pick, or home). At every node and interval midpoint the joint
torque ``τ = M(q) q̈ + h(q, q̇)`` of the exact model carrying the phase's payload lies within the reserved limit
``(1 − torque_reserve) τ_max`` (times a margin the fine-grid check lowers), the joint speed within the robot's limit,
and the joints within the S-curve's range widened by :data:`JOINT_BOX_MARGIN` (the loops close there). Picks and
home are at rest at the S-curve's joint values. Each release: the tool's position ``x_r`` and velocity
``v_r = J q̇`` (the compiled closure) fly onto the target in a free flight time ``T_f`` along the task axes
(``x_r + v_r T_f + ½ g⃗ T_f² = P_f``), moving away from the pick (``v_r·(x_r − P) ≥ 10⁻³``).

**Derivatives.** ``∂τ/∂q̈ = M(q)`` exactly; ``∂τ/∂q̇`` by central differences of ``h``, which is quadratic in ``q̇``,
so the difference is exact to rounding; ``∂τ/∂q`` and the tool's derivatives by central differences over
:data:`FD_STEP` (within ~1e-8 of the terms). IPOPT runs on a limited-memory Hessian (a callback has no second
derivative).

**Objective, warm start, fall-back** as the T3KR's: the cycle time plus a small jerk regularisation, warm-started
from toppra's re-timing of the S-curve cycle under the same torque limit (:func:`.robot_toppra.time_optimal_robot_cycle`);
if IPOPT fails or ends slower than that, toppra's plan is returned with the reason in ``fell_back``.

Not here: the tool's per-axis caps (the ``same`` limit sets): held at every node they need the tool's acceleration
through the closure at each of them; the S-curve holds them.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from t3kr_pin.errors import LoopClosureError, PlanningError, TrajectoryError
from t3kr_pin.interfaces import Dynamics, Robot
from t3kr_pin.trajectories.ballistic import fly
from t3kr_pin.trajectories.robot_cycle import RobotCyclePlan, SampledRobotPlan
from t3kr_pin.trajectories.robot_toppra import RobotTimeOptimalPlan, assemble_robot_cycle, time_optimal_robot_cycle
from t3kr_pin.trajectories.toppra_cycle import check_reserve

__all__ = ["JointCubicTrajectory", "RobotOptimalCyclePlan", "minimum_time_robot_cycle", "FD_STEP", "JOINT_BOX_MARGIN"]

#: Central-difference step [rad] of the torque's and the tool's derivatives in ``q``. The closure behind each
#: evaluation stops at its Newton tolerance, so a step too small differences that noise: measured on the Delta's
#: torque, steps from 1e-4 to 3e-6 rad agree to 3e-8 relative, 1e-6 is off by 4e-6 relative.
FD_STEP = 3e-5
#: The joints stay within the S-curve cycle's range widened by this [rad] on each side: the loops close there
#: (outside it a Newton closure may fail or jump branch); a robot's own position limits would replace it.
JOINT_BOX_MARGIN = 0.3
_AXIS = {"x": 0, "y": 1, "z": 2}


class JointCubicTrajectory:
    """A phase's joint motion, piecewise cubic in time (constant joint jerk per interval), called like toppra's.

    ``traj(t)`` the angles [rad], ``traj(t, 1)`` the rates [rad/s], ``traj(t, 2)`` the accelerations [rad/s²];
    ``t`` [s] from the phase's start, a scalar or an array.

    Args:
        step: Interval length [s].
        p, v, a: Node angles [rad], rates [rad/s], accelerations [rad/s²] (intervals + 1, dof).
        j: Jerk [rad/s³] of each interval (intervals, dof).
    """

    def __init__(self, step: float, p, v, a, j):
        self.step = float(step)
        self.p, self.v, self.a, self.j = (np.asarray(x, dtype=float) for x in (p, v, a, j))

    @property
    def duration(self) -> float:
        """Length of the phase [s]."""
        return self.step * len(self.j)

    def __call__(self, t, order: int = 0):
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.floor(t / self.step).astype(int), 0, len(self.j) - 1)
        s = (t - k * self.step)[:, None]
        p, v, a, j = self.p[k], self.v[k], self.a[k], self.j[k]
        out = (p + v * s + a * s**2 / 2 + j * s**3 / 6, v + a * s + j * s**2 / 2, a + j * s)[order]
        return out[0] if scalar else out


@dataclass
class RobotOptimalCyclePlan(SampledRobotPlan):
    """A robot's minimum-time cycle over a free path: its reference on the control grid and the events on it.

    Attributes:
        robot_name, reference, events, time_step: As :class:`~.robot_cycle.SampledRobotPlan`'s.
        scurve_duration: The S-curve cycle's time [s]. warm_start_duration: toppra's [s], the warm start.
        peak_torque: The largest |joint torque| [N·m] on the check grid. torque_margin: The fraction of the reserved
            limit held at the nodes. held: The limits it held, by name with units.
        fell_back: Empty, or why toppra's plan was returned instead of IPOPT's.
        solver: ``status``, ``iterations``, ``rounds``, ``build_s``, ``solve_s`` [s].
    """

    robot_name: str
    reference: object
    events: list
    time_step: float
    scurve_duration: float
    warm_start_duration: float
    peak_torque: float
    torque_margin: float
    held: dict = field(default_factory=dict)
    fell_back: str = ""
    solver: dict = field(default_factory=dict)

    @property
    def limits(self) -> dict:
        return dict(self.held)


class _Callback(ca.Callback):
    """A numeric function of column vectors as a CasADi function, its Jacobian another callback (or none)."""

    def __init__(self, name: str, fn, sizes_in, sizes_out, jacobian=None):
        ca.Callback.__init__(self)
        self._fn, self._in, self._out, self._jac_fn = fn, tuple(sizes_in), tuple(sizes_out), jacobian
        self._jac = None  # CasADi holds no reference to the Jacobian callback: this one does
        self.construct(name, {})

    def get_n_in(self):
        return len(self._in)

    def get_n_out(self):
        return len(self._out)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(*self._in[i]) if isinstance(self._in[i], tuple) else ca.Sparsity.dense(self._in[i], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(*self._out[i]) if isinstance(self._out[i], tuple) else ca.Sparsity.dense(self._out[i], 1)

    def eval(self, args):
        values = [np.asarray(a, dtype=float).reshape(-1, order="F") for a in args]
        try:
            out = self._fn(*values)
        except LoopClosureError:  # a trial point where the loops do not close: IPOPT cuts its step back
            out = [np.full(s if isinstance(s, tuple) else (s,), np.nan) for s in self._out]
        return [ca.DM(np.asarray(o, dtype=float).reshape(s if isinstance(s, tuple) else (s, 1)))
                for o, s in zip(out, self._out)]

    def has_jacobian(self):
        return self._jac_fn is not None

    def get_jacobian(self, name, inames, onames, opts):
        sizes_in = self._in + self._out  # CasADi's Jacobian takes the inputs and the nominal outputs
        sizes_out = tuple((self._size(o), self._size(i)) for o in self._out for i in self._in)
        fn = self._jac_fn

        def jac(*values):
            return fn(*values[: len(self._in)])

        self._jac = _Callback(name, jac, sizes_in, sizes_out)
        return self._jac

    @staticmethod
    def _size(s) -> int:
        return int(np.prod(s)) if isinstance(s, tuple) else int(s)


def _torque_functions(dyn: Dynamics, n: int):
    """``(τ(q, q̇, q̈), its Jacobians)`` of the exact model ``dyn`` (see the module docstring's Derivatives)."""

    def tau(q, qd, qdd):
        M, h = dyn.mass_and_bias(q, qd)
        return [M @ qdd + h]

    def jac(q, qd, qdd):
        M, _ = dyn.mass_and_bias(q, qd)
        dq, dqd = np.zeros((n, n)), np.zeros((n, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = FD_STEP
            Mp, hp = dyn.mass_and_bias(q + e, qd)
            Mm, hm = dyn.mass_and_bias(q - e, qd)
            dq[:, k] = ((Mp - Mm) @ qdd + hp - hm) / (2 * FD_STEP)
            e[k] = 1.0  # h is quadratic in q̇: the central difference is exact whatever the step
            dqd[:, k] = (dyn.mass_and_bias(q, qd + e)[1] - dyn.mass_and_bias(q, qd - e)[1]) / 2.0
        return [dq, dqd, M]

    return tau, jac


def _tool_functions(dyn: Dynamics, n: int):
    """``(x, ẋ)(q, q̇)`` of the tool frame's origin [m, m/s] (base frame) and their Jacobians."""

    def tool(q, qd):
        x, xd = dyn.point(q, qd)
        return [x, xd]

    def jac(q, qd):
        J = np.stack([dyn.point(q, e)[1] for e in np.eye(n)], axis=1)
        dxd = np.zeros((3, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = FD_STEP
            dxd[:, k] = (dyn.point(q + e, qd)[1] - dyn.point(q - e, qd)[1]) / (2 * FD_STEP)
        return [J, np.zeros((3, n)), dxd, J]

    return tool, jac


def _phases(robot: Robot, plan: RobotCyclePlan):
    """``(kind, payload, i0, i1)`` per S-curve segment, in order (move, then throw and brake per object)."""
    dt = plan.time_step
    picks = {int(round(e.time / dt)): e for e in plan.events if e.kind == "pick"}
    releases = {int(round(e.time / dt)): e for e in plan.events if e.kind == "release"}
    phases = []
    for i0, i1 in plan.segments:
        if i1 in picks:
            kind = "move" if i0 not in releases else "brake"
        elif i1 in releases:
            kind = "throw"
        else:
            kind = "brake" if i0 in releases else "move"
        payload = picks[i0].mass if i0 in picks else float(plan.reference.payload[i0]) if i0 not in releases else 0.0
        phases.append((kind, payload, i0, i1))
    objects = len(plan.task.picks)
    if [p[0] for p in phases] != ["move"] + ["throw", "brake"] * objects:
        raise PlanningError(f"{robot.name}: the S-curve cycle's segments are {[p[0] for p in phases]}; expected a move, then "
                            "a throw and a brake per object")
    return phases


def minimum_time_robot_cycle(
    robot: Robot,
    plan: RobotCyclePlan,
    torque_reserve: float = 0.0,
    warm_start: RobotTimeOptimalPlan | None = None,
    intervals: int = 16,
    torque_margin: float = 0.99,
    jerk_weight: float = 1e-12,
    max_iter: int = 400,
    check_step: float = 5e-5,
    max_rounds: int = 4,
) -> RobotOptimalCyclePlan:
    """The minimum-time cycle of ``plan``'s task for ``robot`` over a free path (see the module docstring).

    Args:
        robot: The robot: its exact dynamics (``robot.dynamics("exact", payload)``), its tool frame, its limits.
        plan: Its S-curve cycle (:func:`~t3kr_pin.trajectories.plan_robot_cycle`): the task, the picks' joint values
            and, through toppra, the warm start.
        torque_reserve: Fraction of the joint torque limit kept for feedback, in [0, 0.5).
        warm_start: toppra's re-timing of ``plan`` under the same reserve (by default computed here).
        intervals: Constant-jerk intervals per phase (>= 4).
        torque_margin: Fraction of the reserved limit allowed at the nodes to start with; while the fine-grid check
            (``check_step`` [s]) finds more between them, it is lowered by the overshoot and IPOPT restarts from its
            last solution (``max_rounds``).
        jerk_weight: Weight of the jerk regularisation [s per (rad/s³)² s], which keeps the torque smooth.
        max_iter: IPOPT iterations per round.

    Raises:
        TrajectoryError: bad arguments. PlanningError: a robot without a tool frame or a vertical task axis, a plan
            that is not a robot's S-curve cycle, a warm start toppra cannot find, or a torque check still failing after
            ``max_rounds``.
    """
    check_reserve(torque_reserve)
    if not isinstance(plan, RobotCyclePlan) or not plan.segments:
        raise PlanningError(f"{robot.name}: minimum_time_robot_cycle starts from a plan_robot_cycle plan (with its segments); "
                            f"got {type(plan).__name__}")
    if plan.task.ballistic_window > 0 or plan.release_lead > 0:
        raise PlanningError(f"{robot.name}: minimum_time_robot_cycle re-times segments that end at a release; this plan's releases lie on "
                            "free-flight arcs or are commanded early (ballistic_window, release_lead), which it does not "
                            "re-time yet: plan it with the S-curve, or without them")
    if not (isinstance(intervals, int) and not isinstance(intervals, bool) and intervals >= 4):
        raise TrajectoryError(f"intervals = {intervals!r}; expected an integer >= 4 per phase")
    if not (0.5 <= torque_margin <= 1.0):
        raise TrajectoryError(f"torque_margin = {torque_margin!r}; expected a fraction of the limit in [0.5, 1]")
    if not (math.isfinite(jerk_weight) and jerk_weight >= 0):
        raise TrajectoryError(f"jerk_weight = {jerk_weight!r}; expected a finite weight >= 0")
    if any(plan.task.drags):
        raise PlanningError(f"{robot.name}: CasADi's free path flies its objects in vacuum (its landing is the closed-form "
                            "ballistic); with drag (motion.drag_areas) plan with the S-curve or toppra, which keep the "
                            "drag-planned releases")
    t_build = _time.perf_counter()
    if warm_start is None:
        warm_start = time_optimal_robot_cycle(robot, plan, torque_reserve=torque_reserve)
    if not warm_start.moving:
        raise PlanningError(f"{robot.name}: the warm start keeps no moving pieces (a plan read from a file?); pass toppra's "
                            "re-timing from time_optimal_robot_cycle")
    phases = _phases(robot, plan)
    task, ref, n, N = plan.task, plan.reference, robot.dof, intervals
    axes = [_AXIS[a] for a in robot.task_axes]
    limit = robot.limits.joint_torque * (1.0 - torque_reserve)
    speed = robot.limits.joint_speed
    g = np.array([0.0, 0.0, -robot.gravity])
    target = np.asarray(task.target, dtype=float)
    qlo, qhi = ref.q.min(axis=0) - JOINT_BOX_MARGIN, ref.q.max(axis=0) + JOINT_BOX_MARGIN
    # variable scales from the warm start (IPOPT sees O(1) numbers)
    warm = [traj for _, traj in warm_start.moving]
    t_all = [np.linspace(0.0, tr.duration, 4 * N + 1) for tr in warm]
    v_sc = max(1e-3, max(float(np.abs(tr(t, 1)).max()) for tr, t in zip(warm, t_all)))
    a_sc = max(1e-3, max(float(np.abs(tr(t, 2)).max()) for tr, t in zip(warm, t_all)))
    j_sc = a_sc * N / max(tr.duration for tr in warm)

    opti = ca.Opti()
    tau_max = opti.parameter()
    opti.set_value(tau_max, limit * torque_margin)
    torque_fns, keep = {}, []
    durations, states, jerks, flights, cost = [], [], [], [], 0
    for (kind, payload, i0, i1), traj in zip(phases, warm):
        if payload not in torque_fns:
            dyn = robot.dynamics("exact", payload=payload)
            tau, jac = _torque_functions(dyn, n)
            cb = _Callback(f"tau_{len(torque_fns)}", tau, (n, n, n), (n,), jac)
            keep.append(cb)
            torque_fns[payload] = cb.map(2 * N + 1, "serial")
        T = opti.variable()
        P, Vs, As, Js = opti.variable(n, N + 1), opti.variable(n, N + 1), opti.variable(n, N + 1), opti.variable(n, N)
        V, A, J = v_sc * Vs, a_sc * As, j_sc * Js
        h = T / N
        opti.subject_to(opti.bounded(0.2 * traj.duration, T, 5.0 * traj.duration))
        opti.subject_to(P[:, 1:] == P[:, :-1] + V[:, :-1] * h + A[:, :-1] * h**2 / 2 + J * h**3 / 6)
        opti.subject_to(Vs[:, 1:] == (V[:, :-1] + A[:, :-1] * h + J * h**2 / 2) / v_sc)
        opti.subject_to(As[:, 1:] == (A[:, :-1] + J * h) / a_sc)
        hm = h / 2
        Pm = P[:, :-1] + V[:, :-1] * hm + A[:, :-1] * hm**2 / 2 + J * hm**3 / 6
        Vm = V[:, :-1] + A[:, :-1] * hm + J * hm**2 / 2
        Am = A[:, :-1] + J * hm
        Qp, Qdp, Qddp = ca.horzcat(P, Pm), ca.horzcat(V, Vm), ca.horzcat(A, Am)
        torque = torque_fns[payload](Qp, Qdp, Qddp)
        opti.subject_to(opti.bounded(-1.0, ca.vec(torque) / tau_max, 1.0))
        if speed is not None:
            opti.subject_to(opti.bounded(-speed / v_sc, ca.vec(Qdp) / v_sc, speed / v_sc))
        for k in range(n):
            opti.subject_to(opti.bounded(qlo[k], Qp[k, :], qhi[k]))
        # a pick or home is a rest: every phase starts at one but the brake, and ends at one but the throw
        for node, index, rest in ((0, i0, kind != "brake"), (N, i1, kind != "throw")):
            if rest:
                opti.subject_to(P[:, node] == ref.q[index])  # a pick or home: at rest at the S-curve's joint values
                opti.subject_to(Vs[:, node] == 0)
                opti.subject_to(As[:, node] == 0)
        cost += h * ca.sumsqr(J)
        durations.append(T)
        states.append((P, Vs, As))
        jerks.append(Js)
        tn = np.linspace(0.0, traj.duration, N + 1)
        opti.set_initial(T, traj.duration)
        opti.set_initial(P, traj(tn).T)
        opti.set_initial(Vs, traj(tn, 1).T / v_sc)
        opti.set_initial(As, traj(tn, 2).T / a_sc)
        opti.set_initial(Js, np.diff(traj(tn, 2), axis=0).T / (traj.duration / N) / j_sc)
    tool, tool_jac = _tool_functions(robot.dynamics("exact"), n)
    tool_cb = _Callback("tool", tool, (n, n), (3, 3), tool_jac)
    keep.append(tool_cb)
    for k in range(len(task.picks)):
        (Pt, Vt, At), (Pb, Vb, Ab) = states[1 + 2 * k], states[2 + 2 * k]
        opti.subject_to(Pb[:, 0] == Pt[:, N])
        opti.subject_to(Vb[:, 0] == Vt[:, N])
        opti.subject_to(Ab[:, 0] == At[:, N])
        x_r, v_r = tool_cb(Pt[:, N], v_sc * Vt[:, N])
        Tf = opti.variable()
        flights.append(Tf)
        opti.subject_to(opti.bounded(0.05, Tf, 3.0))
        for a in axes:
            opti.subject_to(x_r[a] + v_r[a] * Tf + 0.5 * g[a] * Tf**2 == target[a])
        opti.subject_to(ca.dot(v_r, x_r - np.asarray(task.picks[k], float)) >= 1e-3)
        opti.set_initial(Tf, task.flight_time)
    cycle = sum(durations)
    opti.minimize(cycle + jerk_weight * cost)
    opti.solver("ipopt", {"print_time": False},
                {"max_iter": max_iter, "print_level": 0, "sb": "yes", "tol": 1e-8, "acceptable_tol": 1e-6,
                 "hessian_approximation": "limited-memory"})
    build_s = _time.perf_counter() - t_build
    t_solve = _time.perf_counter()
    moving_warm = sum(tr.duration for tr in warm)
    fell_back, status, iterations, rounds, margin = "", "", 0, 0, torque_margin
    while True:
        rounds += 1
        try:
            sol = opti.solve()
            value, status = sol.value, opti.stats()["return_status"]
        except RuntimeError:
            value, status = None, opti.stats()["return_status"]
            fell_back = f"IPOPT did not converge ({status})"
        iterations += int(opti.stats().get("iter_count", 0))
        if value is not None and float(value(cycle)) > moving_warm:
            fell_back = f"IPOPT's cycle ({float(value(cycle)):.4f} s of motion) is slower than toppra's ({moving_warm:.4f} s)"
        if fell_back:
            break
        pieces = []
        for (_kind, payload, i0, i1), T, (P, Vs, As), Js in zip(phases, durations, states, jerks):
            Tv = float(value(T))
            tr = JointCubicTrajectory(Tv / N, np.array(value(P)).reshape(n, -1).T, v_sc * np.array(value(Vs)).reshape(n, -1).T,
                                      a_sc * np.array(value(As)).reshape(n, -1).T, j_sc * np.array(value(Js)).reshape(n, -1).T)
            pieces.append((i0, i1, tr, payload))
        peak = _peak_torque(robot, pieces, check_step)
        if peak <= limit:
            break
        if rounds > max_rounds:
            raise PlanningError(f"{robot.name}: minimum_time_robot_cycle: the torque between the nodes still reaches "
                                f"{peak:.4g} N m after {max_rounds} restarts (reserved limit {limit:.4g} N m); raise intervals")
        margin *= 0.999 * limit / peak
        opti.set_value(tau_max, limit * margin)
        opti.set_initial(sol.value_variables())
    solver = {"status": status, "iterations": iterations, "rounds": rounds, "build_s": build_s,
              "solve_s": _time.perf_counter() - t_solve}
    held = {"joint_torque_nm": robot.limits.joint_torque, "torque_reserve": float(torque_reserve),
            "joint_speed_rad_s": speed, "joint_box_margin_rad": JOINT_BOX_MARGIN}
    if fell_back:
        return RobotOptimalCyclePlan(robot.name, warm_start.reference, list(warm_start.events), warm_start.time_step,
                                     plan.duration, warm_start.duration, warm_start.peak_torque, warm_start.torque_margin,
                                     {**held, "torque_margin": warm_start.torque_margin}, fell_back, solver)
    reference, events = assemble_robot_cycle(robot, plan, pieces)
    _check_landing(robot, reference, events, plan)
    return RobotOptimalCyclePlan(robot.name, reference, events, plan.time_step, plan.duration, warm_start.duration, peak,
                                 margin, {**held, "torque_margin": margin}, "", solver)


def _peak_torque(robot: Robot, pieces, check_step: float) -> float:
    """The largest |joint torque| [N·m] of the exact model along ``pieces`` on a ``check_step`` [s] grid."""
    worst = 0.0
    for _i0, _i1, tr, payload in pieces:
        dyn = robot.dynamics("exact", payload=payload)
        t = np.linspace(0.0, tr.duration, max(8, int(math.ceil(tr.duration / check_step))) + 1)
        q, qd, qdd = tr(t), tr(t, 1), tr(t, 2)
        for k in range(t.size):
            worst = max(worst, float(np.abs(dyn.inverse_dynamics(q[k], qd[k], qdd[k])).max()))
    return worst


def _check_landing(robot: Robot, reference, events, plan: RobotCyclePlan, tolerance: float = 1e-4) -> None:
    """Each sampled release state flies onto the target within ``tolerance`` [m] (IPOPT's constraint, re-checked on
    the assembled reference: the compiled closure at the release sample, the exact flight)."""
    dt, target = plan.time_step, np.asarray(plan.task.target, dtype=float)
    for e in events:
        if e.kind != "release":
            continue
        k = int(round(e.time / dt))
        miss = fly(reference.X[k], reference.Xd[k], target, plan.task.gravity).miss
        if not miss <= tolerance:
            raise PlanningError(f"{robot.name}: object {e.index} of the free-path cycle lands {miss * 1e3:.3f} mm from the "
                                f"target (tolerance {tolerance * 1e3:g} mm): IPOPT's release does not hold")
