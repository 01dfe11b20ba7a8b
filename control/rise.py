"""RISE (eq. 8), the paper's ERISE+ (eq. 11) and ERISE+b (its δ term's gain bounded).

Both integrals are integrated at the control instants by the trapezoidal rule,
``ν_k = ν_{k−1} + (t_k − t_{k−1})·(f_k + f_{k−1})/2``, starting from ``ν(t0) = 0``; with
the ``−(Ks + I) e2(t0)`` term this makes the RISE feedback exactly zero at ``t0``.
Eq. 11 writes ``K_s(t0)`` in that term and ``K_s0`` in the integral; both are read as
the constant ``K_s`` (the gains are constant).

The state vector of both laws is ``[ν (n), f_{k−1} (n), e2(t0) (n), t_{k−1}]`` for ``n`` joints.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.control.base import CompiledLaw, LawController, ModelBasedController, ModelPoint, dof_count, gain
from t3kr_pin.interfaces import Dynamics

__all__ = ["RISE", "ERISEPlus", "ERISEPlusBounded", "RiseGains", "BoundedRiseGains", "rise_step", "erise_step", "erise_b_step"]


class RiseGains(NamedTuple):
    """Diagonals (n,) ``lambda1`` Λ1 [1/s], ``lambda2`` Λ2 [1/s], ``ks1`` = Ks + 1 [N·m·s/rad],
    ``beta`` β [N·m/s]; ``delta`` δ [N·m/(rad³·s)] and the feedback ``scale``."""

    lambda1: np.ndarray
    lambda2: np.ndarray
    ks1: np.ndarray
    beta: np.ndarray
    delta: float
    scale: float


#: :class:`RiseGains` and ``delta_gain_max``: the bound on the δ term's gain ``δ‖e‖²`` [N·m/(rad·s)], before the scale.
BoundedRiseGains = NamedTuple("BoundedRiseGains", [*RiseGains.__annotations__.items(), ("delta_gain_max", float)])
BoundedRiseGains.__doc__ = (
    "RiseGains and ``delta_gain_max``: the bound on the δ term's gain ``δ‖e‖²`` [N·m/(rad·s)], before the feedback scale."
)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _rise_feedback(g, gain_max, state, t, reset, e, ed, tau):
    """``tau ← scale·[(Ks+I)(e2 − e2(t0)) + ∫ ((Ks+I) Λ2 e2 + β sgn(e2) + min(δ‖e‖², gain_max) e2)]``, ``e2 = ė + Λ1 e``."""
    n = e.size
    ee = 0.0
    for j in range(n):
        ee += e[j] * e[j]
    dg = min(g.delta * ee, gain_max)  # exactly δ‖e‖² when gain_max is infinite
    if reset:
        state[3 * n] = t
    dt = t - state[3 * n]
    state[3 * n] = t
    for j in range(n):
        e2 = ed[j] + g.lambda1[j] * e[j]
        f = g.ks1[j] * g.lambda2[j] * e2 + g.beta[j] * np.sign(e2) + dg * e2
        if reset:
            state[j] = 0.0
            state[n + j] = f
            state[2 * n + j] = e2
        state[j] += 0.5 * dt * (f + state[n + j])
        state[n + j] = f
        tau[j] = g.scale * (g.ks1[j] * (e2 - state[2 * n + j]) + state[j])


@njit(cache=True, error_model="numpy", _nrt=False)
def rise_feedback(g, state, t, reset, e, ed, tau):
    """``tau ← scale·[(Ks+I)(e2 − e2(t0)) + ∫ ((Ks+I) Λ2 e2 + β sgn(e2) + δ‖e‖² e2)]``, ``e2 = ė + Λ1 e``."""
    _rise_feedback(g, np.inf, state, t, reset, e, ed, tau)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _model_compensation(g, ed, e, qd_des, qdd_des, M, C, G, tau):
    """``tau += M(q̈_d + Λ1 ė) + C(q̇_d + Λ1 e) + G``."""
    n = tau.size
    for j in range(n):
        s = G[j]
        for c in range(n):
            s += M[j, c] * (qdd_des[c] + g.lambda1[c] * ed[c]) + C[j, c] * (qd_des[c] + g.lambda1[c] * e[c])
        tau[j] += s


@njit(cache=True, error_model="numpy", _nrt=False)
def rise_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """RISE (eq. 8): the feedback alone, no model."""
    rise_feedback(g, state, t, reset, e, ed, tau)


@njit(cache=True, error_model="numpy", _nrt=False)
def erise_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """ERISE+ (eq. 11): ``M(q)(q̈_d + Λ1 ė) + C(q, q̇)(q̇_d + Λ1 e) + G(q)`` plus the RISE feedback with δ."""
    rise_feedback(g, state, t, reset, e, ed, tau)
    _model_compensation(g, ed, e, qd_des, qdd_des, M, C, G, tau)


@njit(cache=True, error_model="numpy", _nrt=False)
def erise_b_step(g, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
    """ERISE+b: ERISE+ with the δ term's gain ``δ‖e‖²`` bounded by ``g.delta_gain_max``."""
    _rise_feedback(g, g.delta_gain_max, state, t, reset, e, ed, tau)
    _model_compensation(g, ed, e, qd_des, qdd_des, M, C, G, tau)


def _rise_gains(owner, lambda1, lambda2, ks, beta, delta, scale, n) -> RiseGains:
    return RiseGains(
        gain(owner, "lambda1", lambda1, n=n, allow_zero=False),
        gain(owner, "lambda2", lambda2, n=n),
        gain(owner, "ks", ks, n=n) + 1.0,
        gain(owner, "beta", beta, n=n),
        float(gain(owner, "delta", delta, n=1)[0]),
        scale,
    )


