"""Compiled kernels of the simulation layer: sensors, saturation, friction, integrator, plant and loop.

Each piece of the plant and sensor chain is defined once, here, and used by both loops of
:func:`t3kr_pin.sim.simulate`: the Python loop calls these kernels one by one (and, for a
plant integrated in Python, the same RK4 source through :func:`rk4_python`); the compiled
loop calls them inside one compiled function.

The compiled loop is *specialised per control law*: :func:`closed_loop_for` makes a copy of
:func:`_closed_loop` whose globals ``LAW`` (the law's compiled step, see
:class:`t3kr_pin.signals.CompiledLaw`) and ``MODEL_POINT`` are frozen, so each law
compiles only its own branch, and the copy is cached on disk under a name that hashes
the law's code and the kernels' sources (numba alone would not notice a change in a
callee defined in another file). Nothing here imports the controllers.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import types
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from t3kr_pin.chain.kernels import ChainData, chain_accel, chain_close, chain_point, chain_terms, new_work
from t3kr_pin.errors import ParameterError
from t3kr_pin.jit import FASTMATH as _FM
from t3kr_pin.jit import CompileMarker, sources_digest
from t3kr_pin.signals import ModelPoint, is_compiled
from t3kr_pin.t3kr.dynamics_kernels import MassModel, mass_bias, model_work, terms
from t3kr_pin.t3kr.kinematics_kernels import Geometry, fk
from t3kr_pin.t3kr.linalg4 import solve4

__all__ = [
    "Friction",
    "PlantModel",
    "PlantContext",
    "ChainPlant",
    "ChainContext",
    "ControllerModel",
    "chain_advance",
    "PLANT_KINDS",
    "Records",
    "records",
    "plant_context",
    "friction_torque",
    "velocity_reset",
    "velocity_update",
    "saturate",
    "rk4",
    "rk4_python",
    "plant_accel",
    "solve_pose",
    "plant_step",
    "advance",
    "closed_loop_for",
    "closed_loop_python",
    "law_fingerprint",
    "is_compiled",
    "Status",
    "kernels_cached",
    "mark_kernels_cached",
    "COMPILE_ESTIMATE_S",
]


class Status(IntEnum):
    """Why a loop stopped (the compiled loop returns these codes; the Python loop uses them too)."""

    OK = 0
    NONFINITE_TORQUE = 1
    ERROR_TOO_LARGE = 2
    PLANT_ASSEMBLY = 3
    CONTROLLER_MODEL = 4


class Friction(NamedTuple):
    """Joint-side friction ``τ_f = coulomb·tanh(q̇/velocity_scale) + viscous·q̇``.

    Attributes:
        coulomb: [N·m]. viscous: [N·m·s/rad]. velocity_scale: [rad/s] of the smooth sign.
    """

    coulomb: float
    viscous: float
    velocity_scale: float


class PlantModel(NamedTuple):
    """A closed-form plant: geometry, mass constants and friction."""

    geometry: Geometry
    mass: MassModel
    friction: Friction


class PlantContext(NamedTuple):
    """The closed-form plant's integration state (explicit: nothing is kept between runs).

    Attributes:
        model: The :class:`PlantModel`.
        payload: (1,) carried mass [kg].
        X: (4,) pose [m, rad] solved at ``q_prev``; q_prev: (4,) the angles of the last pose solve.
        M, h, f: (4, 4), (4,), (4,) scratch.
        ok: (1,) 1.0 while ``X``/``q_prev`` hold a solved pose.

    The plant's dynamics scratch (a :class:`~t3kr_pin.t3kr.dynamics_kernels.ModelWork`, whose
    ``kin.J`` is the Jacobian at ``q_prev`` after a solve) travels beside it as its own argument.
    """

    model: PlantModel
    payload: np.ndarray
    X: np.ndarray
    q_prev: np.ndarray
    M: np.ndarray
    h: np.ndarray
    f: np.ndarray
    ok: np.ndarray


class ChainPlant(NamedTuple):
    """A loaded chain as a plant: its compiled dynamics (:class:`~t3kr_pin.chain.kernels.ChainData`) and friction."""

    data: ChainData
    friction: Friction


class ChainContext(NamedTuple):
    """A chain plant's integration state: the :class:`ChainPlant` and the carried mass ``payload`` (1,) [kg].

    Its closure, warm start and scratch (a :class:`~t3kr_pin.chain.kernels.ChainWork`) travel beside it.
    """

    model: ChainPlant
    payload: np.ndarray


class ControllerModel(NamedTuple):
    """The T3KR closed-form model a controller evaluates in the compiled loop: geometry and mass constants."""

    geometry: Geometry
    mass: MassModel


class CtrlPoint(NamedTuple):
    """Where a T3KR controller model is evaluated from: its scratch and its pose warm start ``X`` (4,) [m, rad]."""

    work: object
    X: np.ndarray


class Records(NamedTuple):
    """The loop's records, one row per control sample (see :class:`t3kr_pin.sim.SimResult`)."""

    q: np.ndarray
    qd: np.ndarray
    q_meas: np.ndarray
    qd_est: np.ndarray
    X: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray


