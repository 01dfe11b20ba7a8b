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

from t3kr_pin.control.base import (
    FEEDBACK_SCALE,
    CompiledLaw,
    GainSpec,
    LawController,
    ModelBasedController,
    ModelPoint,
    dof_count,
    resolve_gains,
)
from t3kr_pin.interfaces import Dynamics

__all__ = [
    "RISE", "ERISEPlus", "ERISEPlusBounded", "RiseGains", "BoundedRiseGains", "DELTA", "DELTA_GAIN_MAX", "rise_step", "erise_step",
    "erise_b_step",
]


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


def _rise_gains(g: dict) -> RiseGains:
    """The law's record of resolved gains ``g`` (RISE has no δ: 0)."""
    return RiseGains(g["lambda1"], g["lambda2"], g["ks"] + 1.0, g["beta"], g.get("delta", 0.0), g["feedback_scale"])


def _rise_specs(lambda1: float, lambda2: float) -> tuple[GainSpec, ...]:
    """RISE's four gains with Table 2's Λ1, Λ2 of a law (Ks 21 and β 2.5 are common to both)."""
    return (
        GainSpec.around("lambda1", "1/s", lambda1, table2=lambda1, positive=True, doc="Λ1 in e2 = ė + Λ1 e"),
        GainSpec.around("lambda2", "1/s", lambda2, table2=lambda2, doc="Λ2, the integral's gain on e2"),
        GainSpec.around("ks", "N·m·s/rad", 21.0, table2=21.0, doc="Ks; the law uses Ks + 1"),
        GainSpec.around("beta", "N·m/s", 2.5, table2=2.5, doc="β, the sign term's gain"),
    )


#: ERISE+'s δ [N·m/(rad³·s)]: tuned by the paper's step (v) on both paper scenarios with motor-side gains
#: (t3kr_pin.experiments.delta_rule; `t3kr tune-delta` re-runs it): 1e12 admissible, 2e12 admissible, 5e12
#: diverges at 9 G. The paper gives no value. Searched over 1e9..1e14 (five decades: the ÷10..×10 rule of
#: the other gains would not reach the divergence the tuner must learn to avoid).
DELTA = GainSpec("delta", "N·m/(rad³·s)", 1e12, (1e9, 1e14), per_joint=False,
                 doc="δ of the ‖e‖² e2 term; assumed: the paper's tuning step (v), see t3kr_pin.experiments.delta_rule")


