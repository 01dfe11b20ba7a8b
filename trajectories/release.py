"""Release planning: where and how fast to let go so that the object lands on the target.

For a pick point ``P`` (at rest), the next point ``N`` (at rest) and a target ``F``, the
release is the point ``P_r`` and flight time ``T`` minimising the time of the two
jerk-limited segments ``P → P_r`` and ``P_r → N``, with the release velocity given by the
ballistic closed form ``v_r = (F − P_r − ½ g⃗ T²) / T`` (so every candidate hits ``F``).
A small tie-break on the release speed makes the optimum unique (the time is flat over a
plateau of releases). Constraints: ``P_r`` in the workspace box, ``|v_r|`` within the per-axis velocity limit,
``v_r`` pointing away from the pick (``v_r·(P_r − P) > 0``) and both segments' position
extrema inside the path box. This follows the minimum-time throw idea of Hassan et al.
(2022): a 4-variable problem solved by Nelder–Mead from several starts on an exact
objective with a penalty for the constraints.

The search runs compiled (:mod:`.release_search`), on segment durations and extrema computed
in closed form (:mod:`.segment_time`) that are ruckig's; the final segments are ruckig's. The
same search on ruckig itself (:func:`ruckig_search`: the compiled search's own source run in Python) is the reference and
the fallback for a segment the compiled oracle cannot certify. Position extrema are taken from
the trajectory's phases, not from ruckig's ``position_extrema`` (wrong on some brakes,
pantor/ruckig#215).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import Result, RuckigError

from t3kr_pin.errors import TrajectoryError
from t3kr_pin.trajectories.limits import Limits
from t3kr_pin.trajectories.release_search import mark_compiled, problem_vector, python_search, release_state, search
from t3kr_pin.trajectories.scurve import OTG, SegmentOracle, plan_segment
from t3kr_pin.trajectories.segment_time import OK

#: Tolerance [m] on the path box when the final ruckig segments are checked against the compiled search.
_BOX_TOL = 1e-9

__all__ = ["RESTART_EDGES", "Release", "SIMPLEX_EDGE", "plan_release", "start_points", "trajectory_extrema", "ruckig_search"]


@dataclass(frozen=True)
class Release:
    """A planned release (base frame): ``point`` [m], ``velocity`` [m/s], ``flight_time`` [s] to the target,
    and the durations [s] of the two segments around it, ``throw_duration`` (pick → release) and
    ``brake_duration`` (release → next point)."""

    point: np.ndarray
    velocity: np.ndarray
    flight_time: float
    throw_duration: float  # pick -> release [s]
    brake_duration: float  # release -> next point [s]


def trajectory_extrema(traj) -> list[tuple[float, float]]:
    """``(min, max)`` position [m] per axis of a ruckig trajectory, from its jerk phases (the velocity's
    zeros inside each). ruckig's own ``position_extrema`` misses some (pantor/ruckig#215)."""
    out = []
    for pr in traj.profiles[0]:
        t, j, a, v, p = pr.t, pr.j, pr.a, pr.v, pr.p
        lo, hi = min(p[0], p[7]), max(p[0], p[7])
        for k in range(7):
            tk = t[k]
            if not tk > 0.0:
                continue
            roots = ()
            if j[k] != 0.0:
                disc = a[k] * a[k] - 2.0 * j[k] * v[k]
                if disc >= 0.0:
                    r = math.sqrt(disc)
                    roots = ((-a[k] - r) / j[k], (-a[k] + r) / j[k])
            elif a[k] != 0.0:
                roots = (-v[k] / a[k],)
            for s in roots:
                if 0.0 < s < tk:
                    ps = p[k] + s * (v[k] + s * (a[k] / 2.0 + s * j[k] / 6.0))
                    lo, hi = min(lo, ps), max(hi, ps)
        out.append((lo, hi))
    return out


