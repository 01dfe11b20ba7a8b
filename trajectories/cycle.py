"""The paper's pick-and-throw cycle (section 5.2, Fig. 2) as jerk-limited Cartesian segments.

From the central position ``P0`` the TCP goes to pick 1 (at rest, dwell while the gripper
closes), accelerates to release point 1 and lets go with the planned velocity, brakes and
goes to pick 2, and so on; after the last throw it returns to ``P0``. ψ stays 0.

**Throws insensitive to the gripper's timing** (``CycleSpec.ballistic_window`` > 0): around each
release the TCP follows the object's own free-flight arc for ± the window (a
:class:`FreeFlight` piece: acceleration exactly gravity, the jerk-limited segments before and
after it end and start with that acceleration), so an object that leaves early or late inside
the window leaves on the same parabola, and lands where it would have. An object on that arc is
in free fall in the gripper: it pushes on nothing, so holding it longer changes no torque either.
``CycleSpec.release_lead`` moves the commanded release earlier by the gripper's mean opening
delay, so that the object leaves at the planned instant on average.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from t3kr_pin.errors import TrajectoryError, WorkspaceError
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.trajectories.limits import G, Limits
from t3kr_pin.trajectories.plan import CONTROL_PERIOD, Plan
from t3kr_pin.trajectories.reference import JointReference, joint_reference
from t3kr_pin.trajectories.release import Release, plan_release
from t3kr_pin.trajectories.scurve import plan_segment

__all__ = ["EventKind", "CycleSpec", "Event", "Hold", "FreeFlight", "window_steps", "PickAndThrowPlan", "plan_cycle", "release_boxes", "CartesianSamples", "MAX_SAMPLES", "sample_count", "arc_ends"]

#: Most samples a plan may be sampled into: 400 s at the 0.4 ms control period, ~0.5 GB of
#: reference and simulation records. A longer cycle is almost surely a typo (a 1e9 s dwell).
MAX_SAMPLES = 1_000_000


def sample_count(duration: float, dt: float) -> int:
    """Samples from 0 to the first at or after ``duration`` [s] every ``dt`` [s]; refuses more than :data:`MAX_SAMPLES`."""
    if not (np.isfinite(dt) and dt > 0):
        raise TrajectoryError(f"sampling period dt = {dt!r} s; expected > 0")
    n = duration / dt
    if not n < MAX_SAMPLES:
        raise TrajectoryError(
            f"the cycle lasts {duration:.6g} s: {n:.3g} samples of {dt:g} s, more than the {MAX_SAMPLES} allowed "
            f"({MAX_SAMPLES * dt:g} s); check the dwell and the limits"
        )
    return int(np.ceil(n - 1e-9)) + 1


@dataclass(frozen=True)
class CycleSpec:
    """What to throw where (positions [m] in the base frame, masses [kg]).

    Attributes:
        home: Central position ``P0``.
        picks: Pick positions ``P1..Pn``.
        masses: Mass of each object [kg].
        target: Landing target ``Pf`` (outside the workspace).
        limits: TCP limits.
        dwell: Time at rest on each pick while the gripper closes [s] (assumed 50 ms).
        path_margin: How far beyond the workspace box [m] the braking after a throw may go.
        ballistic_window: Half-width [s] of the free-flight arc the TCP follows around each release
            (rounded up to whole control periods); 0: the paper's release at zero acceleration.
        release_lead: How long [s] before the planned release the gripper is commanded to open (its
            mean opening delay; rounded to whole control periods); 0: on the instant.
        drags: Each object's quadratic drag per unit mass [1/m] (``a = g − k |v| v``;
            :func:`~.ballistic.drag_per_mass`), ``()`` for flights in vacuum. The CasADi free-path cycle lands
            each object against it; the release search (S-curve, toppra) still plans in vacuum.
    """

    home: tuple = (0.0, 0.0, -0.74)
    picks: tuple = ((-0.20, -0.20, -0.80), (-0.15, 0.20, -0.80), (0.10, -0.15, -0.80))
    masses: tuple = (0.05, 0.10, 0.15)
    target: tuple = (0.90, 0.10, -0.80)
    limits: Limits = field(default_factory=Limits)
    dwell: float = 0.05
    path_margin: float = 0.10
    ballistic_window: float = 0.0
    release_lead: float = 0.0
    drags: tuple = ()

    def __post_init__(self) -> None:
        if len(self.picks) != len(self.masses) or not self.picks:
            raise TrajectoryError(f"CycleSpec: {len(self.picks)} picks but {len(self.masses)} masses; expected one mass per pick")
        if any(not (np.isfinite(m) and m >= 0) for m in self.masses):
            raise TrajectoryError(f"CycleSpec.masses = {self.masses}; expected finite masses >= 0 kg")
        if not (np.isfinite(self.dwell) and self.dwell >= 0):
            raise TrajectoryError(f"CycleSpec.dwell = {self.dwell!r} s; expected >= 0")
        if not (np.isfinite(self.path_margin) and self.path_margin >= 0):
            raise TrajectoryError(f"CycleSpec.path_margin = {self.path_margin!r} m; expected >= 0")
        if self.drags and (len(self.drags) != len(self.picks)
                           or not all(isinstance(k, (int, float)) and np.isfinite(k) and k >= 0 for k in self.drags)):
            raise TrajectoryError(f"CycleSpec.drags = {self.drags!r}; expected one drag per unit mass >= 0 [1/m] per pick (or none)")
        for name in ("ballistic_window", "release_lead"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and 0 <= v <= 0.05):
                raise TrajectoryError(f"CycleSpec.{name} = {v!r} s; expected a time in [0, 0.05] s")


class EventKind(StrEnum):
    """What happens to an object at an event: it is picked (carried from then on) or released (thrown)."""

    PICK = "pick"
    RELEASE = "release"


@dataclass(frozen=True)
class Event:
    """A payload event: ``kind`` (:class:`EventKind`, ``"pick"`` or ``"release"``) of object ``index`` (mass [kg])
    at ``time`` [s]. A kind given as a string is checked and stored as its :class:`EventKind` (equal to the string).

    Raises:
        TrajectoryError: a kind that is neither (names the valid ones).
    """

    kind: EventKind
    index: int
    time: float
    mass: float

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", EventKind(self.kind))
        except ValueError:
            raise TrajectoryError(f"Event kind {self.kind!r}; expected one of {[k.value for k in EventKind]}") from None


@dataclass
class CartesianSamples:
    """The plan sampled on a grid: time [s], pose X, Ẋ, Ẍ (n, 4) [m, rad], carried payload [kg]."""

    t: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    Xdd: np.ndarray
    payload: np.ndarray


class Hold:
    """A dwell at rest at the point ``p`` [m] (base frame) for ``duration`` [s], sampled like a segment."""

    def __init__(self, p, duration):
        self.p, self.duration = np.asarray(p, float), float(duration)

    def sample(self, t):
        """``(p, v, a)`` (n, 3) [m, m/s, m/s²] at times ``t`` [s]: the point, at rest."""
        n = np.atleast_1d(t).size
        return np.tile(self.p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))


class FreeFlight:
    """The TCP on a free-flight arc: from ``p`` [m] with velocity ``v`` [m/s] under ``gravity`` (3,) [m/s²]
    (base frame) for ``duration`` [s], sampled like a segment; the planned release is at its middle."""

    def __init__(self, p, v, gravity, duration):
        self.p, self.v, self.g = (np.asarray(x, float).reshape(3) for x in (p, v, gravity))
        self.duration = float(duration)

    @property
    def release_time(self) -> float:
        """The planned leaving instant [s] from the arc's start (its middle)."""
        return self.duration / 2

    def sample(self, t):
        """``(p, v, a)`` (n, 3) [m, m/s, m/s²] at times ``t`` [s] from the arc's start."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)[:, None]
        return self.p + self.v * t + 0.5 * self.g * t**2, self.v + self.g * t, np.tile(self.g, (t.shape[0], 1))


def window_steps(spec: CycleSpec, time_step: float | None) -> tuple[float, float]:
    """``(window, lead)`` [s] of ``spec`` on the ``time_step`` grid: the half-window rounded up to whole periods,
    the lead rounded to the nearest (both as given without a grid)."""
    if not time_step:
        return float(spec.ballistic_window), float(spec.release_lead)
    return (float(np.ceil(spec.ballistic_window / time_step - 1e-9)) * time_step,
            float(np.round(spec.release_lead / time_step)) * time_step)


def arc_ends(point, velocity, gravity, window: float):
    """The free-flight arc through the release ``(point, velocity)`` [m, m/s] under ``gravity`` (3,) [m/s²]: its state
    ``(p, v)`` ``window`` [s] before and after the release, each (3,)."""
    p, v, g = (np.asarray(x, float) for x in (point, velocity, gravity))
    return (p - v * window + 0.5 * g * window**2, v - g * window), (p + v * window + 0.5 * g * window**2, v + g * window)


@dataclass
class PickAndThrowPlan(Plan):
    """A planned cycle: the ``spec`` it realises, its ``pieces`` (segments and holds) with their
    ``start_times`` [s], the payload ``events``, the ``releases``, the ``time_step`` [s] its
    segments and dwells are whole multiples of (``None``: not aligned) and the ``kinematics``
    that map it to joint space."""

    spec: CycleSpec
    pieces: list
    start_times: np.ndarray
    events: list[Event]
    releases: list[Release]
    time_step: float | None = None
    kinematics: T3KRKinematics | None = field(default=None, repr=False, compare=False)

    @property
    def limits(self) -> dict:
        """The S-curve's per-axis TCP caps (base frame), and its dwell."""
        lim = self.spec.limits
        return {"tcp_velocity_per_axis_m_s": lim.velocity, "tcp_acceleration_per_axis_m_s2": lim.acceleration,
                "tcp_jerk_per_axis_m_s3": lim.jerk, "dwell_s": self.spec.dwell}

    @property
    def duration(self) -> float:
        """Cycle time [s]."""
        return float(self.start_times[-1] + self.pieces[-1].duration)

    @property
    def release_times(self) -> list[float]:
        return [e.time for e in self.events if e.kind == "release"]

    def payload_at(self, t) -> np.ndarray:
        """Payload mass [kg] carried at times ``t`` [s] (picked at arrival, released at the release instant).

        Event times are compared with a tolerance of 1e-9 s, so that a sample on an event
        instant counts as after it.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        m = np.zeros_like(t)
        picks = {e.index: e for e in self.events if e.kind == "pick"}
        for e in self.events:
            if e.kind == "release":
                p = picks[e.index]
                m[(t >= p.time - 1e-9) & (t < e.time - 1e-9)] = e.mass
        return m

    def sample(self, dt: float | None = None) -> JointReference:
        """The joint reference every ``dt`` [s] (default: ``time_step``): :meth:`cartesian` through the inverse
        kinematics, ``J`` and ``J̇`` (:func:`~t3kr_pin.trajectories.joint_reference`), with the plan's events."""
        dt = self.time_step if dt is None else dt
        if dt is None:
            raise TrajectoryError("sampling period dt = None s; expected > 0 (this plan has no time_step to default to)")
        if self.kinematics is None:
            raise TrajectoryError("this plan carries no kinematics to sample with; plan it with plan_cycle")
        return joint_reference(self.kinematics, self.cartesian(dt), self.events)

    def cartesian(self, dt: float) -> CartesianSamples:
        """Sample the TCP every ``dt`` [s] from 0 until the first sample at or after the cycle's end (at rest there)."""
        n = sample_count(self.duration, dt)
        t = np.arange(n) * dt
        X = np.zeros((n, 4))
        Xd = np.zeros((n, 4))
        Xdd = np.zeros((n, 4))
        idx = np.clip(np.searchsorted(self.start_times, t, side="right") - 1, 0, len(self.pieces) - 1)
        for k, piece in enumerate(self.pieces):
            sel = idx == k
            if np.any(sel):
                p, v, a = piece.sample(t[sel] - self.start_times[k])
                X[sel, :3], Xd[sel, :3], Xdd[sel, :3] = p, v, a
        return CartesianSamples(t, X, Xd, Xdd, self.payload_at(t))