class RISE(LawController):
    """Standard RISE (eq. 8), non-model-based; ``Γ(t0) = 0`` by construction.

    Args:
        lambda1: Λ1 [1/s] (> 0) in ``e2 = ė + Λ1 e``; ``None``: 674 (Table 2, as every ``None`` below).
        lambda2: Λ2 [1/s]; 7.2. ks: Ks [N·m·s/rad]; 21. beta: β [N·m/s]; 2.5.
        feedback_scale: Factor on the whole RISE torque (see :class:`~t3kr_pin.control.base.Controller`).
        dof: Number of actuated joints (required: the law has no model to take it from; a robot's or
            a loaded chain's ``n``).
    """

    name = "rise"
    law = CompiledLaw(rise_step, state_size=1, state_per_joint=3)
    GAINS = (*_rise_specs(674.0, 7.2), FEEDBACK_SCALE)

    @classmethod
    def scaled_gains(cls, inertia: float, bandwidth: float) -> dict:
        """RISE as a critically damped PD of a joint of ``inertia`` m [kg·m²] at ``bandwidth`` ω [rad/s]:
        ``Λ1 = ω``, ``Ks = 0`` and ``feedback_scale = 2 m ω`` (so ``(Ks + 1)·scale·e2 = 2 m ω ė + 2 m ω² e``),
        ``Λ2 = ω / 20`` (the integral twenty times slower), ``β = 0.01`` N·m/s before the scale. Assumed: the rule
        ``tools/check_collection.py`` measured on the collection's robots (ω = 100 rad/s there)."""
        return {"lambda1": bandwidth, "lambda2": bandwidth / 20.0, "ks": 0.0, "beta": 0.01, "feedback_scale": 2.0 * inertia * bandwidth}

    def __init__(self, lambda1=None, lambda2=None, ks=None, beta=None, feedback_scale=None, *, dof):
        given = dict(lambda1=lambda1, lambda2=lambda2, ks=ks, beta=beta, feedback_scale=feedback_scale)
        self._gains = _rise_gains(resolve_gains("RISE", self.GAINS, given, dof_count("RISE", dof)))
        self.scale = self._gains.scale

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
        model: Dynamics model, evaluated at the measured state; it gives the joint count.
        lambda1: Λ1 [1/s]; ``None``: 150 (Table 2, as every ``None`` below). lambda2: Λ2 [1/s]; 1.5.
        ks: Ks [N·m·s/rad]; 21. beta: β [N·m/s]; 2.5.
        delta: δ [N·m/(rad³·s)]; the paper gives no value: ``None`` is the one tuned by its
            procedure (step v), see :data:`DELTA`.
        feedback_scale: Factor on the RISE and δ terms (the compensation is joint side already).
    """

    name = "erise+"
    law = CompiledLaw(erise_step, state_size=1, model_point=ModelPoint.MEASURED, state_per_joint=3)
    GAINS = (*_rise_specs(150.0, 1.5), DELTA, FEEDBACK_SCALE)
    #: δ's default (:data:`DELTA`), kept by name for the code that reads it.
    DEFAULT_DELTA = DELTA.default

    _OWNER = "ERISE+"

    @classmethod
    def scaled_gains(cls, inertia: float, bandwidth: float) -> dict:
        """:meth:`RISE.scaled_gains` and ``δ = 0``: the paper's δ was tuned on the T3KR and would not carry over."""
        return {**RISE.scaled_gains(inertia, bandwidth), "delta": 0.0}

    def __init__(self, model: Dynamics, lambda1=None, lambda2=None, ks=None, beta=None, delta=None, feedback_scale=None):
        super().__init__(model)
        self._resolve(dict(lambda1=lambda1, lambda2=lambda2, ks=ks, beta=beta, delta=delta, feedback_scale=feedback_scale))

    def _resolve(self, given: dict) -> dict:
        g = resolve_gains(self._OWNER, self.GAINS, given, self.model.n)
        self._gains = _rise_gains(g)
        self.scale = self._gains.scale
        return g

    def law_gains(self) -> RiseGains:
        return self._gains

    def gains(self):
        g = self._gains
        return {"lambda1": g.lambda1, "lambda2": g.lambda2, "ks": g.ks1 - 1, "beta": g.beta, "delta": np.array([g.delta])}


#: ERISE+b's bound on the δ term's gain [N·m/(rad·s)]: under half the divergence boundary measured at the
#: paper's gains (assumed: a gain margin of two; with δ = 1e12 it binds above ‖e‖ = 1.4e-4 rad). Not tuned.
DELTA_GAIN_MAX = GainSpec("delta_gain_max", "N·m/(rad·s)", 2e4, None, positive=True, per_joint=False,
                          doc="bound g_max on δ‖e‖²; assumed: half the measured boundary 4.5e4 (docs/studies.md)")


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
        delta_gain_max: ``g_max`` [N·m/(rad·s)], > 0; ``None``: 2e4 (:data:`DELTA_GAIN_MAX`).
    """

    name = "erise+b"
    law = CompiledLaw(erise_b_step, state_size=1, model_point=ModelPoint.MEASURED, state_per_joint=3)
    GAINS = (*ERISEPlus.GAINS, DELTA_GAIN_MAX)
    DEFAULT_DELTA_GAIN_MAX = DELTA_GAIN_MAX.default

    _OWNER = "ERISE+b"

    def __init__(self, model: Dynamics, lambda1=None, lambda2=None, ks=None, beta=None, delta=None, feedback_scale=None,
                 delta_gain_max=None):
        ModelBasedController.__init__(self, model)
        g = self._resolve(dict(lambda1=lambda1, lambda2=lambda2, ks=ks, beta=beta, delta=delta, feedback_scale=feedback_scale,
                               delta_gain_max=delta_gain_max))
        self._gains = BoundedRiseGains(*self._gains, g["delta_gain_max"])

    def gains(self):
        return {**super().gains(), "delta_gain_max": np.array([self._gains.delta_gain_max])}

