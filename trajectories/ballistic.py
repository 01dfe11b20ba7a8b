"""Free flight of a released object (gravity only; optional quadratic drag)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from t3kr_pin.errors import TrajectoryError

__all__ = ["Flight", "fly", "release_velocity", "sampled_release_misses"]


def release_velocity(release_point, target, flight_time: float, gravity: float = 9.81) -> np.ndarray:
    """Velocity [m/s] that carries an object from ``release_point`` to ``target`` [m] in ``flight_time`` [s] (no drag, ``gravity`` [m/s²] along −z)."""
    if not flight_time > 0:
        raise TrajectoryError(f"flight_time = {flight_time!r} s; expected > 0")
    g = np.array([0.0, 0.0, -gravity])
    return (np.asarray(target, float) - np.asarray(release_point, float) - 0.5 * g * flight_time**2) / flight_time


@dataclass
class Flight:
    """A ballistic flight (base frame, SI).

    Attributes:
        release_point, release_velocity: The state at release [m, m/s].
        landing_point: Where it descends through the target's height [m].
        time_of_flight: [s]. miss: distance from the target [m].
        path: (n, 3) positions [m] along the flight, for display.
    """

    release_point: np.ndarray
    release_velocity: np.ndarray
    landing_point: np.ndarray
    time_of_flight: float
    miss: float
    path: np.ndarray  # (n, 3) positions for display


def fly(release_point, velocity, target, gravity: float = 9.81, drag: float = 0.0, n_path: int = 50) -> Flight:
    """Integrate the object's flight until it descends through the target's height.

    Args:
        release_point: Position at release [m]; velocity: at release [m/s].
        target: The target point [m]; the landing plane is ``z = target_z``.
        gravity: [m/s²]. drag: quadratic drag coefficient per unit mass [1/m] (0: none).
        n_path: Number of points of the returned path.

    The integration (adaptive RK45, 1e-12 tolerances) is independent of the closed form
    used by the planner.
    """
    p0, v0, pf = (np.asarray(x, dtype=float) for x in (release_point, velocity, target))

    def f(t, s):
        v = s[3:]
        a = np.array([0.0, 0.0, -gravity]) - drag * np.linalg.norm(v) * v
        return np.concatenate([v, a])

    def hit(t, s):
        return s[2] - pf[2]

    hit.terminal, hit.direction = True, -1
    sol = solve_ivp(f, (0.0, 10.0), np.concatenate([p0, v0]), events=hit, rtol=1e-12, atol=1e-12, dense_output=True)
    if not sol.t_events[0].size:
        raise TrajectoryError(f"the object released at {p0} with {v0} m/s never descends to z = {pf[2]} m within 10 s")
    T = float(sol.t_events[0][0])
    land = sol.y_events[0][0][:3]
    path = sol.sol(np.linspace(0, T, n_path))[:3].T
    return Flight(p0, v0, land, T, float(np.linalg.norm(land - pf)), path)


def sampled_release_misses(kinematics, reference, target, gravity: float = 9.81) -> list[float]:
    """Miss [m] of each release of a sampled ``reference``, thrown with its own state at the release sample.

    The sample is the first at or after the release instant (where the simulator drops the
    payload); the state is the forward kinematics and ``J q̇`` of the sampled ``q, q̇``. A plan
    whose releases fall on its samples misses by rounding only; one whose releases fall between
    them misses by what a sample's delay costs.

    Args:
        kinematics: The robot's :class:`~t3kr_pin.T3KRKinematics`.
        reference: A :class:`~t3kr_pin.trajectories.JointReference` with its events.
        target: The target point [m]; gravity: [m/s²].
    """
    dt = float(reference.t[1] - reference.t[0])
    out = []
    for e in (e for e in reference.events if e.kind == "release"):
        k = int(np.ceil((e.time - reference.t[0]) / dt - 1e-9))
        X = kinematics.forward_kinematics(reference.q[k])
        J = kinematics.jacobian(reference.q[k][None], X[None])[0]
        out.append(fly(X[:3], (J @ reference.qd[k])[:3], target, gravity=gravity).miss)
    return out