def records(n: int, dof: int = 4, nx: int = 4) -> Records:
    """Empty records for ``n`` samples of ``dof`` joints and an ``nx``-wide pose."""
    z = [np.zeros((n, dof)) for _ in range(6)]
    return Records(*z[:4], np.zeros((n, nx)), *z[4:], np.zeros((n, dof), dtype=np.bool_))


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def plant_context(model, q, X, payload):
    """A :class:`PlantContext` whose pose ``X`` [m, rad] is already solved for ``q`` [rad]."""
    return PlantContext(
        model, np.array([payload]), X.copy(), q.copy(), np.zeros((4, 4)), np.zeros(4), np.zeros(4), np.array([1.0]),
    )


# ---- sensors and actuators ---------------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def friction_torque(qd, fr):
    """Friction torque [N·m] of one joint at rate ``qd`` [rad/s] (:class:`Friction`)."""
    return fr.coulomb * math.tanh(qd / fr.velocity_scale) + fr.viscous * qd


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def velocity_reset(q_meas, v0, T, hist, v):
    """Start the three-point difference from measured angles [rad] and a known rate ``v0`` [rad/s].

    ``hist`` (2, n) holds the two previous measurements (extrapolated backwards here).
    """
    for j in range(q_meas.size):
        hist[0, j] = q_meas[j]
        hist[1, j] = q_meas[j] - T * v0[j]
        v[j] = v0[j]


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def velocity_update(q_meas, T, filt, hist, v):
    """``v ← (3 q_k − 4 q_{k−1} + q_{k−2}) / (2T)``, through ``v ← v + filt·(raw − v)`` if ``filt`` > 0.

    Exact for quadratic motion (error ``O(T² q⃛)``); noise gain ``√26/2 ≈ 2.55 σ/T``.
    ``filt = 1 − exp(−2π f_c T)`` for a first-order filter at ``f_c`` [Hz] (lag ≈ 1/(2π f_c)).
    """
    for j in range(q_meas.size):
        raw = (3.0 * q_meas[j] - 4.0 * hist[0, j] + hist[1, j]) / (2.0 * T)
        hist[1, j] = hist[0, j]
        hist[0, j] = q_meas[j]
        v[j] = raw if filt == 0.0 else v[j] + filt * (raw - v[j])


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def saturate(tau_cmd, limit, tau, sat):
    """Applied joint torque ``tau`` = ``tau_cmd`` clipped at ±``limit`` [N·m]; ``sat`` marks the clipped joints."""
    for j in range(tau_cmd.size):
        if abs(tau_cmd[j]) > limit:
            sat[j] = True
            tau[j] = limit if tau_cmd[j] > 0 else -limit
        else:
            sat[j] = False
            tau[j] = tau_cmd[j]


# ---- integrator --------------------------------------------------------------------------------
ACCEL = None  # frozen per specialisation: the plant's right-hand side