class RISE(LawController):
    """Standard RISE (eq. 8), non-model-based; ``Γ(t0) = 0`` by construction.

    Args:
        lambda1: Λ1 [1/s] (> 0) in ``e2 = ė + Λ1 e``; default 674 (Table 2).
        lambda2: Λ2 [1/s]; default 7.2. ks: Ks [N·m·s/rad]; default 21. beta: β [N·m/s]; default 2.5.
        feedback_scale: Factor on the whole RISE torque (see :class:`~t3kr_pin.control.base.Controller`).
        dof: Number of actuated joints (4 for the T3KR; a loaded chain's ``n``).
    """

    name = "rise"
    law = CompiledLaw(rise_step, state_size=1, state_per_joint=3)

    def __init__(self, lambda1=674.0, lambda2=7.2, ks=21.0, beta=2.5, feedback_scale=1.0, dof=4):
        self._set_scale("RISE", feedback_scale)
        self._gains = _rise_gains("RISE", lambda1, lambda2, ks, beta, 0.0, self.scale, dof_count("RISE", dof))

    def law_gains(self) -> RiseGains:
        return self._gains

    def gains(self):
        g = self._gains
        return {"lambda1": g.lambda1, "lambda2": g.lambda2, "ks": g.ks1 - 1, "beta": g.beta}


class ERISEPlus(ModelBasedController):
    """ERISE+ (eq. 11): PD+-like compensation with Λ1 plus the RISE feedback and the δ term.

    ``τ = M(q)(q̈_d + Λ1 ė) + C(q, q̇)(q̇_d + Λ1 e) + G(q) + (Ks+I)(e2 − e2(t0))
    + ∫ δ‖e‖² e2 + ∫ [(Ks+I) Λ2 e2 + β sgn(e2)]``.

    Args:
        model: Dynamics model, evaluated at the measured state.
        lambda1: Λ1 [1/s]; default 150 (Table 2). lambda2: Λ2; default 1.5. ks: default 21.
        beta: default 2.5. delta: δ [N·m/(rad³·s)]; the paper gives no value: the default
            is the one tuned by its procedure (step v), see :data:`DEFAULT_DELTA`.
        feedback_scale: Factor on the RISE and δ terms (the compensation is joint side already).
    """

    name = "erise+"
    law = CompiledLaw(erise_step, state_size=1, model_point=ModelPoint.MEASURED, state_per_joint=3)
    #: δ tuned by the paper's step (v) on both paper scenarios with motor-side gains
    #: (t3kr_pin.experiments.delta_rule; `t3kr tune-delta` re-runs it): 1e12 admissible, 2e12
    #: admissible, 5e12 diverges at 9 G.
    DEFAULT_DELTA = 1e12

    def __init__(self, model: Dynamics, lambda1=150.0, lambda2=1.5, ks=21.0, beta=2.5, delta=None, feedback_scale=1.0):
        super().__init__(model)
        self._set_scale("ERISE+", feedback_scale)
        delta = self.DEFAULT_DELTA if delta is None else delta
        self._gains = _rise_gains("ERISE+", lambda1, lambda2, ks, beta, delta, self.scale, model.n)

    def law_gains(self) -> RiseGains:
        return self._gains

    def gains(self):
        g = self._gains
        return {"lambda1": g.lambda1, "lambda2": g.lambda2, "ks": g.ks1 - 1, "beta": g.beta, "delta": np.array([g.delta])}


class ERISEPlusBounded(ERISEPlus):
    """ERISE+b: the paper's ERISE+ with the gain of its δ term bounded, ``min(δ‖e‖², g_max)·e2`` in the integral.

    The paper's δ‖e‖² grows with the square of the tracking error: measured on scenario 2, the run
    diverges once δ·‖e‖²max reaches about 4.5e4 N·m/(rad·s) (before the feedback scale), the same at
    control periods of 0.2, 0.4 and 0.8 ms (docs/studies.md, ``tools/erise_delta_boundary.py``):
    the cubic term feeds itself once the error is large. Bounded at ``delta_gain_max``, it keeps its
    effect where the error is small and stops growing where it would run away. Where
    ``δ‖e‖² ≤ delta_gain_max`` the law is ERISE+ exactly (the same torques, tested).

    Args:
        model, lambda1, lambda2, ks, beta, delta, feedback_scale: As :class:`ERISEPlus`.
        delta_gain_max: ``g_max`` [N·m/(rad·s)], > 0; default 2e4, under half the measured boundary
            at the paper's gains (assumed: a gain margin of two; with δ = 1e12 it binds above ‖e‖ = 1.4e-4 rad).
    """

    name = "erise+b"
    law = CompiledLaw(erise_b_step, state_size=1, model_point=ModelPoint.MEASURED, state_per_joint=3)
    DEFAULT_DELTA_GAIN_MAX = 2e4

    def __init__(self, model: Dynamics, lambda1=150.0, lambda2=1.5, ks=21.0, beta=2.5, delta=None, feedback_scale=1.0,
                 delta_gain_max=None):
        super().__init__(model, lambda1, lambda2, ks, beta, delta, feedback_scale)
        cap = self.DEFAULT_DELTA_GAIN_MAX if delta_gain_max is None else delta_gain_max
        cap = float(gain("ERISE+b", "delta_gain_max", cap, n=1, allow_zero=False)[0])
        self._gains = BoundedRiseGains(*self._gains, cap)

    def gains(self):
        return {**super().gains(), "delta_gain_max": np.array([self._gains.delta_gain_max])}

