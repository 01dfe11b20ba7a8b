"""A joint-space reference through configurations: jerk-limited, time-synchronised, rest to rest (ruckig).

For any loaded chain (or the T3KR without a Cartesian plan): each segment between two
configurations is ruckig's time-optimal profile under per-joint velocity, acceleration and
jerk limits, the joints synchronised to finish together, sampled on the control grid; the
robot rests ``dwell`` seconds at each configuration.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from t3kr_pin.errors import PlanningError
from t3kr_pin.trajectories.reference import JointReference

__all__ = ["joint_motion"]


def joint_motion(
    waypoints,
    max_velocity,
    max_acceleration,
    max_jerk,
    dt: float,
    dwell: float = 0.0,
    points: Callable | None = None,
) -> JointReference:
    """Rest-to-rest jerk-limited motion through ``waypoints`` (k, n) [rad or m], sampled every ``dt`` [s].

    Args:
        waypoints: Configurations of the actuated joints, first the start (k ≥ 2 rows of n values).
        max_velocity, max_acceleration, max_jerk: Per-joint limits [rad/s, rad/s², rad/s³] (scalars or n values, > 0).
        dt: Sampling period [s], the control period of the simulation it feeds.
        dwell: Rest at each waypoint after arriving [s] (rounded to whole samples).
        points: Optional ``points(q, qd) -> (X, Xd)`` giving the tracked point's position [m] and velocity [m/s]
            for rows of joint values (e.g. :meth:`t3kr_pin.chain.compiled.ChainDynamics.points`); ``X``, ``Xd`` of the
            reference are zeros (n, 3) without it, and ``Xdd`` is the central difference of ``Xd``.

    Returns:
        A :class:`~t3kr_pin.trajectories.JointReference` without payload and events.

    Raises:
        PlanningError: waypoints of the wrong shape or not finite, a limit not positive, or ruckig failing.
    """
    W = np.asarray(waypoints, dtype=float)
    if W.ndim != 2 or W.shape[0] < 2 or not np.all(np.isfinite(W)):
        raise PlanningError(f"joint_motion: waypoints have shape {W.shape}; expected k >= 2 finite rows of n joint values")
    n = W.shape[1]
    if not (dt > 0 and np.isfinite(dt)):
        raise PlanningError(f"joint_motion: dt = {dt!r} s; expected a finite period > 0")
    if not (dwell >= 0 and np.isfinite(dwell)):
        raise PlanningError(f"joint_motion: dwell = {dwell!r} s; expected a finite time >= 0")
    limits = []
    for name, value in (("max_velocity", max_velocity), ("max_acceleration", max_acceleration), ("max_jerk", max_jerk)):
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) in (0, 1) and np.size(value) in (1, n) else None
        if arr is None or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise PlanningError(f"joint_motion: {name} = {value!r}; expected a positive scalar or {n} positive values")
        limits.append([float(x) for x in arr])
    otg, traj = Ruckig(n), Trajectory(n)
    hold = int(round(dwell / dt))
    q, qd, qdd = [W[0]], [np.zeros(n)], [np.zeros(n)]
    for i in range(1, W.shape[0]):
        inp = InputParameter(n)
        inp.current_position, inp.target_position = list(W[i - 1]), list(W[i])
        inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0] * n
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = limits
        result = otg.calculate(inp, traj)
        if result != Result.Working:
            raise PlanningError(f"joint_motion: ruckig could not plan segment {i} ({W[i - 1]} -> {W[i]}): {result}")
        steps = int(np.ceil(traj.duration / dt - 1e-9))
        for k in range(1, steps + 1):
            p, v, a = traj.at_time(min(k * dt, traj.duration))
            q.append(np.array(p))
            qd.append(np.array(v))
            qdd.append(np.array(a))
        for _ in range(hold):
            q.append(W[i].copy())
            qd.append(np.zeros(n))
            qdd.append(np.zeros(n))
    Q, Qd, Qdd = np.array(q), np.array(qd), np.array(qdd)
    # the last sample of a segment is the target at rest (ruckig's profile ends there within its duration)
    t = dt * np.arange(len(Q))
    if points is not None:
        X, Xd = points(Q, Qd)
    else:
        X, Xd = np.zeros((len(Q), 3)), np.zeros((len(Q), 3))
    Xdd = np.gradient(Xd, dt, axis=0)
    return JointReference(t, Q, Qd, Qdd, np.asarray(X), np.asarray(Xd), Xdd, np.zeros(len(Q)), [])
