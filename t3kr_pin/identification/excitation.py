"""Exciting trajectories: periodic joint motions whose regressor is well conditioned.

Each actuated joint follows a finite Fourier series that starts at rest,

    q_i(t) = q0_i + Σ_k [a_ik sin(kωt) + b_ik (cos(kωt) − 1)],   Σ_k k a_ik = 0,   Σ_k k² b_ik = 0,

so ``q(0) = q0``, ``q̇(0) = 0`` and ``q̈(0) = 0`` (the robot starts from rest without a torque step)
and the motion repeats with period ``2π/ω``. :func:`optimise_excitation` chooses the coefficients
that minimise the condition number of the regressor sampled over one period (scipy's SLSQP),
with every sample inside the workspace box and within the joint speed, acceleration and
torque limits.

The condition number is that of the regressor with each column scaled by its parameter's nominal
magnitude, ``cond(W·diag|θ_nom|)``: the regressor of relative parameters, which does not change
with the choice of units (a column in kg·m² against one in kg) and measures how evenly the
motion determines each parameter's relative value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from t3kr_pin.errors import ParameterError, T3KRError
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.trajectories.reference import JointReference

__all__ = ["FourierExcitation", "ExcitationLimits", "OptimisedExcitation", "optimise_excitation"]


@dataclass(frozen=True)
class FourierExcitation:
    """A periodic joint motion starting at rest (see the module's docstring).

    Attributes:
        start: ``q0`` [rad] (n,).
        base_frequency: ``ω/2π`` [Hz].
        sine, cosine: ``a`` and ``b`` [rad], ``(n, harmonics)``; they must satisfy the rest conditions.
    """

    start: np.ndarray
    base_frequency: float
    sine: np.ndarray
    cosine: np.ndarray

    @property
    def period(self) -> float:
        """One period [s]."""
        return 1.0 / self.base_frequency

    @classmethod
    def from_free(cls, start, base_frequency: float, free: np.ndarray) -> FourierExcitation:
        """From the free coefficients (harmonics 2..H of each series; the first harmonic's closes the rest conditions)."""
        start = np.asarray(start, dtype=float)
        n = start.size
        free = np.asarray(free, dtype=float).reshape(2, n, -1)
        k = np.arange(2, free.shape[2] + 2)
        a1 = -(free[0] * k).sum(axis=1)  # Σ k a_k = 0
        b1 = -(free[1] * k * k).sum(axis=1)  # Σ k² b_k = 0
        return cls(start, float(base_frequency), np.column_stack([a1, free[0]]), np.column_stack([b1, free[1]]))

    def motion(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, q̇, q̈)`` at times ``t`` [s]: [rad], [rad/s], [rad/s²], each ``(len(t), n)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2.0 * np.pi * self.base_frequency
        k = np.arange(1, self.sine.shape[1] + 1)
        ph = np.outer(t, k * w)  # (m, H)
        s, c = np.sin(ph), np.cos(ph)
        kw = k * w
        q = self.start + s @ self.sine.T + (c - 1.0) @ self.cosine.T
        qd = (c * kw) @ self.sine.T - (s * kw) @ self.cosine.T
        qdd = -(s * kw**2) @ self.sine.T - (c * kw**2) @ self.cosine.T
        return q, qd, qdd

    def reference(self, kinematics: T3KRKinematics, duration: float, time_step: float) -> JointReference:
        """The motion sampled every ``time_step`` [s] for ``duration`` [s] as a reference (no payload, no events)."""
        n = int(round(duration / time_step)) + 1
        t = np.arange(n) * time_step
        q, qd, qdd = self.motion(t)
        X = kinematics.forward_kinematics_batch(q)
        Xd = np.einsum("kij,kj->ki", kinematics.jacobian(q, X), qd)
        return JointReference(t, q, qd, qdd, X, Xd, np.zeros_like(X), np.zeros(n), [])


@dataclass(frozen=True)
class ExcitationLimits:
    """What an exciting motion must respect (SI units, joint side).

    Attributes:
        joint_speed: ``|q̇|`` [rad/s]; joint_acceleration: ``|q̈|`` [rad/s²]; joint_torque: ``|τ|`` [N·m]
            with the nominal model (a margin is left for the controller's feedback).
        box: ``(lower, upper)`` of the TCP pose ``(x, y, z, ψ)`` [m, rad].
    """

    joint_speed: float
    joint_acceleration: float
    joint_torque: float
    box: tuple


@dataclass(frozen=True)
class OptimisedExcitation:
    """Result of :func:`optimise_excitation`.

    Attributes:
        excitation: The motion.
        condition_number: ``cond(W·diag|θ_nom|)`` over one period at the optimum.
        initial_condition_number: The same at the starting guess.
        iterations: SLSQP iterations; message: its final message; feasible: every constraint holds at the optimum.
    """

    excitation: FourierExcitation
    condition_number: float
    initial_condition_number: float
    iterations: int
    message: str
    feasible: bool


def optimise_excitation(
    regressor: Callable,
    inverse_dynamics: Callable,
    kinematics: T3KRKinematics,
    scale,
    limits: ExcitationLimits,
    start,
    base_frequency: float,
    harmonics: int = 5,
    points: int = 100,
    max_iterations: int = 60,
    seed: int = 0,
) -> OptimisedExcitation:
    """The Fourier excitation minimising the scaled regressor's condition number, within ``limits``.

    Args:
        regressor: ``W(q, q̇, q̈)`` of ``m`` samples ``(m, n)`` stacked, ``(m·n, p)``.
        inverse_dynamics: Nominal torque ``τ(q, q̇, q̈)`` [N·m] of ``m`` samples, ``(m, n)``.
        kinematics: For the TCP pose of each sample (forward kinematics).
        scale: Each parameter's nominal magnitude (p,).
        limits: The bounds the motion must stay within.
        start: ``q0`` [rad], where the motion starts and ends (at rest).
        base_frequency: [Hz]; the motion's period is its inverse.
        harmonics: Harmonics per joint (≥ 2).
        points: Samples per period at which the cost and the constraints are evaluated.
        max_iterations: SLSQP iterations.
        seed: Seed of the starting guess (small random coefficients, scaled into the limits).

    Raises:
        ParameterError: fewer than 2 harmonics or a start outside the box.
    """
    if not (isinstance(harmonics, int) and harmonics >= 2):
        raise ParameterError(f"optimise_excitation: harmonics = {harmonics!r}; expected an integer >= 2")
    start = np.asarray(start, dtype=float)
    n = start.size
    scale = np.abs(np.asarray(scale, dtype=float))
    lo, hi = (np.asarray(b, dtype=float) for b in limits.box)
    X0 = kinematics.forward_kinematics(start)
    if np.any(X0 < lo) or np.any(X0 > hi):
        raise ParameterError(f"optimise_excitation: the start pose {X0} is outside the box {lo}..{hi}")
    t = np.arange(points) / (points * base_frequency)
    shape = (2, n, harmonics - 1)

    cache: dict = {}
    incumbent: dict = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            ex = FourierExcitation.from_free(start, base_frequency, x)
            q, qd, qdd = ex.motion(t)
            try:
                X = kinematics.forward_kinematics_batch(q, X0)
                W = regressor(q, qd, qdd) * scale
                tau = inverse_dynamics(q, qd, qdd)
                s = np.linalg.svd(W, compute_uv=False)
                cost = np.log(s[0] / s[-1])
                g = np.concatenate([
                    (X - lo).ravel(), (hi - X).ravel(),
                    1.0 - (qd / limits.joint_speed).ravel() ** 2,
                    1.0 - (qdd / limits.joint_acceleration).ravel() ** 2,
                    1.0 - (tau / limits.joint_torque).ravel() ** 2,
                ])
            except T3KRError:  # no assembly or a singular pose along the motion: infeasible, not an error
                cost, g = 50.0, -np.ones(2 * 4 * points + 3 * n * points)
            if len(cache) > 4096:
                cache.clear()
            cache[key] = (cost, g)
            if g.min() >= 0 and cost < incumbent.get("cost", np.inf):  # the best feasible point seen
                incumbent.update(cost=cost, x=key)
        return cache[key]

    rng = np.random.default_rng(seed)
    k = np.arange(2, harmonics + 1)
    x = rng.normal(0.0, 1.0, shape) / k**2  # higher harmonics smaller, as a smooth motion's are
    # scale the guess down until it is feasible (a small motion around the start always is)
    for _ in range(40):
        if evaluate(x.ravel())[1].min() >= 0:
            break
        x *= 0.7
    x = x.ravel()
    initial = float(np.exp(evaluate(x)[0]))
    res = scipy.optimize.minimize(
        lambda v: evaluate(v)[0], x, method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda v: evaluate(v)[1]}],
        options={"maxiter": max_iterations, "ftol": 1e-6},
    )
    evaluate(res.x)
    best = np.frombuffer(incumbent["x"]) if incumbent else x  # SLSQP may end on an infeasible iterate
    cost, g = evaluate(best)
    return OptimisedExcitation(
        FourierExcitation.from_free(start, base_frequency, best), float(np.exp(cost)), initial,
        int(res.nit), str(res.message), bool(g.min() >= -1e-9),
    )
