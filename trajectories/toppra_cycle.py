"""Time-optimal re-timing of the pick-and-throw cycle under torque limits (toppra).

The geometric path is the S-curve plan's: each segment's joint path ``q(s)`` is a cubic
spline through the inverse kinematics of its Cartesian samples, parameterised by the
TCP's arc length ``s`` [m] and clamped to the exact end derivatives ``dq/ds = J⁻¹ u``
(``u`` the unit tangent). The release velocity is tangent to the path, so the throw's
boundary condition is the path speed ``ṡ_end = |v_r|`` and the brake segment starts at
``ṡ = |v_r|`` — the non-zero boundary velocity that toppra users usually miss. toppra (TOPP-RA)
then finds the fastest ``s(t)`` under joint velocity, joint acceleration and joint torque
limits, the torque coming from an ``inv_dyn(q, q̇, q̈)`` of the model carrying the
segment's payload; the joint-side torque limit is ``N × τ_max,motor``.

**Events on the control grid.** The simulator drops the payload at a sample, so a release
between two samples throws the object with the state of the next sample: at 4.2 G that
missed the target by up to 12 mm under perfect tracking. With ``time_step`` (the control
period), each pick is moved to the first sample at or after the robot's arrival, and the
dwell at the pick — the robot at rest, where waiting is always feasible — is lengthened
until the throw that follows ends on a sample. toppra's timings of the moving pieces are
kept as they are (no re-check of the torque is needed), and the release state at that
sample is the throw's exact end state. Each throw costs less than two control periods of
extra dwell (pick rounding + release rounding).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint

from t3kr_pin.errors import PlanningError, TrajectoryError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.trajectories.cycle import FreeFlight, Hold, PickAndThrowPlan, window_steps
from t3kr_pin.trajectories.limits import Limits
from t3kr_pin.trajectories.plan import CONTROL_PERIOD
from t3kr_pin.trajectories.timed_cycle import SegmentTrajectory, TimedCyclePlan, TimedPiece, assemble, peak_torque

__all__ = ["TimedPiece", "TimeOptimalPlan", "time_optimal_cycle", "check_reserve", "check_release_bound"]

ta.setup_logging("ERROR")  # an uncontrollable instance is reported by PlanningError, with its segment


@dataclass
class TimeOptimalPlan(TimedCyclePlan):
    """toppra's torque-limited re-timing of the S-curve's path (a :class:`~.timed_cycle.TimedCyclePlan`).

    Its attributes are those of :class:`~.timed_cycle.TimedCyclePlan`: the timed ``pieces``, the pick and
    release ``events``, ``scurve_duration`` (the S-curve's cycle time [s]), ``peak_torque`` (the largest
    joint torque [N·m]), ``torque_margin`` (the fraction of the limit given to toppra), ``time_step`` (the
    grid [s] the events lie on), ``alignment_padding`` (the dwell [s] the alignment added), ``releases``,
    ``kinematics`` (what samples it) and ``held`` (the limits it held).
    """


def _joint_path(kinematics: T3KRKinematics, seg, n: int):
    """``(path, length)``: the joint spline over the segment's arc length [m]."""
    t = np.linspace(0.0, seg.duration, 4 * n)
    p, v, _ = seg.sample(t)
    ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    keep = np.concatenate([[True], ds > 1e-9 * max(s[-1], 1e-12)])
    s, p, v = s[keep], p[keep], v[keep]
    # knots uniform in arc length (uniform in time they bunch at rest ends, s ~ t³, and the
    # spline rings there)
    s_knots = np.linspace(0.0, s[-1], n)
    p_knots = np.column_stack([np.interp(s_knots, s, p[:, a]) for a in range(3)])
    X = np.zeros((n, 4))
    X[:, :3] = p_knots
    p, s = p_knots, s_knots
    q = kinematics.inverse_kinematics(X)
    tangents = []
    t_fine = np.linspace(0.0, seg.duration, 4 * n)
    p_fine = seg.sample(t_fine)[0]
    for end, (a, b) in ((0, (0, 1)), (-1, (-2, -1))):
        vel = v[end]
        u = vel if np.linalg.norm(vel) > 1e-9 else p_fine[b] - p_fine[a]
        tangents.append(np.append(u / np.linalg.norm(u), 0.0))
    J = kinematics.jacobian(q[[0, -1]], X[[0, -1]])
    dq = np.linalg.solve(J, np.array(tangents)[..., None])[..., 0]
    return ta.SplineInterpolator(s, q, bc_type=((1, dq[0]), (1, dq[1]))), float(s[-1])


