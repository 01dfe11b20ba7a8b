"""From sampled measurements to the identification data: zero-phase filtering, derivatives, decimation.

The positions come from the encoders, the torques from the drives (the command held over each
control period). Both are low-pass filtered forward and backward with the same Butterworth
filter (scipy's ``sosfiltfilt``: no phase lag), so that the linear model ``τ = W θ`` holds for the
filtered signals too (Gautier's parallel filtering); the rates and accelerations are central
differences of the filtered positions; the result is decimated, its ends (where the filter
starts) dropped.

A torque held from ``t_k`` to ``t_k + T`` acts, to first order, at ``t_k + T/2``: the torques are
shifted back half a period before filtering (``(τ_{k−1} + τ_k)/2`` at ``t_k``), which removes a
lag that would otherwise read as viscous friction and inertia errors.

The Coulomb friction's smooth sign ``tanh(q̇/v_s)`` steps at each velocity reversal: the torques'
step is low-passed by the filter, so the regressor's Coulomb column must be too. Given ``v_s``,
:func:`prepare` computes that column at the full rate from the filtered rate and filters it like
the torques (``Samples.coulomb``); evaluated on the decimated rate instead, it would stay sharp and
bias the Coulomb and viscous estimates against each other (measured: viscous +10 % at 40 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from t3kr_pin.errors import ParameterError

__all__ = ["Samples", "prepare"]


@dataclass(frozen=True)
class Samples:
    """Identification data on the decimated grid (SI units, joint side).

    Attributes:
        t: Times [s] (m,).
        q, qd, qdd: Positions [rad], rates [rad/s], accelerations [rad/s²] (m, n).
        tau: Torques [N·m] (m, n).
        payload: Carried mass [kg] (m,).
        coulomb: The Coulomb columns ``tanh(q̇/v_s)`` filtered like the torques (m, n), or ``None``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    payload: np.ndarray
    coulomb: np.ndarray | None = None

    def __len__(self) -> int:
        return self.t.size

    def joints(self) -> np.ndarray:
        """The joint of each row of the samples' stacked regressor (sample by sample)."""
        return np.tile(np.arange(self.q.shape[1]), self.t.size)


def prepare(t, q, tau, payload=None, cutoff: float = 40.0, decimation: int = 5, order: int = 4,
            trim: float = 0.1, held_torque: bool = True, coulomb_velocity_scale: float | None = None) -> Samples:
    """Filter, differentiate and decimate sampled positions and torques.

    Args:
        t: Uniform sample times [s] (N,).
        q: Measured positions [rad] (N, n).
        tau: Measured torques [N·m] (N, n).
        payload: Carried mass [kg] per sample (N,), default 0.
        cutoff: Butterworth cut-off [Hz], below the Nyquist frequency of the decimated rate.
        decimation: Keep one sample in ``decimation``.
        order: Butterworth order (applied twice: forward and backward).
        trim: Drop this long [s] at each end (the filter's start-up).
        held_torque: The torques are held over each period (zero-order hold): shift them half a period.
        coulomb_velocity_scale: ``v_s`` [rad/s] of the Coulomb columns to filter (see the module's docstring); ``None``: none.

    Raises:
        ParameterError: shapes that do not match, non-finite data, or a cut-off at or above the decimated Nyquist frequency.
    """
    t = np.asarray(t, dtype=float)
    q, tau = np.asarray(q, dtype=float), np.asarray(tau, dtype=float)
    if t.ndim != 1 or t.size < 10 or q.shape[0] != t.size or tau.shape != q.shape:
        raise ParameterError(f"prepare: t {t.shape}, q {q.shape}, tau {tau.shape}; expected (N,), (N, n), (N, n) with N >= 10")
    if not (np.isfinite(q).all() and np.isfinite(tau).all()):
        raise ParameterError("prepare: q or tau holds a NaN or an infinity")
    dt = float(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-12):
        raise ParameterError("prepare: t is not uniform")
    if not (isinstance(decimation, int) and decimation >= 1):
        raise ParameterError(f"prepare: decimation = {decimation!r}; expected an integer >= 1")
    nyquist = 0.5 / (dt * decimation)
    if not (0 < cutoff < nyquist):
        raise ParameterError(f"prepare: cutoff = {cutoff!r} Hz; expected 0 < cutoff < {nyquist:g} Hz (the decimated Nyquist frequency)")
    pay = np.zeros(t.size) if payload is None else np.broadcast_to(np.asarray(payload, dtype=float), (t.size,))
    if held_torque:
        tau = np.vstack([tau[:1], 0.5 * (tau[:-1] + tau[1:])])
    sos = scipy.signal.butter(order, cutoff, fs=1.0 / dt, output="sos")
    qf = scipy.signal.sosfiltfilt(sos, q, axis=0)
    tf = scipy.signal.sosfiltfilt(sos, tau, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    skip = int(np.ceil(trim / dt))
    keep = np.arange(skip, t.size - skip, decimation)
    if keep.size < 10:
        raise ParameterError(f"prepare: {t.size} samples leave {keep.size} after trimming {trim} s and decimating by {decimation}")
    coulomb = None
    if coulomb_velocity_scale is not None:
        if not (np.isfinite(coulomb_velocity_scale) and coulomb_velocity_scale > 0):
            raise ParameterError(f"prepare: coulomb_velocity_scale = {coulomb_velocity_scale!r} rad/s; expected a finite value > 0")
        coulomb = scipy.signal.sosfiltfilt(sos, np.tanh(qd / coulomb_velocity_scale), axis=0)[keep]
    return Samples(t[keep], qf[keep], qd[keep], qdd[keep], tf[keep], pay[keep].copy(), coulomb)
