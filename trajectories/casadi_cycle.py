"""Minimum-time pick-and-throw cycles over a free path (CasADi + IPOPT).

toppra (:mod:`.toppra_cycle`) re-times the S-curve's own path. Here the path is free: the whole
cycle — home → pick 1, then per object throw (pick → release) and brake (release → next
pick, or home) — is one optimal-control problem with a free duration per phase, solved by
IPOPT from the casadi wheel.

**Transcription.** The TCP position is the state, with ψ ≡ 0 as in the S-curve plan:
``p, v, a`` (3 each, base frame) at ``intervals + 1`` nodes per phase, and a constant jerk
``j`` per interval, integrated exactly (``p⁺ = p + v h + a h²/2 + j h³/6``, …), so the
trajectory is a C² piecewise cubic and the kinematics have no discretisation error. The
joint torques come from the exact closed-form dynamics written in CasADi
(:func:`t3kr_pin.t3kr.symbolic.tcp_inverse_dynamics`, with each phase's payload) and
are bounded at every node and interval midpoint, as are the joint speeds and accelerations
and the reachability of the pose; the same limits as toppra's: motor torque ``N τ_max`` times
``torque_margin``, motor speed / N, :attr:`~t3kr_pin.params.T3KRParams.joint_acceleration_limit`.
Optionally (``tcp_limits``) the S-curve's per-axis velocity and acceleration caps hold at the
nodes and midpoints too, and its jerk cap bounds ``j`` exactly. Every node and midpoint
stays in the S-curve's path box; each release lies in the workspace box, moves away from its pick
(``v_r·(p_r − P) ≥ 10⁻³``) and lands on the target after a free flight time ``T_f``
(``p_r + v_r T_f + ½ g⃗ T_f² = P_f``). The picks and home are at rest, the dwell at each pick
is the S-curve's.

**Objective.** ``Σ T_phase + w Σ h |j|²``: the cycle time, plus a small jerk regularisation
``w = jerk_weight`` that keeps the torque smooth enough to track (without it the optimum is
bang-bang in jerk).

**Warm start and fall-back.** The initial guess is toppra's re-timing of the S-curve under
the same limits or, with the jerk cap held (which toppra breaks), the S-curve itself, sampled
at the nodes. If IPOPT does not converge, or converges to a cycle
slower than that warm start, the warm start is returned (``fell_back`` says why): the result
is never slower than its warm start.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from t3kr_pin.errors import PlanningError, TrajectoryError
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.closed_form import ClosedFormDynamics
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.symbolic import loop_form
from t3kr_pin.trajectories.cycle import FreeFlight, Hold, PickAndThrowPlan, window_steps
from t3kr_pin.trajectories.limits import Limits
from t3kr_pin.trajectories.plan import CONTROL_PERIOD
from t3kr_pin.trajectories.release import Release
from t3kr_pin.trajectories.timed_cycle import SegmentTrajectory, TcpTrajectory, TimedCyclePlan, TimedPiece, assemble, peak_torque
from t3kr_pin.trajectories.toppra_cycle import TimeOptimalPlan, check_release_bound, check_reserve, time_optimal_cycle

__all__ = ["CubicTcpTrajectory", "OptimalCyclePlan", "minimum_time_cycle"]

# variable scales (IPOPT sees O(1) numbers): acceleration [m/s²] and jerk [m/s³] per unit
_A_SCALE, _J_SCALE = 10.0, 1000.0
# joint accelerations [rad/s²] and loop multipliers [N/m] per unit
_QDD_SCALE, _LAM_SCALE = 100.0, 100.0
#: Least ``−w_i·b′_i / (L l)`` (the sine of the elbow's angle from the serial singularity) along the
#: path: sin(acos(1 − μ)) for the inverse kinematics' margin μ = 1e-3 on the cosine.
_SERIAL_MIN = float(np.sqrt(1.0 - (1.0 - 1e-3) ** 2))


class CubicTcpTrajectory(TcpTrajectory):
    """A phase's TCP motion, piecewise cubic in time (constant jerk per interval), seen as a joint trajectory.

    Called like toppra's trajectories: ``traj(t)`` the angles ``q`` [rad], ``traj(t, 1)`` the
    rates [rad/s], ``traj(t, 2)`` the accelerations [rad/s²] (through the closed-form inverse
    kinematics and Jacobian); ``t`` [s] from the phase's start, a scalar or an array.

    Args:
        kinematics: The robot's kinematics.
        step: Interval length [s].
        p, v, a: Node positions [m], velocities [m/s], accelerations [m/s²] (n + 1, 3), base frame.
        j: Jerk [m/s³] of each interval (n, 3).
    """

    def __init__(self, kinematics: T3KRKinematics, step: float, p, v, a, j):
        self.kinematics, self.step = kinematics, float(step)
        self.p, self.v, self.a, self.j = (np.asarray(x, dtype=float) for x in (p, v, a, j))

    @property
    def duration(self) -> float:
        """Length of the phase [s]."""
        return self.step * len(self.j)

    def tcp(self, t):
        """``(X, Ẋ, Ẍ)`` (n, 4) [m, m/s, m/s²; ψ = 0] at times ``t`` [s] from the phase's start."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.floor(t / self.step).astype(int), 0, len(self.j) - 1)
        s = (t - k * self.step)[:, None]
        p, v, a, j = self.p[k], self.v[k], self.a[k], self.j[k]
        X, Xd, Xdd = (np.zeros((len(t), 4)) for _ in range(3))
        X[:, :3] = p + v * s + a * s**2 / 2 + j * s**3 / 6
        Xd[:, :3] = v + a * s + j * s**2 / 2
        Xdd[:, :3] = a + j * s
        return X, Xd, Xdd