def time_optimal_cycle(
    kinematics: T3KRKinematics,
    plan: PickAndThrowPlan,
    dynamics: Dynamics,
    params: T3KRParams | None = None,
    gridpoints_per_second: float = 2000.0,
    torque_margin: float = 0.99,
    path_points: int = 200,
    check_step: float = 2e-5,
    max_rounds: int = 5,
    time_step: float | None = CONTROL_PERIOD,
    tcp_limits: Limits | None = None,
    torque_reserve: float = 0.0,
    release_acceleration: float | None = None,
    release_window: float = 0.01,
) -> TimeOptimalPlan:
    """Re-time ``plan`` along its own geometric path as fast as the limits allow.

    toppra enforces the limits at its gridpoints; between them its constant-acceleration
    interpolation can exceed the torque limit, most where the path leaves a rest point
    curving. So each piece is checked on a ``check_step`` time grid and, while its torque
    exceeds ``(1 − torque_reserve)`` times the limit, re-solved with the limit given to toppra
    lowered by the overshoot (at most ``max_rounds`` times per piece): only the pieces that need
    it are slowed.

    Args:
        kinematics: The robot's closed-form kinematics.
        plan: The S-curve plan (its paths, holds and payload events).
        dynamics: The model whose ``inverse_dynamics`` gives the torque (with payload 0;
            each throw uses ``dynamics.with_payload(mass)``).
        params: Limits (motor torque and speed through the gear ratio, joint acceleration);
            default :class:`T3KRParams`.
        gridpoints_per_second: TOPP-RA grid points per second of the segment's S-curve duration.
        torque_margin: Initial fraction of the reserved torque limit ``(1 − torque_reserve) N τ_max``
            given to toppra (per piece; lowered by the check).
        path_points: Spline knots per segment.
        check_step: Time step [s] of the torque check (within each piece, ends included).
        max_rounds: Re-solves allowed before giving up.
        time_step: The control period [s] of the run the plan feeds (default: the 0.4 ms of
            :data:`~.plan.CONTROL_PERIOD`): every pick and release then falls on a sample of that
            grid (see the module docstring). ``None`` keeps toppra's timings end to end, with
            events between samples, which the simulator refuses.
        tcp_limits: Also hold the S-curve's per-axis TCP caps (base frame): ``|ẋ|, |ẏ|, |ż| ≤
            velocity`` [m/s] and ``|ẍ|, |ÿ|, |z̈| ≤ acceleration`` [m/s²]. Along the path
            ``Ẋ = J q′ ṡ`` and ``Ẍ = J q′ s̈ + (J q″ + J̇(q′) q′) ṡ²``, so both are linear in
            ``(s̈, ṡ²)`` and join the torque rows of toppra's second-order constraint. The jerk
            cap cannot be expressed in TOPP-RA's ``(s̈, ṡ²)`` and is not held. The caps hold
            at toppra's gridpoints; between them the constant-``s̈`` interpolation overshoots the
            acceleration cap where it binds up to a release, by an amount that shrinks with
            ``gridpoints_per_second`` (``benchmarks/planning.py`` prints it). Lowering the cap
            there, as is done for the torque, leaves the release speed unreachable: the S-curve
            reaches it on this path at the cap. ``None``: torque and joint limits only.
        torque_reserve: Fraction of the motor torque kept for feedback, in [0, 0.5): the
            torque checked on ``check_step`` stays within ``(1 − torque_reserve) N τ_max``.
        release_acceleration: Release smoothness: ``|ẍ|, |ÿ|, |z̈| ≤`` this [m/s²] (per axis, base
            frame) at toppra's gridpoints within ``release_window`` of each release, on both
            sides (the throw's end, the brake's start), so the acceleration the controllers
            track changes by at most twice it across the release. ``None``: no such bound.
        release_window: Half-width [s] of that window, measured at the release speed (the path
            length ``|v_r| × release_window`` either side of the release point).

    A plan with a free-flight arc at each release (``CycleSpec.ballistic_window``) keeps each arc as it is (the
    object's own flight cannot be re-timed); toppra re-times the segments before and after it, joining the arc
    with its velocity (the acceleration jumps to gravity there, as it jumps at any toppra boundary), and the
    commanded release keeps the S-curve's lead.

    Raises:
        PlanningError: a segment cannot be re-timed (e.g. the release velocity itself
            is not reachable under the torque limit), or the torque check still fails
            after ``max_rounds`` (both name the segment and the limit).
        TrajectoryError: a bad ``time_step``.
    """
    params = params or T3KRParams()
    if time_step is not None and not (isinstance(time_step, (int, float)) and np.isfinite(time_step) and time_step > 0):
        raise TrajectoryError(f"time_step = {time_step!r} s; expected a control period > 0 (or None)")
    check_reserve(torque_reserve)
    check_release_bound(release_acceleration, release_window)
    if release_acceleration is not None and any(isinstance(p, FreeFlight) for p in plan.pieces):
        raise TrajectoryError("release_acceleration: this plan's TCP follows a free-flight arc at each release "
                              "(CycleSpec.ballistic_window), whose acceleration is gravity; bound one or the other, not both")
    timed = _retime(
        kinematics, plan, dynamics, params, gridpoints_per_second, torque_margin, path_points, check_step, max_rounds, tcp_limits,
        torque_reserve, release_acceleration, release_window,
    )
    held = {
        "motor_torque_nm": params.motor_torque_limit, "gear_ratio": params.gear_ratio, "torque_reserve": float(torque_reserve),
        "torque_margin": float(torque_margin),
        "motor_speed_rad_s": params.motor_speed_limit, "joint_acceleration_rad_s2": params.joint_acceleration_limit,
    }
    if tcp_limits is not None:
        held.update(tcp_velocity_per_axis_m_s=tcp_limits.velocity, tcp_acceleration_per_axis_m_s2=tcp_limits.acceleration)
    if release_acceleration is not None:
        held.update(release_acceleration_per_axis_m_s2=float(release_acceleration), release_window_s=float(release_window))
    out = assemble(timed, plan.duration, time_step, kinematics, held, TimeOptimalPlan, lead=window_steps(plan.spec, time_step)[1])
    # same release states as the S-curve's (same path, same end speed), toppra's durations
    moving = [p for p in out.pieces if p.kind in ("throw", "brake")]
    out.releases = [
        replace(r, throw_duration=moving[2 * k].duration, brake_duration=moving[2 * k + 1].duration)
        for k, r in enumerate(plan.releases)
    ]
    return out


