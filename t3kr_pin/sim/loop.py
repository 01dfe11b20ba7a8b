"""The closed loop: controller at a fixed rate with zero-order hold, plant integrated between samples."""

from __future__ import annotations

import copy

import numpy as np

from .. import _kernels
from ..dynamics import ClosedFormDynamics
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
    compiled: bool = True,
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
        progress: Show a progress bar (tqdm; the Python loop only).
        compiled: Run the whole loop compiled when the controller describes itself
            (``controller.compiled()``), its model (if any) is a closed-form one of the same
            robot, and the plant is ``"exact"`` or ``"codourey"``; otherwise, or with
            ``False``, the Python loop runs. Both compute the same run (tested to 1e-9).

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

    q, qd = qref[0].copy(), qdref[0].copy()
    X = robot.pose(q, X0=Xref[0])
    fast = _compiled_inputs(ctrl, robot, pay, inform_payload) if compiled else None
    if fast is not None:
        rec, saturated = _run_compiled(fast, t, qref, qdref, qddref, Xref, noise, robot, plant_p, pay, max_error, q, qd, X, ctrl)
    else:
        rec, saturated = _run_python(
            t, qref, qdref, qddref, Xref, noise, robot, plant_p, pay, max_error, q, qd, X, ctrl, inform_payload, progress
        )
    releases = [
        {"time": float(t[k]), "k": k, "mass": float(pay[k - 1])} for k in range(1, n) if pay[k - 1] > 0 and pay[k] == 0
    ]
    kin = robot.kinematics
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
        controller=_name(ctrl),
        plant_model=robot.model_name,
        releases=releases,
    )


def _name(ctrl) -> str:
    return getattr(ctrl, "name", type(ctrl).__name__)


def _run_python(t, qref, qdref, qddref, Xref, noise, robot, plant_p, pay, max_error, q, qd, X, ctrl, inform_payload, progress):
    n, Tc = t.size, plant_p.control_period
    est = VelocityEstimator(Tc, plant_p.velocity_filter_cutoff or None)
    rec = {k: np.empty((n, 4)) for k in ("q", "qd", "q_meas", "qd_est", "X", "tau_cmd", "tau")}
    saturated = np.zeros((n, 4), dtype=bool)
    ctrl_payload = 0.0
    steps = range(n)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc=f"simulate {_name(ctrl)}", unit="step", leave=False)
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
        err = np.abs(qref[k] - q).max()
        if not err <= max_error:
            raise SimulationError(
                f"t = {t[k]:.4f} s: joint tracking error {err:.4g} rad exceeds max_error = {max_error} rad "
                f"(controller {_name(ctrl)}): the loop diverged",
                time=float(t[k]),
            )
        if k + 1 < n:
            q, qd, X, ok = step(q, qd, X, tau, pay[k], Tc, sub)
            if not ok or not np.all(np.isfinite(qd)):
                raise SimulationError(
                    f"t = {t[k]:.4f} s: the plant left its assembly (forward kinematics failed at q = {q})",
                    time=float(t[k]),
                )
    return rec, saturated


def _compiled_inputs(ctrl, robot, pay, inform_payload):
    """The compiled loop's controller data, or ``None`` when the Python loop must run."""
    spec = getattr(ctrl, "compiled", lambda: None)()
    if spec is None or robot.dyn_vector is None:
        return None
    kind, gains, scale = spec
    model = getattr(ctrl, "model", None)
    values = np.unique(pay)
    if model is None:
        table, idx = np.zeros((1, 9)), np.zeros(pay.size, dtype=np.int64)
    else:
        if not isinstance(model, ClosedFormDynamics) or not np.array_equal(model.kin.geo, robot.geo):
            return None
        if inform_payload:
            table = np.array([model.with_payload(float(m)).dyn for m in values])
            idx = np.searchsorted(values, pay)
        else:
            table, idx = model.dyn[None, :], np.zeros(pay.size, dtype=np.int64)
    return int(kind), np.asarray(gains, dtype=float), float(scale), table, idx


def _run_compiled(fast, t, qref, qdref, qddref, Xref, noise, robot, plant_p, pay, max_error, q, qd, X, ctrl):
    kind, gains, scale, ctrl_table, ctrl_idx = fast
    values = np.unique(pay)
    plant_table = np.array([robot.dyn_vector(float(m)) for m in values])
    plant_idx = np.searchsorted(values, pay)
    Tc = plant_p.control_period
    fc = plant_p.velocity_filter_cutoff
    filt = 0.0 if not fc else 1.0 - np.exp(-2.0 * np.pi * fc * Tc)
    out = _kernels.closed_loop(
        t, qref, qdref, qddref, Xref, noise, plant_p.substeps, robot.geo, plant_table, plant_idx, robot.fric,
        robot.gear, robot.limit, kind, gains, scale, ctrl_table, ctrl_idx, filt, max_error, q, qd, X,
    )
    rq, rqd, rqm, rv, rX, rtc, rta, sat, status, k = out
    if status:
        tk = float(t[k])
        if status == 1:
            raise SimulationError(f"t = {tk:.4f} s: the controller returned a non-finite torque {rtc[k]}", time=tk)
        if status == 2:
            err = np.abs(qref[k] - rq[k]).max()
            raise SimulationError(
                f"t = {tk:.4f} s: joint tracking error {err:.4g} rad exceeds max_error = {max_error} rad "
                f"(controller {_name(ctrl)}): the loop diverged",
                time=tk,
            )
        if status == 4:
            raise SimulationError(
                f"t = {tk:.4f} s: the controller failed: its model's forward kinematics did not converge at the "
                f"measured q = {rqm[k]}",
                time=tk,
            )
        raise SimulationError(f"t = {tk:.4f} s: the plant left its assembly (forward kinematics failed at q = {rq[k]})", time=tk)
    rec = {"q": rq, "qd": rqd, "q_meas": rqm, "qd_est": rv, "X": rX, "tau_cmd": rtc, "tau": rta}
    return rec, sat