@dataclass
class OptimalCyclePlan(TimedCyclePlan):
    """A minimum-time cycle over a free path (a :class:`~.timed_cycle.TimedCyclePlan`, as toppra's is).

    Attributes:
        pieces, events, scurve_duration, peak_torque, torque_margin, time_step, alignment_padding:
            As in :class:`~.timed_cycle.TimedCyclePlan`: the timed pieces (each moving one a
            :class:`CubicTcpTrajectory`), the pick and release events, the S-curve's cycle time [s],
            the largest joint torque [N·m] on the check grid, the fraction of the torque limit
            allowed at the nodes, the control period [s] of the grid the events lie on and the
            dwell [s] the alignment added.
        releases: The optimised releases (:class:`~.release.Release`: point [m], velocity [m/s],
            flight time [s], throw and brake durations [s]).
        kinematics, held: The kinematics that sample it and the limits it held (see :attr:`limits`).
        warm_start_duration: The warm start's cycle time [s] (toppra under the same limits, or the S-curve).
        fell_back: Empty, or why the warm start was returned instead of IPOPT's solution.
        solver: ``status``, ``iterations``, ``build_s`` (building the problem [s]), ``solve_s``
            (IPOPT [s]) and ``eval_s`` (the part of it spent evaluating the problem's functions
            and derivatives [s]).
    """

    warm_start_duration: float = float("nan")
    fell_back: str = ""
    solver: dict = field(default_factory=dict)


def _tcp_of(kinematics, piece: TimedPiece, t):
    """``(X, Ẋ, Ẍ)`` (n, 4) of any timed piece at times ``t`` [s] from its start."""
    tr = piece.trajectory
    if hasattr(tr, "tcp"):
        return tr.tcp(t)
    q, qd, qdd = tr(t), tr(t, 1), tr(t, 2)
    X = kinematics.forward_kinematics_batch(q)
    J = kinematics.jacobian(q, X)
    return X, np.einsum("nij,nj->ni", J, qd), np.einsum("nij,nj->ni", J, qdd) + kinematics.acceleration_bias(q, qd, X)


def _scurve_pieces(kinematics, plan: PickAndThrowPlan) -> list[TimedPiece]:
    """The S-curve plan's moving segments as timed pieces (move, then throw, its free-flight arc if any, and brake per
    pick), in order."""
    segments = [p for p in plan.pieces if not isinstance(p, Hold)]
    per_pick = ["throw", "flight", "brake"] if any(isinstance(p, FreeFlight) for p in segments) else ["throw", "brake"]
    kinds = ["move"] + per_pick * len(plan.spec.picks)
    return [
        TimedPiece(kind, float(seg.duration), 0.0, SegmentTrajectory(kinematics, seg), None, seg.duration,
                   release_at=seg.release_time if isinstance(seg, FreeFlight) else None)
        for kind, seg in zip(kinds, segments)
    ]