def _rk4(ctx, mw, q, qd, tau, h, work, q_out, qd_out):
    """One classical RK4 step of size ``h`` [s] under a held joint torque ``tau`` [N·m].

    ``ACCEL(ctx, mw, q, qd, tau, a) -> bool`` writes the joint acceleration into ``a`` (``mw``:
    the right-hand side's own scratch); ``work``
    is (6, n) scratch; ``q_out``, ``qd_out`` may be ``q``, ``qd`` themselves. Returns False
    when an evaluation failed. :data:`rk4` is this source compiled with the closed-form plant's
    :func:`plant_accel`; :func:`rk4_python` runs it in Python with another right-hand side.
    """
    qs, vs = work[4], work[5]
    m = q.size
    for j in range(m):
        qs[j] = q[j]
        vs[j] = qd[j]
    # stage i (0-based) at q + c_i h q̇ + d_i h² a_{i-2}, q̇ + c_i h a_{i-1}: c = (0, ½, ½, 1), d = (0, 0, ¼, ½);
    # one call site of ACCEL, so that it is inlined once
    for i in range(4):
        if i > 0:
            c = 1.0 if i == 3 else 0.5
            d = 0.0 if i == 1 else 0.5 * c
            prev = work[i - 1]
            for j in range(m):
                qs[j] = q[j] + c * h * qd[j] + d * h * h * (work[i - 2, j] if i > 1 else 0.0)
                vs[j] = qd[j] + c * h * prev[j]
        if not ACCEL(ctx, mw, qs, vs, tau, work[i]):
            return False
    a1, a2, a3, a4 = work[0], work[1], work[2], work[3]
    for j in range(m):
        q_out[j] = q[j] + h * (qd[j] + h / 6.0 * (a1[j] + a2[j] + a3[j]))
        qd_out[j] = qd[j] + h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])
    return True


def rk4_python(accel):
    """:func:`_rk4`'s source as a Python function with the right-hand side ``accel`` (a plant evaluated in Python)."""
    glb = dict(_rk4.__globals__)
    glb["ACCEL"] = accel
    return types.FunctionType(_rk4.__code__, glb, "rk4_python")


# ---- the closed-form plant ---------------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def _pose_newton(ctx, mw, q):
    """Forward kinematics at ``q`` into ``ctx.X`` from the predictor ``X + J (q − q_prev)``."""
    X, qp = ctx.X, ctx.q_prev
    kw = mw.kin
    guess = ctx.f
    if ctx.ok[0] == 1.0:
        J = kw.J
        for r in range(4):
            guess[r] = X[r] + J[r, 0] * (q[0] - qp[0]) + J[r, 1] * (q[1] - qp[1]) + J[r, 2] * (q[2] - qp[2]) + (
                J[r, 3] * (q[3] - qp[3])
            )
    else:
        for r in range(4):
            guess[r] = X[r]
    if fk(q, guess, ctx.model.geometry, X, kw) < 0:
        ctx.ok[0] = 0.0
        return False
    for j in range(4):
        qp[j] = q[j]
    ctx.ok[0] = 1.0
    return True


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def solve_pose(ctx, mw, q):
    """Solve the plant's pose at ``q`` into ``ctx.X``, warm-started by ``X + J (q − q_prev)``.

    A no-op when ``q`` equals ``q_prev`` (the pose is known). Returns False if forward
    kinematics failed (the mechanism left its assembly).
    """
    qp = ctx.q_prev
    if ctx.ok[0] == 1.0 and q[0] == qp[0] and q[1] == qp[1] and q[2] == qp[2] and q[3] == qp[3]:
        return True
    return _pose_newton(ctx, mw, q)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def plant_accel(ctx, mw, q, qd, tau, a):
    """Joint acceleration [rad/s²] of the closed-form plant under ``tau`` minus friction (``mw``: its scratch)."""
    if not solve_pose(ctx, mw, q):
        return False
    m = ctx.model
    if not mass_bias(q, qd, ctx.X, m.geometry, m.mass, ctx.payload[0], mw, ctx.M, ctx.h):
        ctx.ok[0] = 0.0
        return False
    f = ctx.f
    for j in range(4):
        f[j] = tau[j] - ctx.h[j] - friction_torque(qd[j], m.friction)
    return solve4(ctx.M, f, a, mw.kin.lin)


def _plant_step(ctx, mw, q, qd, tau, h, n, work, q_out, qd_out):
    """``n`` RK4 steps of ``h`` [s] of the closed-form plant; ``ctx.X`` ends solved at ``q_out``."""
    for j in range(4):
        q_out[j] = q[j]
        qd_out[j] = qd[j]
    for _ in range(n):  # rk4 may write its result over its input
        if not rk4(ctx, mw, q_out, qd_out, tau, h, work, q_out, qd_out):
            return False
    return solve_pose(ctx, mw, q_out)