def release_boxes(kinematics: T3KRKinematics, spec: CycleSpec) -> tuple[tuple, tuple]:
    """``(release_box, path_box)``, each ``(lower, upper)`` (3,) [m] in the base frame: releases stay in
    the workspace box; segments may leave it by ``spec.path_margin`` (half of it in z)."""
    lo, hi = kinematics.workspace_box()
    margin = np.array([spec.path_margin, spec.path_margin, spec.path_margin / 2])
    return (lo[:3], hi[:3]), (lo[:3] - margin, hi[:3] + margin)


def plan_cycle(kinematics: T3KRKinematics, spec: CycleSpec | None = None, time_step: float | None = CONTROL_PERIOD) -> PickAndThrowPlan:
    """Plan the pick-and-throw cycle of ``spec`` for the robot of ``kinematics``.

    Args:
        kinematics: The robot's closed-form kinematics (workspace and reachability checks).
        spec: What to throw where; defaults to :class:`CycleSpec`.
        time_step: The control period [s] (default 0.4 ms, :data:`~.plan.CONTROL_PERIOD`): every segment
            and dwell lasts a whole number of steps, so picks and releases fall exactly on sampling
            instants. ``None``: ruckig's own durations, events between samples.

    Raises:
        WorkspaceError: the home or a pick pose is unreachable or near-singular.
        TrajectoryError: a target is out of throwing range, or limits are contradictory.
    """
    spec = spec or CycleSpec()
    release_box, path_box = release_boxes(kinematics, spec)
    lo, hi = release_box
    home = np.asarray(spec.home, dtype=float)
    picks = [np.asarray(p, dtype=float) for p in spec.picks]
    for name, p in [("home P0", home)] + [(f"pick P{k + 1}", p) for k, p in enumerate(picks)]:
        kinematics.check_pose(np.append(p, 0.0), what=name)
        if np.any(p < lo - 1e-12) or np.any(p > hi + 1e-12):
            raise WorkspaceError(
                f"{name} = {np.array2string(p, precision=3)} m is outside the workspace box "
                f"{np.array2string(lo, precision=3)} .. {np.array2string(hi, precision=3)} m"
            )
    zero = np.zeros(3)
    gravity = np.array([0.0, 0.0, -G])  # the release search's (plan_release's gravity below)
    window, lead = window_steps(spec, time_step)
    if window > 0 and spec.limits.acceleration < G:
        raise TrajectoryError(f"CycleSpec.ballistic_window = {spec.ballistic_window} s: the TCP's acceleration cap "
                              f"{spec.limits.acceleration:.3g} m/s^2 per axis is below gravity, so it cannot follow a free-flight arc")
    pieces, events, releases = [], [], []
    t = 0.0

    def add(piece):
        nonlocal t
        pieces.append(piece)
        t_start = t
        t += piece.duration
        return t_start

    ts = time_step
    add(plan_segment(home, zero, picks[0], zero, spec.limits, ts))
    dwell = spec.dwell if not ts else float(np.ceil(spec.dwell / ts - 1e-9) * ts)
    for k, P in enumerate(picks):
        events.append(Event("pick", k, t, float(spec.masses[k])))
        if dwell > 0:
            add(Hold(P, dwell))
        N = picks[k + 1] if k + 1 < len(picks) else home
        rel = plan_release(P, N, spec.target, spec.limits, release_box, path_box, gravity=G)
        releases.append(rel)
        if window > 0:  # the throw ends on the arc, which carries the release at its middle; the brake leaves from it
            (pa, va), (pb, vb) = arc_ends(rel.point, rel.velocity, gravity, window)
            add(plan_segment(P, zero, pa, va, spec.limits, ts, end_acceleration=gravity))
            t_release = add(FreeFlight(pa, va, gravity, 2 * window)) + window
            add_brake = plan_segment(pb, vb, N, zero, spec.limits, ts, start_acceleration=gravity)
        else:
            add(plan_segment(P, zero, rel.point, rel.velocity, spec.limits, ts))
            t_release = t
            add_brake = plan_segment(rel.point, rel.velocity, N, zero, spec.limits, ts)
        if t_release - lead <= events[-1].time + dwell:
            raise TrajectoryError(f"CycleSpec.release_lead = {spec.release_lead} s: object {k}'s gripper would be told to "
                                  f"open before its throw starts (the throw lasts {t_release - events[-1].time - dwell:.4f} s)")
        events.append(Event("release", k, t_release - lead, float(spec.masses[k])))
        add(add_brake)
    starts = np.cumsum([0.0] + [p.duration for p in pieces[:-1]])
    return PickAndThrowPlan(spec, pieces, starts, events, releases, time_step, kinematics)