def _phases(pieces, plan: PickAndThrowPlan):
    """The moving phases of the warm start's ``pieces`` in order, as ``(kind, payload, start, end, piece)``;
    ``start``/``end`` a rest point (3,), or ``None`` at a release."""
    spec = plan.spec
    rests = [np.asarray(spec.home, float)] + [np.asarray(p, float) for p in spec.picks] + [np.asarray(spec.home, float)]
    phases, k = [], 0
    for piece in pieces:
        if piece.kind == "hold":
            continue
        if piece.kind == "move":
            phases.append(("move", 0.0, rests[0], rests[1], piece))
        elif piece.kind == "throw":
            phases.append(("throw", float(spec.masses[k]), rests[k + 1], None, piece))
        elif piece.kind == "flight":
            phases.append(("flight", float(spec.masses[k]), None, None, piece))
        else:
            phases.append(("brake", 0.0, None, rests[k + 2], piece))
            k += 1
    kinds = [p[0] for p in phases]
    per_pick = ["throw", "flight", "brake"] if spec.ballistic_window > 0 else ["throw", "brake"]
    if kinds != ["move"] + per_pick * len(spec.picks):
        raise PlanningError(f"warm start pieces {kinds}; expected move, then {', '.join(per_pick)} per pick")
    return phases