# ---- the chain plant -------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def chain_solve(ctx, w, q):
    """Close the chain plant's loops at ``q`` [rad] (warm-started); False if it left its assembly."""
    return chain_close(ctx.model.data, w, q)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def chain_plant_accel(ctx, w, q, qd, tau, a):
    """Joint acceleration [rad/s²] of the chain plant under ``tau`` minus friction (``w``: its scratch)."""
    f = w.vn[0]
    fr = ctx.model.friction
    for j in range(q.size):
        f[j] = tau[j] - friction_torque(qd[j], fr)
    return chain_accel(ctx.model.data, w, q, qd, f, ctx.payload[0], a)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def chain_output(ctx, w, out):
    """The chain plant's recorded pose: its payload frame's position [m] (base frame)."""
    chain_point(ctx.model.data, w, out)


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def chain_begin(model, q0, P0, payload):
    """``(context, work)`` of a chain plant at ``q0`` [rad] whose closed tree configuration ``P0`` is known."""
    return ChainContext(model, np.array([payload])), new_work(model.data, P0, q0, 1.0)


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def chain_ctrl_begin(cmodel, q0, P0):
    """A chain controller model's work, warm-started at the closed configuration ``P0`` of ``q0``."""
    return new_work(cmodel, P0, q0, 1.0)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def chain_ctrl_terms(cmodel, w, q, qd, payload, M, C, G):
    """``M, C, G`` of a chain controller model (:func:`~t3kr_pin.chain.kernels.chain_terms`)."""
    return chain_terms(cmodel, w, q, qd, payload, M, C, G)


# ---- the closed-form plant's hooks -------------------------------------------------------------
@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def t3kr_begin(model, q0, P0, payload):
    """``(context, work)`` of the closed-form plant at ``q0`` [rad] with its pose ``P0`` [m, rad] solved."""
    return plant_context(model, q0, P0, payload), model_work()


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def t3kr_output(ctx, mw, out):
    """The closed-form plant's recorded pose: the TCP pose ``X`` [m, rad]."""
    for j in range(4):
        out[j] = ctx.X[j]


@njit(cache=True, error_model="numpy", fastmath=_FM, no_cpython_wrapper=True)
def t3kr_ctrl_begin(cmodel, q0, P0):
    """A T3KR controller model's scratch and pose warm start ``P0`` [m, rad]."""
    return CtrlPoint(model_work(), P0.copy())


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def t3kr_ctrl_terms(cmodel, cm, q, qd, payload, M, C, G):
    """``M, C, G`` of the T3KR closed form at ``q``, its pose solved from the last one (False if it failed)."""
    X = cm.X
    return fk(q, X, cmodel.geometry, X, cm.work.kin) >= 0 and terms(
        q, qd, X, cmodel.geometry, cmodel.mass, payload, cm.work, M, C, G
    )


#: The plant kinds of the compiled loop: the functions frozen into its specialisation.
PLANT_KINDS = {
    "closed_form": {"PLANT_BEGIN": t3kr_begin, "PLANT_SOLVE": solve_pose, "PLANT_OUTPUT": t3kr_output,
                    "CTRL_BEGIN": t3kr_ctrl_begin, "CTRL_TERMS": t3kr_ctrl_terms},
    "chain": {"PLANT_BEGIN": chain_begin, "PLANT_SOLVE": chain_solve, "PLANT_OUTPUT": chain_output,
              "CTRL_BEGIN": chain_ctrl_begin, "CTRL_TERMS": chain_ctrl_terms},
}


# ---- the controller sample and the closed loop ----------------------------------------------------
LAW = None  # frozen per specialisation by control_sample_for / closed_loop_for, with the plant kind's hooks and RK4
MODEL_POINT = ModelPoint.NONE
PLANT_BEGIN = PLANT_SOLVE = PLANT_OUTPUT = CTRL_BEGIN = CTRL_TERMS = CONTROL_SAMPLE = RK4 = None