class _WindowedSecondOrder(constraint.SecondOrderConstraint):
    """toppra's second-order constraint with ``g`` a function of the path position ``s`` [m] (toppra's own takes ``g(q)``)."""

    def __init__(self, inv_dyn, F, g_at, dof):
        super().__init__(inv_dyn, lambda _q: F, lambda _q: g_at(0.0), dof)
        self._g_at = g_at

    def compute_constraint_params(self, path, gridpoints):
        values = iter([self._g_at(float(s)) for s in gridpoints])  # toppra maps constraint_g over the gridpoints in order
        default, self.constraint_g = self.constraint_g, lambda _q: next(values)
        try:
            return super().compute_constraint_params(path, gridpoints)
        finally:
            self.constraint_g = default


#: A per-axis TCP bound that does not bind [m/s², (m/s)²], where only the release window has one.
_UNBOUNDED = 1e6


def check_reserve(torque_reserve) -> float:
    """``torque_reserve`` as a float in [0, 0.5), else :class:`TrajectoryError` (what every planner takes)."""
    if not (isinstance(torque_reserve, (int, float)) and not isinstance(torque_reserve, bool) and 0.0 <= torque_reserve < 0.5):
        raise TrajectoryError(
            f"torque_reserve = {torque_reserve!r}; expected the fraction of the motor torque kept for feedback, in [0, 0.5)"
        )
    return float(torque_reserve)