def minimum_time_cycle(
    kinematics: T3KRKinematics,
    plan: PickAndThrowPlan,
    dynamics: ClosedFormDynamics,
    params: T3KRParams | None = None,
    tcp_limits: Limits | None = None,
    hold_jerk: bool = False,
    warm_start: TimeOptimalPlan | None = None,
    intervals: int = 24,
    torque_margin: float = 0.99,
    jerk_weight: float = 1e-10,
    time_step: float | None = CONTROL_PERIOD,
    max_iter: int = 3000,
    check_step: float = 2e-5,
    torque_reserve: float = 0.0,
    jerk_cap: float | None = None,
    release_acceleration: float | None = None,
    max_rounds: int = 4,
) -> OptimalCyclePlan:
    """The minimum-time cycle of ``plan``'s task over a free path (see the module docstring).

    Args:
        kinematics: The robot's closed-form kinematics.
        plan: The S-curve plan: its task (home, picks, masses, target, dwell, path box) and,
            through toppra, the warm start.
        dynamics: The closed-form model whose torque is bounded (its payload is ignored: each
            phase carries its object).
        params: Limits (motor torque and speed through the gear ratio, joint acceleration); default
            :class:`T3KRParams`.
        tcp_limits: The S-curve's per-axis TCP velocity and acceleration caps, or ``None`` for
            torque and joint limits only.
        hold_jerk: Also hold ``tcp_limits``' jerk cap (toppra cannot: the warm start is then
            the S-curve plan itself, which holds every cap).
        warm_start: toppra's re-timing of ``plan`` under the same limits (unaligned,
            ``time_step=None``) or the S-curve plan; by default toppra's, or the S-curve's with
            ``hold_jerk``.
        intervals: Constant-jerk intervals per phase.
        torque_margin: Fraction of the reserved limit ``(1 − torque_reserve) N τ_max`` allowed at
            the nodes and midpoints to start with. The result is checked on ``check_step``; while
            its torque between the nodes exceeds the reserved limit, the bound at the nodes is
            lowered by the overshoot and IPOPT restarts from its last solution (``max_rounds``).
        jerk_weight: ``w`` of the jerk regularisation [s per (m/s³)² s].
        time_step: The control period [s]: picks and releases then fall on its grid (the dwell
            is padded as in :func:`~.toppra_cycle.time_optimal_cycle`).
        max_iter: IPOPT iterations.
        check_step: Time step [s] of the torque check of the result.
        torque_reserve: Fraction of the motor torque kept for feedback, in [0, 0.5) (see ``torque_margin``).
        jerk_cap: Per-axis TCP jerk bound [m/s³] (base frame), held exactly (the jerk is constant
            per interval); with ``hold_jerk`` the smaller of it and the S-curve's. ``None``: none.
        release_acceleration: Release smoothness: ``|ẍ|, |ÿ|, |z̈| ≤`` this [m/s²] at each
            release node (the acceleration is continuous there, and with a jerk cap ``J`` it stays
            within ``release_acceleration + J |t − t_r|`` around it). ``None``: no such bound.
        max_rounds: IPOPT restarts allowed by the torque check.

    Raises:
        TrajectoryError: bad arguments (``intervals``, ``torque_margin``, ``jerk_weight``, ``torque_reserve``,
            ``jerk_cap``, ``release_acceleration``, ``hold_jerk`` without ``tcp_limits``, a dynamics model that is
            not closed-form).
        PlanningError: the warm start cannot be planned, or the torque check still fails after ``max_rounds``.
    """
    params = params or T3KRParams()
    check_reserve(torque_reserve)
    check_release_bound(release_acceleration, 1.0)
    arcs = plan.spec.ballistic_window > 0
    if arcs and release_acceleration is not None:
        raise TrajectoryError("release_acceleration: this plan's TCP follows a free-flight arc at each release "
                              "(CycleSpec.ballistic_window), whose acceleration is gravity; bound one or the other, not both")
    if arcs and isinstance(intervals, int) and intervals % 2:
        raise TrajectoryError(f"intervals = {intervals}: with a free-flight arc at each release the release is the arc's middle "
                              "node; expected an even number")
    if jerk_cap is not None and not (isinstance(jerk_cap, (int, float)) and np.isfinite(jerk_cap) and jerk_cap > 0):
        raise TrajectoryError(f"jerk_cap = {jerk_cap!r} m/s^3; expected a per-axis bound > 0 (or None)")
    held = {
        "motor_torque_nm": params.motor_torque_limit, "gear_ratio": params.gear_ratio, "torque_reserve": float(torque_reserve),
        "torque_margin": float(torque_margin),
        "motor_speed_rad_s": params.motor_speed_limit, "joint_acceleration_rad_s2": params.joint_acceleration_limit,
    }
    jerk_bound = jerk_cap
    if tcp_limits is not None:
        held.update(tcp_velocity_per_axis_m_s=tcp_limits.velocity, tcp_acceleration_per_axis_m_s2=tcp_limits.acceleration)
        if hold_jerk:
            jerk_bound = tcp_limits.jerk if jerk_cap is None else min(jerk_cap, tcp_limits.jerk)
    if jerk_bound is not None:
        held["tcp_jerk_per_axis_m_s3"] = float(jerk_bound)
    if release_acceleration is not None:
        held["release_acceleration_per_axis_m_s2"] = float(release_acceleration)
    if not isinstance(dynamics, ClosedFormDynamics):
        raise TrajectoryError(
            f"minimum_time_cycle needs the closed-form model (robot.dynamics('exact', backend='closed_form') or "
            f"'codourey'), got {type(dynamics).__name__}"
        )
    if hold_jerk and tcp_limits is None:
        raise TrajectoryError("hold_jerk=True needs tcp_limits (the jerk cap is theirs); got tcp_limits=None")
    if not (isinstance(intervals, int) and intervals >= 4):
        raise TrajectoryError(f"intervals = {intervals!r}; expected an integer >= 4 per phase")
    if not (0.5 <= torque_margin <= 1.0):
        raise TrajectoryError(f"torque_margin = {torque_margin!r}; expected a fraction of the limit in [0.5, 1]")
    if not (np.isfinite(jerk_weight) and jerk_weight >= 0):
        raise TrajectoryError(f"jerk_weight = {jerk_weight!r}; expected a finite weight >= 0")
    t_build = _time.perf_counter()
    if warm_start is None:  # toppra under the same limits; with the jerk cap held, the S-curve (toppra breaks it)
        warm_start = plan if hold_jerk else time_optimal_cycle(kinematics, plan, dynamics, params, tcp_limits=tcp_limits,
                                                               time_step=None, torque_reserve=torque_reserve)
    warm_pieces = _scurve_pieces(kinematics, warm_start) if isinstance(warm_start, PickAndThrowPlan) else warm_start.pieces
    warm_duration = warm_start.duration
    phases = _phases(warm_pieces, plan)
    spec = plan.spec
    n = intervals
    loop = loop_form(dynamics).map(2 * n + 1)
    lo, hi = kinematics.workspace_box()
    margin = np.array([spec.path_margin, spec.path_margin, spec.path_margin / 2])
    plo, phi = lo[:3] - margin, hi[:3] + margin
    reserved = params.joint_torque_limit * (1.0 - torque_reserve)
    qd_max = params.motor_speed_limit / params.gear_ratio
    qdd_max = params.joint_acceleration_limit
    g = params.gravity
    F = np.asarray(spec.target, float)

    opti = ca.Opti()
    tau_max = opti.parameter()  # the bound at the nodes [N·m], lowered by the torque check
    opti.set_value(tau_max, reserved * torque_margin)
    durations, states, jerks, flights, cost_jerk = [], [], [], [], 0
    for kind, payload, start, end, piece in phases:
        T = opti.variable()
        P, V, A = opti.variable(3, n + 1), opti.variable(3, n + 1), opti.variable(3, n + 1)
        Js = opti.variable(3, n)
        a, j = _A_SCALE * A, _J_SCALE * Js
        h = T / n
        opti.subject_to(opti.bounded(0.2 * piece.duration, T, 5.0 * piece.duration))
        opti.subject_to(P[:, 1:] == P[:, :-1] + V[:, :-1] * h + a[:, :-1] * h**2 / 2 + j * h**3 / 6)
        opti.subject_to(V[:, 1:] == V[:, :-1] + a[:, :-1] * h + j * h**2 / 2)
        opti.subject_to(a[:, 1:] == a[:, :-1] + j * h)
        # the limits hold at every node and interval midpoint (the state there is exact: constant jerk)
        hm = h / 2
        Pm = P[:, :-1] + V[:, :-1] * hm + a[:, :-1] * hm**2 / 2 + j * hm**3 / 6
        Vm = V[:, :-1] + a[:, :-1] * hm + j * hm**2 / 2
        Am = a[:, :-1] + j * hm
        Pp, Vp, Ap = ca.horzcat(P, Pm), ca.horzcat(V, Vm), ca.horzcat(a, Am)
        zero = ca.MX.zeros(1, 2 * n + 1)
        Q, Qd = opti.variable(4, 2 * n + 1), opti.variable(4, 2 * n + 1)
        Qdd_s, Lam_s = opti.variable(4, 2 * n + 1), opti.variable(4, 2 * n + 1)
        closure, balance, tau, serial, _ = loop(
            ca.vertcat(Pp, zero), ca.vertcat(Vp, zero), ca.vertcat(Ap, zero), Q, Qd, _QDD_SCALE * Qdd_s,
            _LAM_SCALE * Lam_s, payload,
        )
        opti.subject_to(ca.vec(closure) == 0)
        opti.subject_to(ca.vec(balance) == 0)
        opti.subject_to(opti.bounded(-1.0, ca.vec(tau) / tau_max, 1.0))
        opti.subject_to(opti.bounded(-qd_max, ca.vec(Qd), qd_max))
        opti.subject_to(opti.bounded(-qdd_max / _QDD_SCALE, ca.vec(Qdd_s), qdd_max / _QDD_SCALE))
        opti.subject_to(ca.vec(serial) >= _SERIAL_MIN)
        if tcp_limits is not None:
            opti.subject_to(opti.bounded(-tcp_limits.velocity, ca.vec(Vp), tcp_limits.velocity))
            opti.subject_to(opti.bounded(-tcp_limits.acceleration, ca.vec(Ap), tcp_limits.acceleration))
        if jerk_bound is not None:
            opti.subject_to(opti.bounded(-jerk_bound / _J_SCALE, Js, jerk_bound / _J_SCALE))
        for k in range(3):
            opti.subject_to(opti.bounded(plo[k], Pp[k, :], phi[k]))
        if kind == "flight":  # the object's own arc: its timing, gravity for acceleration, no jerk
            opti.subject_to(T == piece.duration)
            opti.subject_to(ca.vec(Js) == 0)
            opti.subject_to(A[:, 0] == np.array([0.0, 0.0, -g]) / _A_SCALE)
        for node, point in ((0, start), (n, end)):
            if point is not None:  # a pick or home: at rest
                opti.subject_to(P[:, node] == point)
                opti.subject_to(V[:, node] == 0)
                opti.subject_to(A[:, node] == 0)
        cost_jerk += h * ca.sumsqr(j)
        durations.append(T)
        states.append((P, V, A))
        jerks.append(Js)
        # warm start
        # warm start: the piece's state at the nodes and midpoints (jerk by differences)
        tq = np.concatenate([np.linspace(0.0, piece.duration, n + 1), (np.arange(n) + 0.5) * piece.duration / n])
        Xq, Xd0, Xdd0 = _tcp_of(kinematics, piece, tq)
        q0 = kinematics.inverse_kinematics(Xq)
        Jq = kinematics.jacobian(q0, Xq)
        qd0 = np.linalg.solve(Jq, Xd0[..., None])[..., 0]
        qdd0 = np.linalg.solve(Jq, (Xdd0 - kinematics.acceleration_bias(q0, qd0, Xq))[..., None])[..., 0]
        lam0 = np.array(loop(Xq.T, Xd0.T, Xdd0.T, q0.T, qd0.T, qdd0.T, np.zeros((4, 2 * n + 1)), payload)[4])
        opti.set_initial(T, piece.duration)
        opti.set_initial(P, Xq[: n + 1, :3].T)
        opti.set_initial(V, Xd0[: n + 1, :3].T)
        opti.set_initial(A, Xdd0[: n + 1, :3].T / _A_SCALE)
        opti.set_initial(Js, np.diff(Xdd0[: n + 1, :3], axis=0).T / (piece.duration / n) / _J_SCALE)
        opti.set_initial(Q, q0.T)
        opti.set_initial(Qd, qd0.T)
        opti.set_initial(Qdd_s, qdd0.T / _QDD_SCALE)
        opti.set_initial(Lam_s, lam0 / _LAM_SCALE)
    # releases: continuity between each throw and its brake, the landing, the direction
    stride = 3 if arcs else 2
    for k in range(len(spec.picks)):
        (Pt, Vt, At), (Pb, Vb, Ab) = states[1 + stride * k], states[stride * (k + 1)]
        if arcs:  # throw -> arc -> brake, continuous; the release is the arc's middle node
            Pf_, Vf_, Af_ = states[2 + stride * k]
            for (P0, V0, A0), (P1, V1, A1) in (((Pt, Vt, At), (Pf_, Vf_, Af_)), ((Pf_, Vf_, Af_), (Pb, Vb, Ab))):
                opti.subject_to(P1[:, 0] == P0[:, n])
                opti.subject_to(V1[:, 0] == V0[:, n])
                opti.subject_to(A1[:, 0] == A0[:, n])
            pr, vr = Pf_[:, n // 2], Vf_[:, n // 2]
        else:
            pr, vr = Pt[:, n], Vt[:, n]
            opti.subject_to(Pb[:, 0] == pr)
            opti.subject_to(Vb[:, 0] == vr)
            opti.subject_to(Ab[:, 0] == At[:, n])
        if release_acceleration is not None:
            opti.subject_to(opti.bounded(-release_acceleration / _A_SCALE, At[:, n], release_acceleration / _A_SCALE))
        Tf = opti.variable()
        flights.append(Tf)
        opti.subject_to(opti.bounded(0.05, Tf, 3.0))
        drag = float(spec.drags[k]) if spec.drags else 0.0
        if drag > 0:  # the flight against the air: RK4 of p'' = g - k |v| v, to 1e-9 m of fly()'s
            opti.subject_to(_drag_flight(pr, vr, Tf, g, drag) == ca.DM(F))
        else:
            opti.subject_to(pr[0] + vr[0] * Tf == F[0])
            opti.subject_to(pr[1] + vr[1] * Tf == F[1])
            opti.subject_to(pr[2] + vr[2] * Tf - 0.5 * g * Tf**2 == F[2])
        P_pick = np.asarray(spec.picks[k], float)
        opti.subject_to(ca.dot(vr, pr - P_pick) >= 1e-3)
        for a_ in range(3):
            opti.subject_to(opti.bounded(lo[a_], pr[a_], hi[a_]))
        opti.set_initial(Tf, plan.releases[k].flight_time)
    cycle = sum(durations)
    opti.minimize(cycle + jerk_weight * cost_jerk)
    # expand: the MX graph (the mapped loop form) becomes one SX expression graph before IPOPT runs. Measured on
    # scenario 2's same-jerk cycle (reserve 0.2, 24 intervals): the function and derivative evaluations 12.4 -> 0.64 s,
    # the solve 16.3 -> 8.0 s, the same 55 iterations and the same cycle (1.000200 s)
    opti.solver("ipopt", {"print_time": False, "expand": True},
                {"max_iter": max_iter, "print_level": 0, "sb": "yes", "tol": 1e-8})
    build_s = _time.perf_counter() - t_build
    t_solve = _time.perf_counter()
    fell_back, status, iterations, rounds, margin = "", "", 0, 0, torque_margin
    moving_warm = sum(p[4].duration for p in phases)  # the warm start's motion, without its dwell
    warm_items, broken = None, None

    def warm_broken() -> list:
        """The limits the warm start does not hold (a faster warm start that breaks one is no fall-back)."""
        nonlocal warm_items, broken
        if broken is None:
            warm_items = _items([p[4] for p in phases], plan, dynamics, check_step, kinematics)
            broken = [name for name, bad in (
                ("the reserved torque", warm_items[1] > reserved * (1 + 1e-9)),
                ("jerk_cap", jerk_cap is not None and not (isinstance(warm_start, PickAndThrowPlan) and spec.limits.jerk <= jerk_cap)),
                ("release_acceleration", release_acceleration is not None and not isinstance(warm_start, PickAndThrowPlan)),
            ) if bad]
        return broken

    while True:
        rounds += 1
        try:
            sol = opti.solve()
            value = sol.value
            status = opti.stats()["return_status"]
        except RuntimeError:
            status = opti.stats()["return_status"]
            value, fell_back = None, f"IPOPT did not converge ({status})"
        iterations += int(opti.stats().get("iter_count", 0))
        if value is not None and float(value(cycle)) > moving_warm and not warm_broken():
            fell_back = f"IPOPT's cycle ({float(value(cycle)):.4f} s of motion) is slower than its warm start's ({moving_warm:.4f} s)"
        if fell_back:
            break
        pieces, releases = _solution(kinematics, phases, durations, states, jerks, flights, value, n, len(spec.picks))
        items = _items(pieces, plan, dynamics, check_step, kinematics)
        if items[1] <= reserved:
            break
        if rounds > max_rounds:
            raise PlanningError(
                f"minimum_time_cycle: the torque between the nodes still reaches {items[1] / params.gear_ratio:.3f} N m at "
                f"the motor after {max_rounds} restarts (reserved limit {reserved / params.gear_ratio:.3f} N m = "
                f"(1 - {torque_reserve:g}) x {params.motor_torque_limit} N m); raise intervals"
            )
        margin *= 0.999 * reserved / items[1]  # lower the nodes' bound by the overshoot, restart from the solution
        opti.set_value(tau_max, reserved * margin)
        opti.set_initial(sol.value_variables())
    solve_s = _time.perf_counter() - t_solve
    stats = opti.stats()
    eval_s = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))  # CasADi's function and derivative evaluations
    solver = {"status": status, "iterations": iterations, "build_s": build_s, "solve_s": solve_s, "eval_s": float(eval_s),
              "rounds": rounds}
    if fell_back:  # the warm start itself, aligned to the control grid like any result, if it holds the limits
        releases = warm_start.releases if not isinstance(warm_start, PickAndThrowPlan) else list(plan.releases)
        if warm_broken():
            raise PlanningError(f"minimum_time_cycle: {fell_back}, and its warm start does not hold {' and '.join(broken)}; "
                                "try more intervals or looser limits")
        return _result(warm_items, plan, kinematics, time_step, held, torque_margin, list(releases), warm_duration, fell_back,
                       solver)
    return _result(items, plan, kinematics, time_step, held, margin, releases, warm_duration, "", solver)