def _control_sample(gains, state, cmodel, cp, t, first, qm, v0, qref, qdref, qddref, payload, T, filt, hist, v, e, ed,
                    M, C, G, tau):
    """One controller sample: what runs once per control period, in the simulator and in an exported controller.

    From the measured angles ``qm`` [rad]: the rate estimate ``v`` [rad/s] (:func:`velocity_reset` from the
    rate ``v0`` when ``first``, else :func:`velocity_update` with ``T`` [s], ``filt``, the history ``hist``),
    the errors ``e = qref − qm``, ``ed = qdref − v``, the controller model's ``M, C, G`` (``CTRL_TERMS`` of
    ``cmodel`` at the point ``cp``, its payload ``payload`` [kg]) at the measured or the desired state as
    ``MODEL_POINT`` asks, then ``LAW`` writes ``tau`` [N·m] and advances ``state``. Returns False when the
    model could not be evaluated (the law did not run; ``tau`` keeps the last command).
    """
    if first:
        velocity_reset(qm, v0, T, hist, v)
    else:
        velocity_update(qm, T, filt, hist, v)
    for j in range(qm.size):
        e[j] = qref[j] - qm[j]
        ed[j] = qdref[j] - v[j]
    model_ok = True
    if MODEL_POINT == ModelPoint.MEASURED:
        model_ok = CTRL_TERMS(cmodel, cp, qm, v, payload, M, C, G)
    elif MODEL_POINT == ModelPoint.DESIRED:
        model_ok = CTRL_TERMS(cmodel, cp, qref, qdref, payload, M, C, G)
    if model_ok:
        LAW(gains, state, t, first, e, ed, v, qdref, qddref, M, C, G, tau)
    return model_ok


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False, no_cpython_wrapper=True)
def _no_terms(cmodel, cp, q, qd, payload, M, C, G):
    """The model terms of a law without a model: nothing to evaluate (``M, C, G`` stay zero)."""
    return True


def _closed_loop(
    t, qref, qdref, qddref, noise, T, filt, nsub, plant, P0, plant_pay, limit,
    cmodel, C0m, C0d, ctrl_pay, gains, state, max_error, q0, qd0, rec,
):
    """The fixed-rate loop of :func:`t3kr_pin.sim.simulate` in one compiled call.

    Per sample: solve the plant's closure (``PLANT_SOLVE``), measure (``q + noise``), run the
    controller sample ``CONTROL_SAMPLE`` (:func:`_control_sample`: the rate estimate, the errors, the
    controller's model ``cmodel`` where the law asks, warm-started from ``C0m`` / ``C0d``, the law), record,
    check, saturate at ``limit`` [N·m joint side], integrate ``nsub`` RK4 steps under
    zero-order hold. ``plant`` and ``P0`` (its closure at ``q0``: the T3KR's pose, a chain's
    tree configuration) are those of the plant kind (:data:`PLANT_KINDS`). Fills ``rec``
    (:class:`Records`) and returns ``(status, k)``: a :class:`Status` code and the sample where
    the run stopped.
    """
    n = t.size
    m = q0.size
    ctx, pw = PLANT_BEGIN(plant, q0, P0, plant_pay[0])
    q, qd = q0.copy(), qd0.copy()
    rk = np.empty((6, m))
    hist = np.empty((2, m))
    qm, v, e, ed = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    tau, tau_app = np.zeros(m), np.zeros(m)
    sat = np.zeros(m, dtype=np.bool_)
    # the controller model's evaluation point, warm-started from the previous sample: at the measured or desired state
    cp = CTRL_BEGIN(cmodel, q0, C0m) if MODEL_POINT != ModelPoint.DESIRED else CTRL_BEGIN(cmodel, qref[0], C0d)
    M, C, G = np.zeros((m, m)), np.zeros((m, m)), np.zeros(m)
    h = T / nsub
    for k in range(n):
        if not PLANT_SOLVE(ctx, pw, q):
            return Status.PLANT_ASSEMBLY, k
        for j in range(m):
            qm[j] = q[j] + noise[k, j]
        model_ok = CONTROL_SAMPLE(gains, state, cmodel, cp, t[k], k == 0, qm, qd, qref[k], qdref[k], qddref[k], ctrl_pay[k],
                                  T, filt, hist, v, e, ed, M, C, G, tau)
        finite = True
        err = 0.0
        for j in range(m):
            rec.q[k, j] = q[j]
            rec.qd[k, j] = qd[j]
            rec.q_meas[k, j] = qm[j]
            rec.qd_est[k, j] = v[j]
            rec.tau_cmd[k, j] = tau[j]
            finite = finite and np.isfinite(tau[j])
            err = max(err, abs(qref[k, j] - q[j]))
        PLANT_OUTPUT(ctx, pw, rec.X[k])
        if not model_ok:
            return Status.CONTROLLER_MODEL, k
        if not finite:
            return Status.NONFINITE_TORQUE, k
        saturate(tau, limit, tau_app, sat)
        for j in range(m):
            rec.tau[k, j] = tau_app[j]
            rec.saturated[k, j] = sat[j]
        if not err <= max_error:
            return Status.ERROR_TOO_LARGE, k
        if k + 1 < n:
            ctx.payload[0] = plant_pay[k]
            for _ in range(nsub):
                if not RK4(ctx, pw, q, qd, tau_app, h, rk, q, qd):
                    return Status.PLANT_ASSEMBLY, k
    return Status.OK, n - 1