def check_release_bound(release_acceleration, release_window) -> None:
    """Refuse a release-smoothness bound that is not a positive acceleration [m/s²] over a positive window [s]."""
    if release_acceleration is not None and not (
        isinstance(release_acceleration, (int, float)) and np.isfinite(release_acceleration) and release_acceleration > 0
    ):
        raise TrajectoryError(f"release_acceleration = {release_acceleration!r} m/s^2; expected a bound > 0 (or None)")
    if not (isinstance(release_window, (int, float)) and np.isfinite(release_window) and release_window > 0):
        raise TrajectoryError(f"release_window = {release_window!r} s; expected a half-width > 0")


def _retime(kinematics, plan, dynamics, params, gridpoints_per_second, torque_margin, path_points, check_step, max_rounds,
            tcp_limits=None, torque_reserve=0.0, release_acceleration=None, release_window=0.01):
    """``(items, peak, margin)``: each S-curve piece re-timed, as ``(piece, pick, release)`` with the
    pick event at its start and the release event at its end (or None)."""
    N = params.gear_ratio
    vlim = np.tile([-1.0, 1.0], (4, 1)) * params.motor_speed_limit / N
    alim = np.tile([-1.0, 1.0], (4, 1)) * params.joint_acceleration_limit
    F_w = np.vstack([np.eye(8), -np.eye(8)])
    tcp_rows = tcp_limits is not None or release_acceleration is not None
    if tcp_rows:
        # w = [τ; q̈; Ẍ_xyz; Ẋ_xyz²]: ±Ẍ_k ≤ a_max and Ẋ_k² ≤ v_max² (Ẋ² has no q̈ part and a zero
        # c term, so toppra's a = 0, b = (J q′)²: exactly (J q′)_k² ṡ² ≤ v_max²)
        F_w = np.block([
            [F_w, np.zeros((16, 6))],
            [np.zeros((3, 8)), np.eye(3), np.zeros((3, 3))],
            [np.zeros((3, 8)), -np.eye(3), np.zeros((3, 3))],
            [np.zeros((3, 11)), np.eye(3)],
        ])
        a_cap = tcp_limits.acceleration if tcp_limits is not None else _UNBOUNDED
        v2_cap = tcp_limits.velocity**2 if tcp_limits is not None else _UNBOUNDED
    limit = params.joint_torque_limit * (1.0 - torque_reserve)
    worst, margins = 0.0, []
    releases = iter(sorted((e for e in plan.events if e.kind == "release"), key=lambda e: e.time))
    picks = {round(e.time, 9): e for e in plan.events if e.kind == "pick"}
    items, carried = [], 0.0
    for k, piece in enumerate(plan.pieces):
        t_old = float(plan.start_times[k])
        pick = picks.get(round(t_old, 9))
        if pick is not None:
            carried = pick.mass
        if isinstance(piece, Hold):
            q_hold = kinematics.inverse_kinematics(np.append(piece.p, 0.0))
            items.append((TimedPiece("hold", piece.duration, carried, None, q_hold, piece.duration), pick, None))
            continue
        if isinstance(piece, FreeFlight):  # the arc around a release keeps its timing: it is the object's own flight
            timed = TimedPiece("flight", piece.duration, carried, SegmentTrajectory(kinematics, piece), None, piece.duration,
                               release_at=piece.release_time)
            worst = max(worst, peak_torque(timed, dynamics, check_step))
            items.append((timed, None, next(releases)))
            carried = 0.0
            continue
        # a segment that ends moving ends at its release, or on the free-flight arc that carries it
        end_is_release = bool(np.linalg.norm(piece.end_velocity) > 0)
        onto_arc = k + 1 < len(plan.pieces) and isinstance(plan.pieces[k + 1], FreeFlight)
        start_moving = np.linalg.norm(piece.start_velocity) > 0
        kind = "throw" if end_is_release else ("brake" if start_moving else "move")
        path, length = _joint_path(kinematics, piece, path_points)
        dyn = dynamics.with_payload(carried) if carried else dynamics.with_payload(0.0)

        def torque_and_acceleration(q, v, a, dyn=dyn):
            return np.concatenate([dyn.inverse_dynamics(q, v, a), a])

        def with_tcp(q, v, a, dyn=dyn):
            X = kinematics.forward_kinematics(q)
            J, Jdqd = kinematics.velocity_terms(q, v, X)
            Xd = J @ v
            return np.concatenate([dyn.inverse_dynamics(q, v, a), a, (J @ a + Jdqd)[:3], Xd[:3] ** 2])

        inv_dyn = with_tcp if tcp_rows else torque_and_acceleration

        # cosine spacing: dense where the path starts or stops (where the constant-acceleration
        # interpolation between gridpoints deviates most), coarse in between
        n_grid = max(50, int(gridpoints_per_second * piece.duration))
        grid = 0.5 * length * (1.0 - np.cos(np.pi * np.arange(n_grid + 1) / n_grid))
        sd_start = float(np.linalg.norm(piece.start_velocity))
        sd_end = float(np.linalg.norm(piece.end_velocity)) if end_is_release else 0.0
        # the release window, in path length either side of the release (at the release speed)
        lo_s, hi_s = -1.0, -1.0
        if release_acceleration is not None and end_is_release:
            lo_s, hi_s = length - sd_end * release_window, length
        elif release_acceleration is not None and start_moving:
            lo_s, hi_s = 0.0, sd_start * release_window
        margin = torque_margin
        for _ in range(max_rounds):
            w_max = np.concatenate([np.full(4, limit * margin), alim[:, 1]])

            def g_at(s, w_max=w_max, lo_s=lo_s, hi_s=hi_s):
                if not tcp_rows:
                    return np.concatenate([w_max, w_max])
                a = min(a_cap, release_acceleration) if lo_s <= s <= hi_s else a_cap
                return np.concatenate([w_max, w_max, np.full(6, a), np.full(3, v2_cap)])

            # Torque and acceleration limits share one second-order constraint w = [τ; q̈],
            # |w| <= [τ_max; q̈_max]: toppra's seidel solver fails on this problem when the
            # acceleration limit is a separate JointAccelerationConstraint next to the velocity one.
            cons = [constraint.JointVelocityConstraint(vlim), _WindowedSecondOrder(inv_dyn, F_w, g_at, 4)]
            inst = algo.TOPPRA(cons, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
            traj = inst.compute_trajectory(sd_start, sd_end)
            if traj is None:
                raise PlanningError(
                    f"toppra found no torque-feasible timing for the {kind} segment starting at t = {t_old:.4f} s "
                    f"of the S-curve plan (boundary path speeds {sd_start:.3f} -> {sd_end:.3f} m/s: the release "
                    "velocity may exceed what the torque limit allows"
                    + (f", or the path's curvature at the release speed the release_acceleration bound of "
                       f"{release_acceleration:g} m/s^2)" if lo_s >= 0 else ")")
                )
            timed = TimedPiece(kind, float(traj.duration), carried, traj, None, piece.duration)
            peak = peak_torque(timed, dynamics, check_step)
            if peak <= limit:  # on this grid; another grid's instants find up to 0.03 % more (plan_with allows 0.1 %)
                break
            margin *= 0.999 * limit / peak
        else:
            raise PlanningError(
                f"the {kind} segment at t = {t_old:.4f} s still needs {peak / N:.2f} N m at the motor after "
                f"{max_rounds} re-solves (limit {(1.0 - torque_reserve) * params.motor_torque_limit:.3g} N m: "
                f"{params.motor_torque_limit} N m less the reserve {torque_reserve:g}); raise gridpoints_per_second"
            )
        worst = max(worst, peak)
        margins.append(margin)
        release = None
        if end_is_release and not onto_arc:
            release = next(releases)
            carried = 0.0
        items.append((timed, pick, release))
    return items, worst, min(margins)