#: RK4 steps of a drag flight in the NLP (a 0.3 s flight: 7.5 ms steps; measured 2e-12 m from fly() at 0.024 1/m)
DRAG_STEPS = 40


def _drag_flight(p, v, T, g: float, k: float):
    """Where a point mass launched from ``p`` [m] with ``v`` [m/s] is after ``T`` [s] under gravity ``g`` [m/s², −z]
    and quadratic drag ``k`` [1/m] (``a = g⃗ − k |v| v``): :data:`DRAG_STEPS` RK4 steps, as a CasADi expression."""
    gv = ca.DM([0.0, 0.0, -g])
    h = T / DRAG_STEPS

    def acc(u):
        return gv - k * ca.sqrt(ca.sumsqr(u)) * u

    for _ in range(DRAG_STEPS):  # the acceleration does not depend on the position: the stages need velocities only
        a1 = acc(v)
        v2 = v + h / 2 * a1
        a2 = acc(v2)
        v3 = v + h / 2 * a2
        a3 = acc(v3)
        v4 = v + h * a3
        a4 = acc(v4)
        p, v = p + h / 6 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return p


def _per_pick(moving: list[TimedPiece]) -> int:
    """Moving pieces per object after the first move: throw and brake (2), with a free-flight arc between (3)."""
    return 3 if len(moving) > 2 and moving[2].kind == "flight" else 2


