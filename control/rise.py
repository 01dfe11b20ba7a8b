"""RISE (eq. 8) and the paper's ERISE+ (eq. 11).

Both integrals are integrated at the control instants by the trapezoidal rule,
``ν_k = ν_{k−1} + (t_k − t_{k−1})·(f_k + f_{k−1})/2``, starting from ``ν(t0) = 0``; with
the ``−(Ks + I) e2(t0)`` term this makes the RISE feedback exactly zero at ``t0``.
Eq. 11 writes ``K_s(t0)`` in that term and ``K_s0`` in the integral; both are read as
the constant ``K_s`` (the gains are constant).
"""

from __future__ import annotations

import numpy as np

from t3kr_pin.dynamics import Dynamics

from t3kr_pin import _kernels

from .base import Controller, Measurement, ModelBasedController, Setpoint, gain

__all__ = ["RISE", "ERISEPlus"]


class _RiseFeedback:
    """The RISE feedback state: ``(Ks+I)(e2 − e2(t0)) + ∫[(Ks+I)Λ2 e2 + β sgn(e2) + δ‖e‖² e2]``."""

    def __init__(self, owner, lambda1, lambda2, ks, beta, delta):
        self.l1 = gain(owner, "lambda1", lambda1, allow_zero=False)
        self.l2 = gain(owner, "lambda2", lambda2)
        self.ks1 = gain(owner, "ks", ks) + 1.0
        self.beta = gain(owner, "beta", beta)
        self.delta = float(gain(owner, "delta", delta, n=1)[0])
        self.nu = np.zeros(4)

    def vector(self) -> np.ndarray:
        """``[Λ1, Λ2, Ks+1, β (4 each), δ]`` for the compiled loop."""
        return np.concatenate([self.l1, self.l2, self.ks1, self.beta, [self.delta]])

    def integrand(self, e, e2):
        f = self.ks1 * self.l2 * e2 + self.beta * np.sign(e2)
        if self.delta:
            f = f + self.delta * float(e @ e) * e2
        return f

    def reset(self, t0, e, e2):
        self.e2_0 = e2.copy()
        self.nu = np.zeros(4)
        self.t_prev = t0
        self.f_prev = self.integrand(e, e2)

    def __call__(self, t, e, e2):
        f = self.integrand(e, e2)
        self.nu = self.nu + 0.5 * (t - self.t_prev) * (f + self.f_prev)
        self.t_prev, self.f_prev = t, f
        return self.ks1 * (e2 - self.e2_0) + self.nu


class RISE(Controller):
    """Standard RISE (eq. 8), non-model-based; ``Γ(t0) = 0`` by construction.

    Args:
        lambda1: Λ1 [1/s] (> 0) in ``e2 = ė + Λ1 e``; default 674 (Table 2).
        lambda2: Λ2 [1/s]; default 7.2. ks: Ks [N·m·s/rad]; default 21. beta: β [N·m/s]; default 2.5.
        feedback_scale: Factor on the whole RISE torque (see :class:`~control.base.Controller`).
    """

    name = "rise"

    def __init__(self, lambda1=674.0, lambda2=7.2, ks=21.0, beta=2.5, feedback_scale=1.0):
        self._fb = _RiseFeedback("RISE", lambda1, lambda2, ks, beta, 0.0)
        self._set_scale("RISE", feedback_scale)

    def gains(self):
        fb = self._fb
        return {"lambda1": fb.l1, "lambda2": fb.l2, "ks": fb.ks1 - 1, "beta": fb.beta}

    def compiled(self):
        return _kernels.RISE, self._fb.vector(), self.scale

    def _errors(self, measurement, setpoint):
        e = setpoint.q - measurement.q
        return e, setpoint.qd - measurement.qd + self._fb.l1 * e

    def reset(self, t0, measurement, setpoint):
        self._fb.reset(t0, *self._errors(measurement, setpoint))

    def __call__(self, t, measurement, setpoint):
        return self.scale * self._fb(t, *self._errors(measurement, setpoint))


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
    #: δ tuned by the paper's step (v) on both paper scenarios with motor-side gains
    #: (t3kr_pin.experiments.tuning; `t3kr tune-delta` re-runs it): 1e12 admissible, 2e12
    #: admissible, 5e12 diverges at 9 G.
    DEFAULT_DELTA = 1e12

    def __init__(self, model: Dynamics, lambda1=150.0, lambda2=1.5, ks=21.0, beta=2.5, delta=None, feedback_scale=1.0):
        super().__init__(model)
        self._fb = _RiseFeedback("ERISE+", lambda1, lambda2, ks, beta, self.DEFAULT_DELTA if delta is None else delta)
        self._set_scale("ERISE+", feedback_scale)

    def gains(self):
        fb = self._fb
        return {"lambda1": fb.l1, "lambda2": fb.l2, "ks": fb.ks1 - 1, "beta": fb.beta, "delta": np.array([fb.delta])}

    def compiled(self):
        return _kernels.ERISE, self._fb.vector(), self.scale

    def _errors(self, measurement, setpoint):
        e = setpoint.q - measurement.q
        ed = setpoint.qd - measurement.qd
        return e, ed, ed + self._fb.l1 * e

    def compensation(self, measurement: Measurement, setpoint: Setpoint) -> np.ndarray:
        """The model-based term ``M(q)(q̈_d + Λ1 ė) + C(q, q̇)(q̇_d + Λ1 e) + G(q)`` [N·m]."""
        return self._compensation(measurement, setpoint, *self._errors(measurement, setpoint)[:2])

    def _compensation(self, measurement, setpoint, e, ed):
        M, C, G = self.model.terms(measurement.q, measurement.qd)
        l1 = self._fb.l1
        return M @ (setpoint.qdd + l1 * ed) + C @ (setpoint.qd + l1 * e) + G

    def reset(self, t0, measurement, setpoint):
        e, _, e2 = self._errors(measurement, setpoint)
        self._fb.reset(t0, e, e2)

    def __call__(self, t, measurement, setpoint):
        e, ed, e2 = self._errors(measurement, setpoint)
        return self._compensation(measurement, setpoint, e, ed) + self.scale * self._fb(t, e, e2)