def _ruckig_objective(P, N, F, limits, plo, phi, speed_weight):
    """``evaluate(y, pr, point, velocity, c, d) -> (value, feasible, status)`` for ``y = (x, y, z, T)``, the
    objective of the compiled search (:func:`.release_search.search`) on ruckig's segments: the two
    segments' time [s] plus the tie-break, or a penalty (≥ 50) that grows with the violation of a constraint.

    The constraints are :func:`.release_search.release_state`'s, which writes the release point and
    velocity into ``point`` and ``velocity``; ``c``, ``d`` are unused scratch."""
    # two ruckig problems, one per segment: the throw starts at the pick at rest and the brake ends
    # at the next point at rest, so only the release state is set per evaluation
    throw, brake = SegmentOracle(limits), SegmentOracle(limits)
    zl = [0.0, 0.0, 0.0]
    throw.inp.current_position, throw.inp.current_velocity = P.tolist(), zl
    brake.inp.target_position, brake.inp.target_velocity = N.tolist(), zl
    plo_l, phi_l = plo.tolist(), phi.tolist()
    calculate, ok = OTG.calculate, (Result.Working, Result.Finished)

    def segment(oracle, ext):
        """``(duration or None, ext + this segment's excursion outside the path box)``."""
        try:
            if calculate(oracle.inp, oracle.traj) not in ok:
                return None, ext
        except (ValueError, RuntimeError, RuckigError):
            return None, ext
        for k, (emin, emax) in enumerate(trajectory_extrema(oracle.traj)):
            lo, hi = plo_l[k] - emin, emax - phi_l[k]
            ext += (lo if lo > 0.0 else 0.0) + (hi if hi > 0.0 else 0.0)
        return oracle.traj.duration, ext

    def evaluate(y, pr, point, velocity, c, d):
        pen = release_state(y, pr, point, velocity)
        if pen != 0.0:
            return pen, False, OK
        Prl, vl = point.tolist(), velocity.tolist()
        throw.inp.target_position, throw.inp.target_velocity = Prl, vl
        brake.inp.current_position, brake.inp.current_velocity = Prl, vl
        ta, ext = segment(throw, 0.0)
        tb, ext = (None, ext) if ta is None else segment(brake, ext)
        if ta is None or tb is None:
            return 100.0 + 1.0, False, OK
        if ext > 0:
            return 50.0 + 10.0 * ext, False, OK
        # tie-break: among (near-)equal cycle times, the slowest release (the optimum is a plateau)
        vx, vy, vz = vl
        return ta + tb + speed_weight * math.sqrt(vx * vx + vy * vy + vz * vz), True, OK

    return evaluate


def plan_release(
    pick,
    next_point,
    target,
    limits: Limits,
    release_box: tuple[np.ndarray, np.ndarray],
    path_box: tuple[np.ndarray, np.ndarray],
    gravity: float = 9.81,
    starts: int = 3,
    speed_weight: float = 1e-3,
) -> Release:
    """Minimum-time release for one object (see the module docstring).

    Args:
        pick, next_point, target: Positions (3,) [m] in the base frame.
        limits: TCP limits.
        release_box: ``(lower, upper)`` (3,) bounds [m] of admissible release points.
        path_box: ``(lower, upper)`` bounds [m] the segments must stay in.
        gravity: [m/s²]. starts: number of Nelder–Mead starts.
        speed_weight: Tie-break weight [s per m/s] on the release speed: the cycle time is
            flat over a plateau of releases, so the objective adds ``speed_weight·|v_r|`` to
            pick the gentlest one (1 ms per m/s changes the cycle time by < 3 ms).

    Raises:
        TrajectoryError: no admissible release (the message gives the farthest distance
            reachable from the release box at the velocity limit).
    """
    P, N, F = (np.asarray(x, dtype=float).reshape(3) for x in (pick, next_point, target))
    rlo, rhi = (np.asarray(b, dtype=float)[:3] for b in release_box)
    plo, phi = (np.asarray(b, dtype=float)[:3] for b in path_box)
    zero = np.zeros(3)

    x0s = start_points(P, N, F, limits, (rlo, rhi), starts)
    scales, restarts = SIMPLEX_EDGE, RESTART_EDGES

    pr = problem_vector(P, N, F, limits, rlo, rhi, plo, phi, gravity, speed_weight)
    status, found, _, y, v = search(pr, x0s, scales, restarts)
    mark_compiled()  # it ran, so it is in numba's cache now
    best = None
    if status == OK and found:
        Pr, T = np.array(y[:3]), float(y[3])
        s1, s2 = plan_segment(P, zero, Pr, v, limits), plan_segment(Pr, v, N, zero, limits)
        if _inside(s1, s2, plo, phi):
            best = (Pr, np.array(v), T, s1, s2)
    if best is None and (status != OK or found):  # not certified, or ruckig's segments leave the box
        best = ruckig_search(P, N, F, limits, rlo, rhi, plo, phi, gravity, speed_weight, x0s, scales, restarts)
    if best is None:
        reach = _farthest_reach(rlo, rhi, F, limits.velocity, gravity)
        raise TrajectoryError(
            f"no admissible release for target {np.array2string(F, precision=3)} m from pick "
            f"{np.array2string(P, precision=3)} m: it is {np.linalg.norm((F - (rlo + rhi) / 2)[:2]):.3f} m "
            f"(horizontally) from the workspace centre, and the farthest reachable at {limits.velocity} m/s per axis "
            f"is at most about {reach:.3f} m"
        )
    Pr, v, T, s1, s2 = best
    return Release(Pr, v, float(T), s1.duration, s2.duration)


