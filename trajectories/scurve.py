"""Jerk-limited (third-order, "S-curve") Cartesian segments between states, with ruckig.

A segment goes from a position/velocity (acceleration zero unless given) to another
position/velocity in minimum time under per-axis velocity, acceleration and jerk limits; the
three axes are time-synchronised by ruckig. Non-zero boundary velocities are what a throw needs;
a boundary acceleration of gravity joins a segment to a free-flight arc (:class:`~.cycle.FreeFlight`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from t3kr_pin.errors import PlanningError, TrajectoryError
from t3kr_pin.trajectories.limits import Limits

__all__ = ["Segment", "plan_segment", "OTG", "SegmentOracle"]


@dataclass
class Segment:
    """One jerk-limited segment of the TCP (positions [m] in the base frame).

    Attributes:
        start, end: Positions (3,) [m]; start_velocity, end_velocity: (3,) [m/s].
        duration: [s]. limits: the limits it was planned with.
        time_step: The period [s] the duration was rounded up to, or ``None``.
        start_acceleration, end_acceleration: (3,) [m/s²] (zero but where a segment joins a free-flight arc).
        _traj: The underlying ruckig trajectory (rebuilt when unpickled).
    """

    start: np.ndarray
    start_velocity: np.ndarray
    end: np.ndarray
    end_velocity: np.ndarray
    limits: Limits
    duration: float
    _traj: Trajectory = field(repr=False, default=None)
    time_step: float | None = None
    start_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s], acceleration [m/s²] at times ``t`` [s] (from the segment's start), each ``(n, 3)``.

        Evaluated on the trajectory's jerk phases at once, with ruckig's own integration formula
        (equal to ``Trajectory.at_time`` sample by sample to rounding; tested).
        """
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        out = np.empty((3, t.size, 3))
        for k, prof in enumerate(self._traj.profiles[0]):
            if prof.brake.duration > 0.0 or prof.accel.duration > 0.0:  # a pre-trajectory brake: ruckig's at_time
                for i, tk in enumerate(t):
                    p, v, a = self._traj.at_time(float(tk))
                    out[0, i, k], out[1, i, k], out[2, i, k] = p[k], v[k], a[k]
                continue
            starts = np.concatenate([[0.0], np.cumsum(prof.t)])
            i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, 6)
            s = t - starts[i]
            j, a0, v0, p0 = np.asarray(prof.j)[i], np.asarray(prof.a)[i], np.asarray(prof.v)[i], np.asarray(prof.p)[i]
            out[0, :, k] = p0 + s * (v0 + s * (a0 / 2 + s * j / 6))
            out[1, :, k] = v0 + s * (a0 + s * j / 2)
            out[2, :, k] = a0 + s * j
        return out[0], out[1], out[2]

    def __getstate__(self):
        s = dict(self.__dict__)
        s["_traj"] = None
        return s

    def __setstate__(self, s):
        s.setdefault("start_acceleration", np.zeros(3))
        s.setdefault("end_acceleration", np.zeros(3))
        self.__dict__.update(s)
        self._traj = plan_segment(
            self.start, self.start_velocity, self.end, self.end_velocity, self.limits, self.time_step,
            self.start_acceleration, self.end_acceleration,
        )._traj


#: The one 3-axis ruckig instance of the planners (segments and the release search's exact end segments).
OTG = Ruckig(3)


def _calculate(inp: InputParameter, traj: Trajectory):
    """ruckig's result, or a description of the exception it raised (an error code its binding has no
    name for, e.g. -101, or a RuckigError on limits it cannot handle)."""
    try:
        return OTG.calculate(inp, traj)
    except (ValueError, RuntimeError, RuckigError) as err:
        return f"{type(err).__name__}: {str(err).splitlines()[0] if str(err).strip() else 'no message'}"


def _ok(result) -> bool:
    return result in (Result.Working, Result.Finished)


class SegmentOracle:
    """A reusable ruckig input (zero boundary accelerations, the per-axis limits) and trajectory
    for the release search, which sets the boundary states it varies and reads the duration."""

    def __init__(self, limits: Limits):
        self.inp = InputParameter(3)
        self.inp.current_acceleration = [0.0] * 3
        self.inp.target_acceleration = [0.0] * 3
        self.inp.max_velocity = [limits.velocity] * 3
        self.inp.max_acceleration = [limits.acceleration] * 3
        self.inp.max_jerk = [limits.jerk] * 3
        self.traj = Trajectory(3)


def plan_segment(start, start_velocity, end, end_velocity, limits: Limits, time_step: float | None = None,
                 start_acceleration=None, end_acceleration=None) -> Segment:
    """Minimum-time jerk-limited segment between two states (zero boundary accelerations unless given).

    Args:
        start, end: Positions (3,) [m] in the base frame.
        start_velocity, end_velocity: Velocities (3,) [m/s].
        limits: Per-axis limits.
        time_step: If given [s], the duration is rounded up to a multiple of it (ruckig's
            minimum duration), so that the segment ends on a sampling instant.
        start_acceleration, end_acceleration: (3,) [m/s²] in the base frame; ``None``: zero.

    Raises:
        TrajectoryError: a boundary velocity or acceleration exceeds its limit.
        PlanningError: ruckig finds no profile (the message gives the states and limits).
    """
    arrays = [np.asarray(x, dtype=float).reshape(3) for x in (start, start_velocity, end, end_velocity)]
    a0, a1 = (np.zeros(3) if a is None else np.asarray(a, dtype=float).reshape(3) for a in (start_acceleration, end_acceleration))
    for name, v in (("start_velocity", arrays[1]), ("end_velocity", arrays[3])):
        if np.abs(v).max() > limits.velocity * (1 + 1e-12):
            raise TrajectoryError(
                f"{name} {np.array2string(v, precision=3)} m/s exceeds the velocity limit {limits.velocity} m/s per axis"
            )
    for name, a in (("start_acceleration", a0), ("end_acceleration", a1)):
        if np.abs(a).max() > limits.acceleration * (1 + 1e-12):
            raise TrajectoryError(f"{name} {np.array2string(a, precision=3)} m/s^2 exceeds the acceleration limit "
                                  f"{limits.acceleration:g} m/s^2 per axis (a free-flight arc needs gravity within it)")
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = arrays[0], arrays[1], a0
    inp.target_position, inp.target_velocity, inp.target_acceleration = arrays[2], arrays[3], a1
    inp.max_velocity = [limits.velocity] * 3
    inp.max_acceleration = [limits.acceleration] * 3
    inp.max_jerk = [limits.jerk] * 3
    traj = Trajectory(3)
    result = _calculate(inp, traj)
    if _ok(result) and time_step:
        steps = np.ceil(traj.duration / time_step - 1e-9)
        inp.minimum_duration = float(steps * time_step)
        result = _calculate(inp, traj)
    if not _ok(result):
        raise PlanningError(
            f"ruckig found no jerk-limited profile from {arrays[0]} m ({arrays[1]} m/s) to {arrays[2]} m "
            f"({arrays[3]} m/s) under {limits.velocity:g} m/s, {limits.acceleration:g} m/s^2, {limits.jerk:g} m/s^3 "
            f"per axis: {result}"
        )
    seg = Segment(arrays[0], arrays[1], arrays[2], arrays[3], limits, float(traj.duration), traj, time_step, a0, a1)
    return seg