_KERNEL_SOURCES = (
    "t3kr/linalg4.py", "t3kr/kinematics_kernels.py", "t3kr/dynamics_kernels.py", "chain/kernels.py", "sim/kernels.py",
)
_specialised: dict = {}


def _code_digest(code: types.CodeType, h) -> None:
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            _code_digest(c, h)
        else:
            h.update(repr(c).encode())


_SOURCES = sources_digest([Path(__file__).resolve().parents[1] / rel for rel in _KERNEL_SOURCES])


def _specialise(template, name: str, frozen: dict, fingerprint: bytes, allocates: bool = True, inline: bool = False):
    """A cached compiled copy of ``template`` with the globals ``frozen`` fixed at compile time.

    ``allocates=False`` compiles it without reference counting (see :data:`t3kr_pin.jit.FASTMATH`);
    ``inline`` has numba inline it into its callers (no reference counting of its array arguments
    around the call).
    """
    h = hashlib.sha1(_SOURCES + fingerprint)
    key = f"{name}_{h.hexdigest()[:16]}"
    disp = _specialised.get(key)
    if disp is None:
        glb = dict(template.__globals__)
        glb.update(frozen)
        fn = types.FunctionType(template.__code__, glb, key, template.__defaults__)
        fn.__qualname__ = key
        fn.__doc__ = template.__doc__
        disp = _specialised[key] = njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=allocates,
                                        inline="always" if inline else "never")(fn)
    return disp


def law_fingerprint(step) -> bytes:
    """A digest of a compiled law's code (bytecode, names and constants, nested functions included) and of the
    whole source file it is defined in: a helper the law calls from its module (and that the loop inlines, such
    as RISE's feedback) changes the fingerprint too, so an edited helper never runs from a stale cached loop.
    A helper imported from another file is not covered."""
    h = hashlib.sha1()
    py = step.py_func
    h.update(f"{py.__module__}.{py.__qualname__}".encode())
    _code_digest(py.__code__, h)
    try:
        h.update(inspect.getsource(py).encode())
        h.update(Path(inspect.getsourcefile(py)).read_bytes())
    except (OSError, TypeError):
        pass
    return h.digest()


def closed_loop_for(step, model_point: int, plant_kind: str = "closed_form"):
    """The compiled loop specialised for the law ``step`` (an ``@njit`` function), its model point and the
    plant kind (a key of :data:`PLANT_KINDS`)."""
    _check_kind(model_point, plant_kind)
    name = f"closed_loop__{step.py_func.__name__}__{plant_kind}"
    frozen = {"LAW": step, "MODEL_POINT": int(model_point), "RK4": _RK4[plant_kind], **PLANT_KINDS[plant_kind],
              "CONTROL_SAMPLE": control_sample_for(step, model_point, plant_kind)}
    return _specialise(_closed_loop, name, frozen, law_fingerprint(step) + bytes([model_point]) + plant_kind.encode())


def _check_kind(model_point: int, plant_kind: str) -> None:
    if model_point not in (ModelPoint.NONE, ModelPoint.MEASURED, ModelPoint.DESIRED):
        raise ParameterError(f"model_point = {model_point!r}; expected one of {[int(m) for m in ModelPoint]} ({list(ModelPoint.__members__)})")
    if plant_kind not in PLANT_KINDS:
        raise ParameterError(f"plant_kind = {plant_kind!r}; expected one of {sorted(PLANT_KINDS)}")


def control_sample_for(step, model_point: int, plant_kind: str = "closed_form"):
    """:func:`_control_sample` compiled for the law ``step`` (an ``@njit`` function), its model point and the
    controller model of the plant kind (a key of :data:`PLANT_KINDS`): the function the compiled loop calls
    once per sample and the one :mod:`t3kr_pin.export` emits as C."""
    _check_kind(model_point, plant_kind)
    name = f"control_sample__{step.py_func.__name__}__{plant_kind}"
    terms = PLANT_KINDS[plant_kind]["CTRL_TERMS"] if model_point != ModelPoint.NONE else _no_terms
    frozen = {"LAW": step, "MODEL_POINT": int(model_point), "CTRL_TERMS": terms}
    return _specialise(_control_sample, name, frozen, law_fingerprint(step) + bytes([model_point]) + plant_kind.encode(),
                       allocates=False, inline=True)


