"""Joint references from a Cartesian plan: q_d, q̇_d, q̈_d through IK, J and J̇."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from t3kr_pin.errors import TrajectoryError, WorkspaceError
from t3kr_pin.t3kr.kinematics import T3KRKinematics

__all__ = ["JointReference", "joint_reference"]


@dataclass
class JointReference:
    """A reference sampled on the control grid (what the simulator consumes).

    Attributes:
        t: Sample times (n,) [s], uniform.
        q, qd, qdd: Desired actuated angles [rad], rates [rad/s], accelerations [rad/s²], (n, dof): one
            column per actuated joint (4 for the T3KR).
        X, Xd, Xdd: Desired tool pose and its derivatives in the base frame, (n, k): for the T3KR k = 4,
            ``(x, y, z, ψ)`` [m, m, m, rad]; for a loaded chain its payload frame's position [m] (k = 3).
        payload: Mass carried by the plan at each sample (n,) [kg].
        events: Payload events (``kind``, ``index``, ``time``, ``mass``), picks and releases.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    Xdd: np.ndarray
    payload: np.ndarray
    events: list = field(default_factory=list)

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return float(self.t[1] - self.t[0])

    def __len__(self) -> int:
        return self.t.size

    def with_masses(self, masses) -> JointReference:
        """The same motion carrying other masses: ``masses[i]`` [kg] for object ``i`` between its pick and its
        release (the payload per sample and the events' masses); what a perturbed case of a study tracks.

        Raises:
            TrajectoryError: a mass per object not given, or not a finite mass >= 0.
        """
        picks = {e.index: e for e in self.events if e.kind == "pick"}
        m = np.asarray(masses, dtype=float)
        if m.ndim != 1 or m.size < len(picks) or not np.all(np.isfinite(m)) or np.any(m < 0):
            raise TrajectoryError(f"with_masses: masses = {masses!r}; expected a finite mass >= 0 [kg] for each of the "
                                  f"{len(picks)} objects")
        payload = np.zeros_like(self.payload)
        for e in self.events:
            if e.kind == "release":
                a, b = (int(round((x - self.t[0]) / self.dt)) for x in (picks[e.index].time, e.time))
                payload[a:b] = m[e.index]
        events = [dataclasses.replace(e, mass=float(m[e.index])) for e in self.events]
        return dataclasses.replace(self, payload=payload, events=events)

    def head(self, duration: float) -> JointReference:
        """The first ``duration`` [s] of the reference (events after it dropped)."""
        n = int(np.searchsorted(self.t, duration + 1e-12, side="right"))
        cut = {k: getattr(self, k)[:n] for k in ("t", "q", "qd", "qdd", "X", "Xd", "Xdd", "payload")}
        return JointReference(**cut, events=[e for e in self.events if e.time <= duration])


def joint_reference(kinematics: T3KRKinematics, samples, events=()) -> JointReference:
    """Map Cartesian ``samples`` (``t, X, Xd, Xdd, payload``) to joint space with the robot's
    closed-form ``kinematics``; ``events`` (picks, releases) are passed through.

    ``q_d = IK(X)``, ``q̇_d = J⁻¹ Ẋ``, ``q̈_d = J⁻¹ (Ẍ − J̇ q̇_d)``, in one compiled pass
    (:meth:`~t3kr_pin.t3kr.kinematics.T3KRKinematics.joint_path`).

    Raises:
        WorkspaceError: a sample is unreachable or ``cond(J)`` exceeds the limit (names its time).
    """
    X, Xd, Xdd = samples.X, samples.Xd, samples.Xdd
    q, qd, qdd, bound = kinematics.joint_path(X, Xd, Xdd, samples.t)
    # cond₂(J) ≤ ‖J‖_F ‖J⁻¹‖_F: the exact 2-norm condition number only where that bound exceeds the limit
    cmax = kinematics.params.max_condition_number
    suspect = np.flatnonzero(~(bound <= cmax))
    if suspect.size:
        cond = np.linalg.cond(kinematics.jacobian(q[suspect], X[suspect]))
        if not np.all(cond <= cmax):
            k = int(suspect[np.argmax(cond)])
            raise WorkspaceError(f"reference at t = {samples.t[k]:.4f} s: cond(J) = {np.max(cond):.1f} > {cmax:g} at X = {X[k]}")
    return JointReference(samples.t, q, qd, qdd, X, Xd, Xdd, samples.payload, list(events))