def _solution(kinematics, phases, durations, states, jerks, flights, value, n, objects):
    """``(pieces, releases)`` of IPOPT's solution ``value``: one :class:`CubicTcpTrajectory` piece per phase."""
    pieces, releases = [], []
    for (kind, payload, *_), T, (P, V, A), Js in zip(phases, durations, states, jerks):
        Tv = float(value(T))
        traj = CubicTcpTrajectory(
            kinematics, Tv / n, np.array(value(P)).T, np.array(value(V)).T, _A_SCALE * np.array(value(A)).T,
            _J_SCALE * np.array(value(Js)).T.reshape(n, 3),
        )
        pieces.append(TimedPiece(kind, Tv, payload, traj, None, 0.0, release_at=Tv / 2 if kind == "flight" else None))
    stride = _per_pick(pieces)
    for k in range(objects):
        throw, brake = pieces[1 + stride * k], pieces[stride * (k + 1)]
        carrier = pieces[2 + stride * k] if stride == 3 else throw  # the piece whose release_at (or end) is the release
        X, Xd, _ = carrier.trajectory.tcp(carrier.release_at if carrier.release_at is not None else carrier.duration)
        releases.append(Release(X[0, :3], Xd[0, :3], float(value(flights[k])), throw.duration, brake.duration))
    return pieces, releases