def closed_loop_python(law, hooks: dict):
    """:func:`_closed_loop`'s source as a Python function: the same sequence, with the Python ``law`` (a
    :class:`~t3kr_pin.signals.CompiledLaw` step signature) and the plant ``hooks`` (``PLANT_BEGIN``,
    ``PLANT_SOLVE``, ``PLANT_OUTPUT``, ``RK4``, ``CTRL_BEGIN``, ``CTRL_TERMS`` as Python callables), the
    model point NONE (a Python controller evaluates its own model). The kernels it calls (sensors,
    saturation) are the compiled ones."""
    glb = dict(_closed_loop.__globals__)
    glb.update(hooks)
    glb.update(LAW=law, MODEL_POINT=int(ModelPoint.NONE))
    glb["CONTROL_SAMPLE"] = types.FunctionType(_control_sample.__code__, glb, "control_sample_python")
    return types.FunctionType(_closed_loop.__code__, glb, "closed_loop_python")


#: :func:`_rk4` compiled for the closed-form plant (:func:`plant_accel`) and for a chain (:func:`chain_plant_accel`).
rk4 = _specialise(_rk4, "rk4", {"ACCEL": plant_accel}, b"", allocates=False)
rk4_chain = _specialise(_rk4, "rk4_chain", {"ACCEL": chain_plant_accel}, b"chain", allocates=False)
_RK4 = {"closed_form": rk4, "chain": rk4_chain}
plant_step = _specialise(_plant_step, "plant_step", {}, b"", allocates=False)
plant_step.__doc__ = _plant_step.__doc__


# ---- first-run compilation ---------------------------------------------------------------------
#: Measured wall time [s] of compiling every kernel that `t3kr reproduce` uses, once, on the
#: 2-core machine the README quotes (benchmarks/first_run.py prints it for yours). The set-up
#: compiles them once after the install (`t3kr precompile`); this is what a first command pays
#: otherwise (an install without that step, or after a source change).
COMPILE_ESTIMATE_S = 16
#: Whether this source's kernels are in numba's cache (:class:`~t3kr_pin.jit.CompileMarker`).
COMPILED = CompileMarker("kernels", _SOURCES, lambda: rk4.stats.cache_path, COMPILE_ESTIMATE_S)


def kernels_cached() -> bool:
    """Whether the compiled kernels of this source and numba version are in numba's on-disk cache."""
    return COMPILED.cached()


def mark_kernels_cached() -> None:
    """Record that the kernels are cached (called after a run compiled them); silent if the cache is read-only."""
    COMPILED.mark()


@njit(cache=True, error_model="numpy", fastmath=_FM)
def advance(model, q, qd, X, tau, h, n, payload, q_out, qd_out, X_out):
    """``n`` RK4 steps of ``h`` [s] of the plant ``model`` from ``(q, qd)`` at the known pose ``X``.

    The entry point for Python callers: it builds its own context and scratch, so it takes
    only the state. Writes the new state and pose; returns False when the mechanism left
    its assembly.
    """
    ctx = plant_context(model, q, X, payload)
    ok = plant_step(ctx, model_work(), q, qd, tau, h, n, np.empty((6, 4)), q_out, qd_out)
    X_out[:] = ctx.X
    return ok


@njit(cache=True, error_model="numpy", fastmath=_FM)
def chain_advance(model, w, q, qd, tau, h, n, payload, q_out, qd_out):
    """``n`` RK4 steps of ``h`` [s] of the chain plant ``model`` (:class:`ChainPlant`) from ``(q, qd)``,
    with the work ``w`` warm-started near ``q``; writes the new state, returns False when the
    mechanism left its assembly (the entry point for the Python loop)."""
    ctx = ChainContext(model, np.array([payload]))
    for j in range(q.size):
        q_out[j] = q[j]
        qd_out[j] = qd[j]
    work = np.empty((6, q.size))
    for _ in range(n):
        if not rk4_chain(ctx, w, q_out, qd_out, tau, h, work, q_out, qd_out):
            return False
    return chain_close(model.data, w, q_out)
