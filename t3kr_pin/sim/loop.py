"""The closed loop: controller at a fixed rate with zero-order hold, plant integrated between samples."""

from __future__ import annotations

import copy

import numpy as np

from ..errors import SimulationError, T3KRError
from ..params import PlantParams, T3KRParams
from ..signals import Measurement, Setpoint
from .plant import Plant
from .result import SimResult
from .sensors import VelocityEstimator

__all__ = ["simulate"]


def simulate(
    reference,
    controller,
    params: T3KRParams | None = None,
    plant: PlantParams | None = None,
    model="exact",
    seed: int = 0,
    inform_payload: bool = False,
    max_error: float = 0.2,
    progress: bool = False,
) -> SimResult:
    """Run ``controller`` on the simulated T3KR along ``reference``; a pure function of its inputs.

    Args:
        reference: Joint reference sampled at the control period (duck-typed: ``t``, ``q``,
            ``qd``, ``qdd``, ``X``, ``payload``, ``events``; e.g. a
            :class:`trajectories.JointReference`). The robot starts at rest on its first sample.
        controller: Any object with ``reset(t0, measurement, setpoint)`` and
            ``__call__(t, measurement, setpoint) -> τ`` [N·m, joint side] (e.g. from
            :mod:`control`); it is deep-copied, the caller's object is left untouched.
        params: The true robot (default :class:`T3KRParams`).
        plant: Perturbations and timing (default :class:`PlantParams`); the reference's
            sampling period must equal ``plant.control_period``.
        model: Plant model, ``"exact"`` or ``"codourey"`` (or a Dynamics instance).
        seed: Seed of the measurement noise.
        inform_payload: Tell the controller the carried payload at pick/release (the paper
            does not: default False).
        max_error: Joint tracking error [rad] beyond which the run is declared diverged.
        progress: Show a progress bar (tqdm).

    Returns:
        A :class:`SimResult`; its metrics use the plant's true state, never the measurement.

    Raises:
        SimulationError: the run diverged (non-finite torque, error above ``max_error``,
            the mechanism left its assembly); the message says when and why.
    """
    params = params or T3KRParams()
    plant_p = plant or PlantParams()
    Tc = plant_p.control_period
    t = np.asarray(reference.t, dtype=float)
    n = t.size
    if n < 2 or abs((t[1] - t[0]) - Tc) > 1e-9 * Tc:
        raise SimulationError(
            f"reference sampled every {t[1] - t[0] if n > 1 else float('nan'):.6g} s; expected the control period {Tc} s"
        )
    qref, qdref, qddref = (np.asarray(a, dtype=float) for a in (reference.q, reference.qd, reference.qdd))
    Xref = np.asarray(reference.X, dtype=float)
    pay = np.asarray(reference.payload, dtype=float)
    robot = Plant(params, plant_p, model)
    ctrl = copy.deepcopy(controller)
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, plant_p.noise_std, (n, 4)) if plant_p.noise_std > 0 else np.zeros((n, 4))
    est = VelocityEstimator(Tc, plant_p.velocity_filter_cutoff or None)

    rec = {k: np.empty((n, 4)) for k in ("q", "qd", "q_meas", "qd_est", "X", "tau_cmd", "tau")}
    saturated = np.zeros((n, 4), dtype=bool)
    q, qd = qref[0].copy(), qdref[0].copy()
    X = robot.pose(q, X0=Xref[0])
    releases = []
    ctrl_payload = 0.0
    steps = range(n)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc=f"simulate {getattr(ctrl, 'name', '')}", unit="step", leave=False)
    kin = robot.kinematics
    step = robot.step
    sub = plant_p.substeps
    for k in steps:
        q_meas = q + noise[k]
        if k == 0:
            est.reset(q_meas, qd)
            v = est.v
        else:
            v = est(q_meas)
        meas = Measurement(q_meas, v)
        sp = Setpoint(qref[k], qdref[k], qddref[k])
        try:
            if k == 0:
                ctrl.reset(t[0], meas, sp)
            if inform_payload and pay[k] != ctrl_payload:
                ctrl.set_payload(float(pay[k]))
                ctrl_payload = float(pay[k])
            tau_cmd = np.asarray(ctrl(t[k], meas, sp), dtype=float)
        except T3KRError as err:
            raise SimulationError(f"t = {t[k]:.4f} s: the controller failed: {err}", time=float(t[k])) from None
        if not np.all(np.isfinite(tau_cmd)):
            raise SimulationError(f"t = {t[k]:.4f} s: the controller returned a non-finite torque {tau_cmd}", time=float(t[k]))
        tau, sat = robot.saturate(tau_cmd)
        saturated[k] = sat
        rec["q"][k], rec["qd"][k], rec["q_meas"][k], rec["qd_est"][k] = q, qd, q_meas, v
        rec["X"][k], rec["tau_cmd"][k], rec["tau"][k] = X, tau_cmd, tau
        if k > 0 and pay[k - 1] > 0 and pay[k] == 0:
            releases.append({"time": float(t[k]), "k": k, "mass": float(pay[k - 1])})
        err = np.abs(qref[k] - q).max()
        if not err <= max_error:
            raise SimulationError(
                f"t = {t[k]:.4f} s: joint tracking error {err:.4g} rad exceeds max_error = {max_error} rad "
                f"(controller {getattr(ctrl, 'name', type(ctrl).__name__)}): the loop diverged",
                time=float(t[k]),
            )
        if k + 1 < n:
            q, qd, X, ok = step(q, qd, X, tau, pay[k], Tc, sub)
            if not ok or not np.all(np.isfinite(qd)):
                raise SimulationError(
                    f"t = {t[k]:.4f} s: the plant left its assembly (forward kinematics failed at q = {q})",
                    time=float(t[k]),
                )
    # true TCP velocity Ẋ = J(q) q̇, for all samples at once
    J = kin.jacobian(rec["q"], rec["X"])
    Xd_all = np.einsum("nij,nj->ni", J, rec["qd"])
    for i, r in enumerate(releases):
        k = r.pop("k")
        r.update(index=i, X=rec["X"][k].copy(), Xd=Xd_all[k].copy())
    return SimResult(
        t=t,
        q=rec["q"],
        qd=rec["qd"],
        q_meas=rec["q_meas"],
        qd_est=rec["qd_est"],
        q_d=qref,
        X=rec["X"],
        X_d=Xref,
        Xd=Xd_all,
        tau_cmd=rec["tau_cmd"],
        tau=rec["tau"],
        payload=pay.copy(),
        saturated=saturated,
        gear_ratio=params.gear_ratio,
        controller=getattr(ctrl, "name", type(ctrl).__name__),
        plant_model=robot.model_name,
        releases=releases,
    )