#: Edge [m, s] of the first simplex from each start, and of the restarts from the best point
#: (Nelder-Mead stalls on the objective's kinks).
SIMPLEX_EDGE, RESTART_EDGES = np.array([0.05]), np.array([0.02, 0.005])


def start_points(P, N, F, limits: Limits, release_box, starts: int = 3) -> np.ndarray:
    """The search's ``starts`` × ``(x, y, z, T)`` starts [m, s]: points from the pick ``P`` towards the target
    ``F`` (0.4 to 1.0 of the way to a point of the release box), 5 cm above the higher of ``P`` and the
    next point ``N``, with a flight time for 80 % of the velocity limit over the horizontal distance."""
    P, N, F = (np.asarray(x, dtype=float).reshape(3) for x in (P, N, F))
    rlo, rhi = (np.asarray(b, dtype=float)[:3] for b in release_box)
    towards = np.clip(P + 0.8 * (F - P), rlo, rhi)
    towards[2] = np.clip(max(P[2], N[2]) + 0.05, rlo[2], rhi[2])
    x0s = []
    for k in range(starts):
        frac = 0.4 + 0.6 * k / max(1, starts - 1)
        p0 = P + frac * (towards - P)
        d = np.linalg.norm((F - p0)[:2])
        x0s.append(np.concatenate([p0, [max(0.1, d / (0.8 * limits.velocity))]]))
    return np.array(x0s)


def _inside(s1, s2, plo, phi) -> bool:
    """Whether both ruckig segments stay in the path box (to :data:`_BOX_TOL`)."""
    for seg in (s1, s2):
        for k, (lo, hi) in enumerate(trajectory_extrema(seg._traj)):
            if lo < plo[k] - _BOX_TOL or hi > phi[k] + _BOX_TOL:
                return False
    return True


def ruckig_search(P, N, F, limits, rlo, rhi, plo, phi, gravity, speed_weight, x0s, scales, restarts):
    """The compiled search's source run on ruckig's segments (the reference and the fallback of
    :func:`plan_release`): ``(P_r [m], v_r [m/s], T [s], throw segment, brake segment)`` or None.

    Pick ``P``, next point ``N`` and target ``F`` [m], the release box ``rlo``..``rhi`` and path box
    ``plo``..``phi`` [m], ``gravity`` [m/s²], ``speed_weight`` [s per m/s], the starts ``x0s`` (k, 4) and
    the simplex edges ``scales``, ``restarts`` [m, s], as :func:`plan_release` passes them.
    """
    pr = problem_vector(P, N, F, limits, rlo, rhi, plo, phi, gravity, speed_weight)
    evaluate = _ruckig_objective(P, N, F, limits, plo, phi, speed_weight)
    _, found, _, y, v = python_search(evaluate)(pr, x0s, scales, restarts)
    if not found:
        return None
    Pr, T = np.array(y[:3]), float(y[3])
    zero = np.zeros(3)
    return Pr, np.array(v), T, plan_segment(P, zero, Pr, v, limits), plan_segment(Pr, v, N, zero, limits)


def _farthest_reach(rlo, rhi, F, vmax, g):
    """Horizontal distance from the box centre to the farthest landing at the target's height."""
    centre = (rlo + rhi) / 2
    u = (F - centre)[:2]
    u = u / max(np.linalg.norm(u), 1e-12)
    # release on the box edge towards the target, at the top of the box, at full speed
    scale = min(1.0 / max(abs(u[0]), 1e-12), 1.0 / max(abs(u[1]), 1e-12))
    edge = min((rhi[0] - centre[0]) * scale, (rhi[1] - centre[1]) * scale)
    vh, vz = vmax * scale, vmax
    h = rhi[2] - F[2]
    T = (vz + np.sqrt(max(vz * vz + 2 * g * h, 0.0))) / g
    return float(edge + vh * T)
