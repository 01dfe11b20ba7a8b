"""A cycle of timed pieces, the plan shape toppra's re-timing and CasADi's free-path cycle share.

Each piece (:class:`TimedPiece`) is a joint trajectory (or a hold) with its payload; the plan
chains them, places the pick and release events and samples the joint reference
(:meth:`TimedCyclePlan.sample`). :func:`assemble` chains pieces and, given the control period,
moves every event onto its grid (the dwell at each pick is lengthened; see
:mod:`t3kr_pin.trajectories.toppra_cycle`). :func:`peak_torque` checks a piece on a fine grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from t3kr_pin.errors import TrajectoryError
from t3kr_pin.interfaces import Dynamics
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.trajectories.cycle import Event, sample_count
from t3kr_pin.trajectories.plan import Plan
from t3kr_pin.trajectories.reference import JointReference

__all__ = ["TimedPiece", "TimedCyclePlan", "TcpTrajectory", "SegmentTrajectory", "assemble", "peak_torque", "on_grid"]


@dataclass
class TimedPiece:
    """One re-timed piece: ``kind`` ('move' / 'throw' / 'flight' / 'brake' / 'hold'), duration [s], payload [kg];
    ``release_at``: the planned release's instant [s] from the piece's start when it is not the piece's end (a
    free-flight arc: its middle), else ``None``."""

    kind: str
    duration: float
    payload: float
    trajectory: object = None  # toppra joint trajectory (None for a hold)
    q_hold: np.ndarray | None = None
    scurve_duration: float = 0.0
    release_at: float | None = None


class TcpTrajectory:
    """A TCP motion seen as a joint trajectory, called like toppra's: ``traj(t)`` the angles ``q`` [rad],
    ``traj(t, 1)`` the rates [rad/s], ``traj(t, 2)`` the accelerations [rad/s²] (through the closed-form inverse
    kinematics and Jacobian); ``t`` [s] from the start, a scalar or an array. Subclasses give ``tcp(t)`` (the
    pose and its rates (n, 4), base frame) and ``duration`` [s]; ``kinematics`` is the robot's."""

    kinematics: T3KRKinematics

    def tcp(self, t):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def __call__(self, t, order: int = 0):
        scalar = np.ndim(t) == 0
        X, Xd, Xdd = self.tcp(t)
        kin = self.kinematics
        q = kin.inverse_kinematics(X)
        if order > 0:
            J = kin.jacobian(q, X)
            qd = np.linalg.solve(J, Xd[..., None])[..., 0]
            if order > 1:
                out = np.linalg.solve(J, (Xdd - kin.acceleration_bias(q, qd, X))[..., None])[..., 0]
            else:
                out = qd
        else:
            out = q
        return out[0] if scalar else out


class SegmentTrajectory(TcpTrajectory):
    """An S-curve piece (a :class:`~.scurve.Segment` or a :class:`~.cycle.FreeFlight` arc: anything with
    ``sample(t)`` and ``duration``) seen as a joint trajectory; ψ = 0."""

    def __init__(self, kinematics: T3KRKinematics, segment):
        self.kinematics, self.segment = kinematics, segment

    @property
    def duration(self) -> float:
        """Length of the segment [s]."""
        return float(self.segment.duration)

    def tcp(self, t):
        """``(X, Ẋ, Ẍ)`` (n, 4) [m, m/s, m/s²; ψ = 0] at times ``t`` [s] from the segment's start."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X, Xd, Xdd = (np.zeros((len(t), 4)) for _ in range(3))
        X[:, :3], Xd[:, :3], Xdd[:, :3] = self.segment.sample(np.clip(t, 0.0, self.duration))
        return X, Xd, Xdd


@dataclass
class TimedCyclePlan(Plan):
    """A cycle of timed pieces (toppra's re-timing, CasADi's free-path cycle): ``pieces`` in order, ``events`` at their new times, the
    ``scurve_duration`` [s] it started from, its ``peak_torque`` [N·m, joint side] on the check grid,
    the smallest ``torque_margin`` (fraction of the limit) toppra was given, the ``time_step`` [s]
    on whose grid every pick and release lies (``None``: not aligned), the ``alignment_padding``
    [s] of extra dwell that the alignment added to the cycle, and the ``releases``
    (:class:`~.release.Release`: point [m], velocity [m/s], flight time and the durations [s] of
    the throw and brake around it); ``kinematics`` samples it, ``held`` names the limits the planner
    held (see :attr:`limits`)."""

    pieces: list[TimedPiece]
    events: list[Event]
    scurve_duration: float
    peak_torque: float = float("nan")  # largest |joint torque| on the check grid [N·m]
    torque_margin: float = float("nan")  # smallest fraction of the limit toppra was given
    time_step: float | None = None
    alignment_padding: float = 0.0
    releases: list = field(default_factory=list)
    kinematics: T3KRKinematics | None = field(default=None, repr=False, compare=False)
    held: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Cycle time [s]."""
        return float(sum(p.duration for p in self.pieces))

    @property
    def limits(self) -> dict:
        """The limits the planner held, by name with units (torque, joint speed and acceleration, TCP caps)."""
        return dict(self.held)

    def sample(self, dt: float | None = None) -> JointReference:
        """Joint reference sampled every ``dt`` [s] (default: the plan's ``time_step``); pose and
        Cartesian rates through FK and J. A sample on a piece boundary takes the next piece's state."""
        kinematics = self.kinematics
        if kinematics is None:
            raise TrajectoryError("this plan carries no kinematics to sample with; plan it with time_optimal_cycle or minimum_time_cycle")
        if dt is None:
            dt = self.time_step
        if dt is None:
            raise TrajectoryError("sampling period dt = None s; expected > 0 (this plan has no time_step to default to)")
        n = sample_count(self.duration, dt)
        t = np.arange(n) * dt
        q, qd, qdd = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
        pay = np.zeros(n)
        start = 0.0
        for k, p in enumerate(self.pieces):
            last = k == len(self.pieces) - 1
            sel = (t >= start - 1e-12) & ((t < start + p.duration - 1e-12) | last)
            tl = np.clip(t[sel] - start, 0.0, p.duration)
            if p.trajectory is None:
                q[sel] = p.q_hold
            else:
                q[sel], qd[sel], qdd[sel] = p.trajectory(tl), p.trajectory(tl, 1), p.trajectory(tl, 2)
            pay[sel] = p.payload
            start += p.duration
        # an object is gone from its release event to the next pick (a free-flight arc carries its release inside it)
        picks = sorted(e.time for e in self.events if e.kind == "pick")
        for e in self.events:
            if e.kind == "release":
                nxt = next((tp for tp in picks if tp > e.time + 1e-9), np.inf)
                pay[(t >= e.time - 1e-9) & (t < nxt - 1e-9)] = 0.0
        X = kinematics.forward_kinematics_batch(q)
        J = kinematics.jacobian(q, X)
        Xd = np.einsum("nij,nj->ni", J, qd)
        Xdd = np.einsum("nij,nj->ni", J, qdd) + kinematics.acceleration_bias(q, qd, X)
        return JointReference(t, q, qd, qdd, X, Xd, Xdd, pay, list(self.events))