def _result(items, plan, kinematics, time_step, held, torque_margin, releases, warm_duration,
            fell_back, solver) -> OptimalCyclePlan:
    """The moving pieces (``items`` of :func:`_items`) assembled into the plan, events on the ``time_step`` grid."""
    out = assemble(items, plan.duration, time_step, kinematics, held,
                   OptimalCyclePlan, lead=window_steps(plan.spec, time_step)[1], warm_start_duration=warm_duration, fell_back=fell_back, solver=solver)
    out.torque_margin, out.releases = torque_margin, releases
    return out


def _items(moving: list[TimedPiece], plan: PickAndThrowPlan, dynamics, check_step, kinematics):
    """``(items, peak, margin)`` for :func:`~.timed_cycle.assemble`: the moving pieces with the S-curve's
    dwell at each pick, and their events; ``peak`` the largest joint torque [N·m] on the check grid."""
    picks = [e for e in plan.events if e.kind == "pick"]
    rels = [e for e in plan.events if e.kind == "release"]
    holds = [p for p in plan.pieces if isinstance(p, Hold)]
    items, worst = [(moving[0], None, None)], 0.0
    stride = _per_pick(moving)
    for k in range(len(picks)):
        throw, brake = moving[1 + stride * k], moving[stride * (k + 1)]
        arc = moving[2 + stride * k] if stride == 3 else None
        throw_release = rels[k] if arc is None else None
        if holds:
            q_hold = kinematics.inverse_kinematics(np.append(holds[k].p, 0.0))
            items.append((TimedPiece("hold", holds[k].duration, picks[k].mass, None, q_hold, holds[k].duration), picks[k], None))
            items.append((throw, None, throw_release))
        else:
            items.append((throw, picks[k], throw_release))
        if arc is not None:
            items.append((arc, None, rels[k]))
        items.append((brake, None, None))
    for piece, *_ in items:
        worst = max(worst, peak_torque(piece, dynamics, check_step))
    return items, worst, 1.0