def peak_torque(piece: TimedPiece, dynamics: Dynamics, step: float) -> float:
    """Largest |joint torque| [N·m] of a piece on a time grid of ``step`` [s] (ends included)."""
    if piece.trajectory is None:
        return float(np.abs(dynamics.with_payload(piece.payload).gravity(piece.q_hold)).max())
    t = np.linspace(0.0, piece.duration, max(50, int(np.ceil(piece.duration / step))) + 1)
    tr = piece.trajectory
    q, qd, qdd = tr(t), tr(t, 1), tr(t, 2)
    return float(np.abs(dynamics.with_payload(piece.payload).inverse_dynamics(q, qd, qdd)).max())


def on_grid(t: float, time_step: float) -> float:
    """The first instant of the ``time_step`` grid at or after ``t`` [s] (``t`` itself if on it)."""
    return float(np.ceil(t / time_step - 1e-9)) * time_step


def assemble(timed, scurve_duration: float, time_step: float | None, kinematics: T3KRKinematics, held: dict,
             cls=TimedCyclePlan, lead: float = 0.0, **fields) -> TimedCyclePlan:
    """Chain the re-timed pieces ``timed = (items, peak torque, margin)`` into a ``cls`` plan; with ``time_step``
    [s], pad each pick's dwell so that picks and releases fall on the grid. Each release event is commanded
    ``lead`` [s] before its planned instant (a whole number of periods). ``held``: the limits held; ``fields``:
    further fields of ``cls``."""
    items, worst, margin = timed
    pieces, events, t, padding = [], [], 0.0, 0.0
    for k, (piece, pick, release) in enumerate(items):
        if pick is not None:
            if time_step is not None:
                t_pick = on_grid(t, time_step)  # the robot is at rest from t on
                events.append(Event("pick", pick.index, t_pick, pick.mass))
                # the dwell (possibly none) and the throw that follows it
                hold = piece if piece.kind == "hold" else None
                throw = items[k + 1][0] if hold is not None else piece
                dwell = hold.duration if hold is not None else 0.0
                t_release = on_grid(t_pick + dwell + throw.duration, time_step)
                extra = t_release - throw.duration - t - dwell
                if hold is not None:
                    piece = TimedPiece("hold", dwell + extra, piece.payload, None, hold.q_hold, hold.scurve_duration)
                elif extra > 0:
                    q_rest = throw.trajectory(0.0)
                    pieces.append(TimedPiece("hold", extra, pick.mass, None, np.asarray(q_rest, float), 0.0))
                    t += extra
                padding += extra
            else:
                events.append(Event("pick", pick.index, t, pick.mass))
        pieces.append(piece)
        t += piece.duration
        if release is not None:
            if time_step is not None:
                t = on_grid(t, time_step)  # equal to t to rounding: the dwell was padded for this
            t_rel = t if piece.release_at is None else t - piece.duration + piece.release_at
            if time_step is not None:
                t_rel = float(np.round(t_rel / time_step)) * time_step
            events.append(Event("release", release.index, t_rel - lead, release.mass))
    return cls(pieces, events, scurve_duration, worst, margin, time_step, padding, kinematics=kinematics, held=held, **fields)
