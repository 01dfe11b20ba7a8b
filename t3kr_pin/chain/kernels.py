"""Compiled exact dynamics of any loaded closed chain: closure, projection, CRBA and RNEA in numba.

:class:`ExactDynamics` evaluates a chain through a dozen Pinocchio calls glued by NumPy,
~0.2–0.5 ms per evaluation; a simulation needs four per 0.4 ms control period (RK4). These
kernels compute the same quantities in one compiled call from arrays taken once from the
Pinocchio model (:func:`chain_data`), so that a loaded chain runs in the simulator's
compiled loop like the T3KR's closed form.

Everything is expressed in the base (world) frame, spatial vectors as ``(linear, angular)``
at the world origin (Featherstone's world-coordinate form): a revolute column is
``(p × a, a)``, a prismatic one ``(a, 0)``, a spherical joint has three revolute columns
about its child frame's axes (Pinocchio's local angular velocity). Per evaluation:

1. the loops are closed on the passive coordinates by Newton steps (``K_p δ = −Φ``,
   least-norm), warm-started from the last solved configuration moved by ``S Δq``;
2. ``M_t`` by the composite-rigid-body algorithm (armature on its diagonal);
3. ``S`` and ``c`` as in :mod:`t3kr_pin.chain.closure`: ``S_p = −K_p⁻¹ K_a``, ``c_p = −K_p⁻¹ K̇Q̇``;
   with idle freedoms the passive velocity is the one of least kinetic energy (no idle
   momentum, as :class:`~t3kr_pin.chain.closure.ClosedChain` takes it);
4. ``h = Sᵀ (RNEA(Q, S q̇, c) )`` and ``M = Sᵀ M_t S``.

Redundant loop rows (a planar loop written as a 3-D one) are dropped once, at
:func:`chain_data`, from the rank of ``K`` at home. The Coriolis matrix is the Christoffel
one, ``C(q, q̇) y = b(q̇, y)`` with ``b`` the symmetric bilinear form of the velocity
terms (``Ṁ − 2C`` skew), obtained exactly by polarisation of the bias.
Supported joints: revolute and prismatic (any axis) and spherical, on a fixed base.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from t3kr_pin.chain.model import ClosedChainModel, frame_id
from t3kr_pin.errors import ParameterError
from t3kr_pin.jit import FASTMATH as _FM

__all__ = [
    "ChainData",
    "ChainWork",
    "chain_data",
    "chain_work",
    "new_work",
    "chain_close",
    "chain_mass_bias",
    "chain_accel",
    "chain_terms",
    "chain_point",
    "chain_point_state",
    "chain_point_states",
    "SUPPORTED_JOINTS",
]

_REV, _PRI, _SPH = 0, 1, 2
#: Pinocchio joint models these kernels compute, by short name, with their kind.
SUPPORTED_JOINTS = {
    "JointModelRX": _REV, "JointModelRY": _REV, "JointModelRZ": _REV, "JointModelRevoluteUnaligned": _REV,
    "JointModelPX": _PRI, "JointModelPY": _PRI, "JointModelPZ": _PRI, "JointModelPrismaticUnaligned": _PRI,
    "JointModelSpherical": _SPH,
}
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


class ChainData(NamedTuple):
    """A loaded chain as arrays (joints ``0..nj−1`` are Pinocchio's joints ``1..njoints−1``).

    Attributes:
        parent: (nj,) parent joint, −1 for the base. kind: (nj,) 0 revolute, 1 prismatic, 2 spherical.
        axis: (nj, 3) joint axis in the joint frame. place_R, place_p: (nj, 3, 3), (nj, 3) joint
            placement in the parent joint's frame [-, m]. iq, iv: (nj,) first configuration and velocity index.
        support: (nj, nv) whether velocity ``v`` moves joint ``j`` (belongs to ``j`` or an ancestor).
        vjoint: (nv,) the joint of each velocity.
        mass, com, inertia: (nj,) [kg], (nj, 3) [m], (nj, 3, 3) [kg·m²] each joint's body, inertia about its centre of mass.
        armature: (nv,) reflected rotor inertia on the diagonal of the tree's mass matrix [kg·m²].
        gravity: (3,) [m/s²] in the base frame.
        loop_joint: (nl, 2) joints carrying each loop's frames (−1: the base). loop_R, loop_p: (nl, 2, 3, 3),
            (nl, 2, 3) the frames' placements on them. loop_size: (nl,) 3 or 6. loop_row: (nl,) first full row.
        rows: (nr,) the independent loop rows kept (indices into the ``Σ loop_size`` full rows).
        act, act_q, pas: actuated velocity and configuration indices (1-dof joints), passive velocity indices.
        pas_parent: (npas,) each passive velocity's nearest passive ancestor (its position in ``pas``, −1: none):
            the tree whose branch-induced sparsity the passive mass matrix has (no fill-in in its LTL factor).
        row_nz, row_nnz: (nr, m) the positions in ``pas`` where each kept loop row of ``K`` can be nonzero
            (−1 padded), and how many.
        idle: 1 when the passive velocities are not fixed by the loops (least kinetic energy is taken).
        pay_joint, pay_p: the payload frame's joint (−1: none) and position on it [m].
        nq, nv: tree sizes.
    """

    parent: np.ndarray
    kind: np.ndarray
    axis: np.ndarray
    place_R: np.ndarray
    place_p: np.ndarray
    iq: np.ndarray
    iv: np.ndarray
    support: np.ndarray
    vjoint: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    armature: np.ndarray
    gravity: np.ndarray
    loop_joint: np.ndarray
    loop_R: np.ndarray
    loop_p: np.ndarray
    loop_size: np.ndarray
    loop_row: np.ndarray
    rows: np.ndarray
    act: np.ndarray
    act_q: np.ndarray
    pas: np.ndarray
    pas_parent: np.ndarray
    row_nz: np.ndarray
    row_nnz: np.ndarray
    idle: int
    pay_joint: int
    pay_p: np.ndarray
    nq: int
    nv: int


class ChainWork(NamedTuple):
    """Scratch and warm start of one chain evaluator (explicit: nothing is kept between runs).

    ``Q`` (nq,) holds the last closed tree configuration, ``q_prev`` the actuated values it
    closes and ``S`` (nv, na) the projection there; ``ok[0]`` is 1.0 while they are valid, ``ok[1]``
    while the projection's factor ``G`` (and ``Y``) can serve the next closure's chord steps.
    """

    Q: np.ndarray
    q_prev: np.ndarray
    ok: np.ndarray
    R: np.ndarray
    p: np.ndarray
    cols: np.ndarray
    K: np.ndarray
    r: np.ndarray
    Mt: np.ndarray
    S: np.ndarray
    c: np.ndarray
    Qd: np.ndarray
    V: np.ndarray
    A: np.ndarray
    F: np.ndarray
    Ic: np.ndarray
    tau_t: np.ndarray
    drift: np.ndarray
    Y: np.ndarray
    W: np.ndarray
    B: np.ndarray
    ra: np.ndarray
    G: np.ndarray
    M: np.ndarray
    h: np.ndarray
    x: np.ndarray
    y: np.ndarray
    m3: np.ndarray
    v3: np.ndarray
    v6: np.ndarray
    v13: np.ndarray
    vn: np.ndarray


# ---- building the arrays ---------------------------------------------------------------------
def chain_data(chain: ClosedChainModel) -> ChainData:
    """The arrays of ``chain`` (see :class:`ChainData`), with the independent loop rows chosen at home.

    Raises:
        ParameterError: a floating base or a joint these kernels do not compute (names it and
            lists :data:`SUPPORTED_JOINTS`), or an actuated joint that is not revolute or prismatic.
    """
    model = chain.model
    where = chain.source
    if chain.floating_base:
        raise ParameterError(f"{where}: a floating base cannot be simulated; expected a fixed-base chain")
    nj, nv = model.njoints - 1, model.nv
    parent = np.array([model.parents[j] - 1 for j in range(1, nj + 1)], dtype=np.int64)
    kind = np.zeros(nj, dtype=np.int64)
    axis = np.zeros((nj, 3))
    for j in range(1, nj + 1):
        jm = model.joints[j]
        short = jm.shortname()
        if short not in SUPPORTED_JOINTS:
            raise ParameterError(
                f"{where}: joint '{model.names[j]}' is a {short}; the simulator computes {sorted(SUPPORTED_JOINTS)}"
            )
        kind[j - 1] = SUPPORTED_JOINTS[short]
        if short.endswith("Unaligned"):
            axis[j - 1] = np.asarray(jm.extract().axis, dtype=float)
        elif kind[j - 1] != _SPH:
            axis[j - 1] = _AXES[short[-1]]
    place_R = np.array([model.jointPlacements[j].rotation for j in range(1, nj + 1)]).reshape(nj, 3, 3)
    place_p = np.array([model.jointPlacements[j].translation for j in range(1, nj + 1)]).reshape(nj, 3)
    iq = np.array([model.joints[j].idx_q for j in range(1, nj + 1)], dtype=np.int64)
    iv = np.array([model.joints[j].idx_v for j in range(1, nj + 1)], dtype=np.int64)
    vjoint = np.zeros(nv, dtype=np.int64)
    for j in range(nj):
        vjoint[iv[j] : iv[j] + model.joints[j + 1].nv] = j
    support = np.zeros((nj, nv), dtype=np.bool_)
    for j in range(nj):
        a = j
        while a >= 0:
            support[j, iv[a] : iv[a] + model.joints[a + 1].nv] = True
            a = int(parent[a])
    mass = np.array([model.inertias[j].mass for j in range(1, nj + 1)])
    com = np.array([model.inertias[j].lever for j in range(1, nj + 1)]).reshape(nj, 3)
    inertia = np.array([model.inertias[j].inertia for j in range(1, nj + 1)]).reshape(nj, 3, 3)
    nl = len(chain.loops)
    loop_joint = np.zeros((nl, 2), dtype=np.int64)
    loop_R, loop_p = np.zeros((nl, 2, 3, 3)), np.zeros((nl, 2, 3))
    loop_size, loop_row = np.zeros(nl, dtype=np.int64), np.zeros(nl, dtype=np.int64)
    row = 0
    for i, lp in enumerate(chain.loops):
        for s, fid in enumerate((lp.frame1_id, lp.frame2_id)):
            f = model.frames[fid]
            loop_joint[i, s] = f.parentJoint - 1
            loop_R[i, s], loop_p[i, s] = f.placement.rotation, f.placement.translation
        loop_size[i], loop_row[i] = lp.size, row
        row += lp.size
    act = np.asarray(chain.idx_v, dtype=np.int64)
    act_q = np.asarray(chain.idx_q, dtype=np.int64)
    for v in chain.idx_v:
        if kind[vjoint[v]] == _SPH:
            raise ParameterError(f"{where}: actuated joint '{model.names[vjoint[v] + 1]}' is spherical; expected revolute or prismatic")
    pas = np.setdiff1d(np.arange(nv), act).astype(np.int64)
    if chain.payload_frame is not None:
        f = model.frames[frame_id(model, chain.payload_frame)]
        pay_joint, pay_p = int(f.parentJoint - 1), np.array(f.placement.translation, dtype=float)
    else:
        pay_joint, pay_p = -1, np.zeros(3)
    cd = ChainData(
        parent, kind, axis, place_R, place_p, iq, iv, support, vjoint, mass, com, inertia,
        np.array(model.armature, dtype=float), np.array(model.gravity.linear, dtype=float),
        loop_joint, loop_R, loop_p, loop_size, loop_row, np.arange(row, dtype=np.int64), act, act_q, pas,
        _passive_parents(support, vjoint, pas), np.zeros((0, 1), dtype=np.int64), np.zeros(0, dtype=np.int64), 0,
        pay_joint, pay_p, int(model.nq), int(nv),
    )
    # independent rows and idle freedoms from K at the closed home
    Q = np.array(chain.home_tree, dtype=float) if chain.home_tree is not None else _neutral_home(chain)
    w = chain_work(cd)
    _forward(cd, Q, w.R, w.p, w.cols, w.m3, w.v3)
    K = np.zeros((row, nv))
    _jacobian(cd, w.R, w.p, w.cols, K, w.m3, w.v3)
    sv = np.linalg.svd(K, compute_uv=False) if row else np.zeros(0)
    rank = int(np.sum(sv > 1e-9 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
    rows = _independent_rows(K, rank)
    Kp = K[rows][:, pas]
    idle = int(np.linalg.matrix_rank(Kp, tol=1e-9 * max(np.abs(Kp).max(initial=0.0), 1e-300)) < pas.size) if pas.size else 0
    if rank < pas.size and not idle:  # pragma: no cover - the rank of K_p bounds the rank of K
        idle = 1
    row_nz, row_nnz = _row_pattern(loop_joint, loop_size, support, pas, rows)
    return cd._replace(rows=rows, idle=idle, row_nz=row_nz, row_nnz=row_nnz)


def _passive_parents(support, vjoint, pas) -> np.ndarray:
    """For each passive velocity, the position in ``pas`` of its nearest passive ancestor (−1: none)."""
    out = np.full(pas.size, -1, dtype=np.int64)
    for k in range(pas.size):
        for m in range(k - 1, -1, -1):  # velocities are in tree order: ancestors come first
            if support[vjoint[pas[k]], pas[m]]:
                out[k] = m
                break
    return out


def _row_pattern(loop_joint, loop_size, support, pas, rows) -> tuple[np.ndarray, np.ndarray]:
    """``(row_nz, row_nnz)`` of :class:`ChainData`: where each kept row of ``K`` can be nonzero on the passive columns."""
    owner = np.repeat(np.arange(loop_size.size), loop_size)
    lists = []
    for r in rows:
        j1, j2 = loop_joint[owner[r]]
        lists.append([k for k in range(pas.size) if (j1 >= 0 and support[j1, pas[k]]) or (j2 >= 0 and support[j2, pas[k]])])
    width = max([len(x) for x in lists] + [1])
    row_nz = np.full((len(lists), width), -1, dtype=np.int64)
    for i, x in enumerate(lists):
        row_nz[i, : len(x)] = x
    return row_nz, np.array([len(x) for x in lists], dtype=np.int64)


def _neutral_home(chain):
    Q = pin.neutral(chain.model)
    Q[chain.idx_q] = chain.home
    return Q


def _independent_rows(K: np.ndarray, rank: int) -> np.ndarray:
    """``rank`` rows of ``K`` that span its row space (greedy Gram–Schmidt, largest residual first)."""
    chosen, basis = [], []
    R = K.copy()
    for _ in range(rank):
        norms = np.linalg.norm(R, axis=1)
        norms[chosen] = -1.0
        i = int(np.argmax(norms))
        chosen.append(i)
        u = R[i] / norms[i]
        basis.append(u)
        R = R - np.outer(R @ u, u)
    return np.array(sorted(chosen), dtype=np.int64)


def chain_work(cd: ChainData, Q0: np.ndarray | None = None, q0: np.ndarray | None = None) -> ChainWork:
    """Scratch for evaluating ``cd``, warm-started at the closed tree configuration ``Q0`` of actuated ``q0`` if given."""
    if Q0 is None:
        return new_work(cd, np.zeros(cd.nq), np.zeros(cd.act.size), 0.0)
    Q0 = np.asarray(Q0, dtype=float)
    return new_work(cd, Q0, Q0[cd.act_q] if q0 is None else np.asarray(q0, dtype=float), 1.0)


@njit(cache=True, fastmath=_FM, error_model="numpy")
def new_work(cd, Q0, q0, ok):
    """A :class:`ChainWork` for ``cd`` whose warm start is ``Q0`` closing ``q0`` (``ok`` = 1.0) or none (0.0)."""
    nj, nv, na, nr = cd.parent.size, cd.nv, cd.act.size, cd.rows.size
    npas = cd.pas.size
    nfull = cd.loop_row[-1] + cd.loop_size[-1] if cd.loop_size.size else 0
    z = np.zeros
    w = ChainWork(
        Q0.copy(), q0.copy(), np.array([ok, 0.0]), z((nj, 3, 3)), z((nj, 3)), z((nv, 6)), z((nfull, nv)), z(nfull),
        z((nv, nv)), z((nv, na)), z(nv), z(nv), z((nj, 6)), z((nj, 6)), z((nj, 6)), z((nj, 13)), z(nv),
        z(nfull), z((npas, nr)), z((npas, npas)), z((npas, na)), z((nr, na)), z((nr, nr)), z((na, na)), z(na),
        z(max(nv, 1)), z(max(nv, 1)), z((6, 3, 3)), z((8, 3)), z((4, 6)), z(13), z((4, na)),
    )
    if ok == 1.0:  # the kinematics at the warm start, which a first evaluation at q0 itself uses
        _forward(cd, w.Q, w.R, w.p, w.cols, w.m3, w.v3)
        _jacobian(cd, w.R, w.p, w.cols, w.K, w.m3, w.v3)
    return w


# ---- small linear algebra (no allocation) ------------------------------------------------------
@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _cholesky(A, n):
    """In place: the lower triangle of ``A[:n, :n]`` becomes L with ``A = L Lᵀ``; False if not positive definite."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= A[i, k] * A[j, k]
            A[i, j] = t / d
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _chol_solve(L, n, b):
    """Solve ``L Lᵀ x = b`` in place in ``b`` (a vector)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _chol_solve_cols(L, n, B):
    """Solve ``L Lᵀ X = B`` in place in ``B`` (n, m), column by column."""
    for c in range(B.shape[1]):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * B[k, c]
            B[i, c] = s / L[i, i]


# ---- kinematics ----------------------------------------------------------------------------
@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _forward(cd, Q, R, p, cols, m3, v3):
    """Joint frames ``R``, ``p`` [m] in the base frame and the motion columns ``cols`` (nv, 6) at ``Q``
    (``m3[0:2]``, ``v3[0:2]``: scratch)."""
    Rl, J, pl, u = m3[0], m3[1], v3[0], v3[1]
    for i in range(cd.parent.size):
        par = cd.parent[i]
        PR, Pp = cd.place_R[i], cd.place_p[i]
        if par < 0:
            for a in range(3):
                pl[a] = Pp[a]
                for b in range(3):
                    Rl[a, b] = PR[a, b]
        else:
            Rp = R[par]
            for a in range(3):
                pl[a] = p[par, a] + Rp[a, 0] * Pp[0] + Rp[a, 1] * Pp[1] + Rp[a, 2] * Pp[2]
                for b in range(3):
                    Rl[a, b] = Rp[a, 0] * PR[0, b] + Rp[a, 1] * PR[1, b] + Rp[a, 2] * PR[2, b]
        k, iq, iv = cd.kind[i], cd.iq[i], cd.iv[i]
        if k == 2:
            x, y, z, w = Q[iq], Q[iq + 1], Q[iq + 2], Q[iq + 3]
            nrm = x * x + y * y + z * z + w * w
            s = 2.0 / nrm
            J[0, 0] = 1.0 - s * (y * y + z * z)
            J[0, 1] = s * (x * y - z * w)
            J[0, 2] = s * (x * z + y * w)
            J[1, 0] = s * (x * y + z * w)
            J[1, 1] = 1.0 - s * (x * x + z * z)
            J[1, 2] = s * (y * z - x * w)
            J[2, 0] = s * (x * z - y * w)
            J[2, 1] = s * (y * z + x * w)
            J[2, 2] = 1.0 - s * (x * x + y * y)
        else:
            for a in range(3):
                for b in range(3):
                    J[a, b] = 1.0 if a == b else 0.0
            if k == 0:
                ax = cd.axis[i]
                ca, sa = math.cos(Q[iq]), math.sin(Q[iq])
                t = 1.0 - ca
                J[0, 0] = ca + ax[0] * ax[0] * t
                J[0, 1] = ax[0] * ax[1] * t - ax[2] * sa
                J[0, 2] = ax[0] * ax[2] * t + ax[1] * sa
                J[1, 0] = ax[1] * ax[0] * t + ax[2] * sa
                J[1, 1] = ca + ax[1] * ax[1] * t
                J[1, 2] = ax[1] * ax[2] * t - ax[0] * sa
                J[2, 0] = ax[2] * ax[0] * t - ax[1] * sa
                J[2, 1] = ax[2] * ax[1] * t + ax[0] * sa
                J[2, 2] = ca + ax[2] * ax[2] * t
        for a in range(3):
            p[i, a] = pl[a]
            for b in range(3):
                R[i, a, b] = Rl[a, 0] * J[0, b] + Rl[a, 1] * J[1, b] + Rl[a, 2] * J[2, b]
        if k == 1:
            ax = cd.axis[i]
            for a in range(3):
                ua = Rl[a, 0] * ax[0] + Rl[a, 1] * ax[1] + Rl[a, 2] * ax[2]
                p[i, a] += ua * Q[iq]
                cols[iv, a] = ua
                cols[iv, 3 + a] = 0.0
        else:
            for c in range(3 if k == 2 else 1):
                if k == 2:
                    for a in range(3):
                        u[a] = R[i, a, c]
                else:
                    ax = cd.axis[i]
                    for a in range(3):
                        u[a] = Rl[a, 0] * ax[0] + Rl[a, 1] * ax[1] + Rl[a, 2] * ax[2]
                pi = p[i]
                cols[iv + c, 0] = pi[1] * u[2] - pi[2] * u[1]
                cols[iv + c, 1] = pi[2] * u[0] - pi[0] * u[2]
                cols[iv + c, 2] = pi[0] * u[1] - pi[1] * u[0]
                cols[iv + c, 3] = u[0]
                cols[iv + c, 4] = u[1]
                cols[iv + c, 5] = u[2]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False, inline="always")
def _frame(cd, R, p, j, Rl, pl, Rf, xf):
    """World placement ``Rf``, ``xf`` of a frame placed at ``Rl``, ``pl`` on joint ``j`` (−1: base)."""
    if j < 0:
        for a in range(3):
            xf[a] = pl[a]
            for b in range(3):
                Rf[a, b] = Rl[a, b]
        return
    for a in range(3):
        xf[a] = p[j, a] + R[j, a, 0] * pl[0] + R[j, a, 1] * pl[1] + R[j, a, 2] * pl[2]
        for b in range(3):
            Rf[a, b] = R[j, a, 0] * Rl[0, b] + R[j, a, 1] * Rl[1, b] + R[j, a, 2] * Rl[2, b]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _residual(cd, R, p, out, m3, v3):
    """Loop residual ``Φ`` (all rows) [m, rad]: positions, and ``log3(R₁ R₂ᵀ)`` for 6-D loops
    (``m3[3:6]``, ``v3[2:4]``: scratch)."""
    R1, R2, D, x1, x2 = m3[3], m3[4], m3[5], v3[2], v3[3]
    for i in range(cd.loop_size.size):
        _frame(cd, R, p, cd.loop_joint[i, 0], cd.loop_R[i, 0], cd.loop_p[i, 0], R1, x1)
        _frame(cd, R, p, cd.loop_joint[i, 1], cd.loop_R[i, 1], cd.loop_p[i, 1], R2, x2)
        r0 = cd.loop_row[i]
        for a in range(3):
            out[r0 + a] = x1[a] - x2[a]
        if cd.loop_size[i] == 6:
            for a in range(3):
                for b in range(3):
                    D[a, b] = R1[a, 0] * R2[b, 0] + R1[a, 1] * R2[b, 1] + R1[a, 2] * R2[b, 2]
            tr = D[0, 0] + D[1, 1] + D[2, 2]
            ct = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
            th = math.acos(ct)
            f = 0.5 + th * th / 12.0 if th < 1e-4 else 0.5 * th / math.sin(th)
            out[r0 + 3] = f * (D[2, 1] - D[1, 2])
            out[r0 + 4] = f * (D[0, 2] - D[2, 0])
            out[r0 + 5] = f * (D[1, 0] - D[0, 1])


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _jacobian(cd, R, p, cols, K, m3, v3):
    """Constraint Jacobian ``K`` (all rows, nv): loop-point velocities in base-frame axes, ``J₁ − J₂``
    (``m3[3]``, ``v3[2]``: scratch)."""
    Rf, xf = m3[3], v3[2]
    K[:, :] = 0.0
    for i in range(cd.loop_size.size):
        r0, sz = cd.loop_row[i], cd.loop_size[i]
        for s in range(2):
            j = cd.loop_joint[i, s]
            if j < 0:
                continue
            sign = 1.0 if s == 0 else -1.0
            _frame(cd, R, p, j, cd.loop_R[i, s], cd.loop_p[i, s], Rf, xf)
            for v in range(cd.nv):
                if not cd.support[j, v]:
                    continue
                c = cols[v]
                K[r0, v] += sign * (c[0] + c[4] * xf[2] - c[5] * xf[1])
                K[r0 + 1, v] += sign * (c[1] + c[5] * xf[0] - c[3] * xf[2])
                K[r0 + 2, v] += sign * (c[2] + c[3] * xf[1] - c[4] * xf[0])
                if sz == 6:
                    K[r0 + 3, v] += sign * c[3]
                    K[r0 + 4, v] += sign * c[4]
                    K[r0 + 5, v] += sign * c[5]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _integrate(cd, Q, dv):
    """``Q ← Q ⊕ dv`` on the tree (spherical joints: ``quat ⊗ exp(dv)``, local)."""
    for i in range(cd.parent.size):
        iq, iv = cd.iq[i], cd.iv[i]
        if cd.kind[i] != 2:
            Q[iq] += dv[iv]
            continue
        wx, wy, wz = dv[iv], dv[iv + 1], dv[iv + 2]
        th = math.sqrt(wx * wx + wy * wy + wz * wz)
        if th == 0.0:
            continue
        s = math.sin(0.5 * th) / th
        bx, by, bz, bw = s * wx, s * wy, s * wz, math.cos(0.5 * th)
        x, y, z, w = Q[iq], Q[iq + 1], Q[iq + 2], Q[iq + 3]
        nx = w * bx + x * bw + y * bz - z * by
        ny = w * by - x * bz + y * bw + z * bx
        nz = w * bz + x * by - y * bx + z * bw
        nw = w * bw - x * bx - y * by - z * bz
        n = math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
        Q[iq], Q[iq + 1], Q[iq + 2], Q[iq + 3] = nx / n, ny / n, nz / n, nw / n


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _gram(cd, K, G):
    """Lower triangle of ``G = K_p K_pᵀ`` on the kept rows (``K_p``: the passive columns of ``K``; each row's
    structural nonzeros only)."""
    for a in range(cd.rows.size):
        ra = cd.rows[a]
        for b in range(a + 1):
            rb = cd.rows[b]
            s = 0.0
            for i in range(cd.row_nnz[a]):
                pk = cd.pas[cd.row_nz[a, i]]
                s += K[ra, pk] * K[rb, pk]
            G[a, b] = s


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _ltl(H, par, n):
    """In place, ``H = Lᵀ L`` for a matrix with the branch-induced sparsity of the tree ``par`` (Featherstone's
    LTL factorisation: no fill-in); ``L`` in the lower triangle. False if ``H`` is not positive definite."""
    for k in range(n - 1, -1, -1):
        if not H[k, k] > 0.0:
            return False
        H[k, k] = math.sqrt(H[k, k])
        i = par[k]
        while i >= 0:
            H[k, i] /= H[k, k]
            i = par[i]
        i = par[k]
        while i >= 0:
            j = i
            while j >= 0:
                H[i, j] -= H[k, i] * H[k, j]
                j = par[j]
            i = par[i]
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _ltl_solve(L, par, n, x):
    """``x ← H⁻¹ x`` with ``H = Lᵀ L`` from :func:`_ltl`."""
    for i in range(n - 1, -1, -1):
        x[i] /= L[i, i]
        j = par[i]
        while j >= 0:
            x[j] -= L[i, j] * x[i]
            j = par[j]
    for i in range(n):
        j = par[i]
        while j >= 0:
            x[i] -= L[i, j] * x[j]
            j = par[j]
        x[i] /= L[i, i]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _closure_error(cd, w, Q):
    """``‖Φ(Q)‖∞`` [m, rad] on the kept rows, leaving the joint frames and columns at ``Q`` in ``w``."""
    _forward(cd, Q, w.R, w.p, w.cols, w.m3, w.v3)
    _residual(cd, w.R, w.p, w.r, w.m3, w.v3)
    err = 0.0
    for i in range(cd.rows.size):
        err = max(err, abs(w.r[cd.rows[i]]))
    return err


# ---- closure ---------------------------------------------------------------------------------
@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_close(cd, w, q, tol=1e-12, max_iter=30):
    """Close the loops for actuated ``q`` into ``w.Q`` (warm start: the last closure moved by ``S Δq``).

    Newton steps on the passive coordinates, ``δ = −K_pᵀ (K_p K_pᵀ)⁻¹ Φ`` (the least-norm step:
    the exact Newton step when ``K_p`` is square), first as chord steps with the last projection's
    factor while they converge. Leaves ``w.R``, ``w.p``, ``w.cols`` and the kept
    rows of ``w.K`` at the closed configuration. Returns False when ``‖Φ‖∞`` stays above ``tol``
    [m, rad] (the mechanism left its assembly).
    """
    Q, nr, npas = w.Q, cd.rows.size, cd.pas.size
    dv = w.x
    G = w.G
    lam = w.y
    if w.ok[0] == 1.0:
        same = True
        for a in range(cd.act.size):
            if q[a] != w.q_prev[a]:
                same = False
        if same:
            return True
        for v in range(cd.nv):
            s = 0.0
            for a in range(cd.act.size):
                s += w.S[v, a] * (q[a] - w.q_prev[a])
            dv[v] = s
        for a in range(cd.act.size):
            dv[cd.act[a]] = 0.0
        _integrate(cd, Q, dv)
    for a in range(cd.act.size):
        Q[cd.act_q[a]] = q[a]
    chord = w.ok[1] == 1.0 and nr > 0
    # chord steps first, with the last projection's factor (its K, and Y with idle freedoms): from the
    # warm start the residual is O(|Δq|²), and they cost no Jacobian and no factorisation; then Newton
    # (which overwrites G) if they stall
    it = 0
    while it <= max_iter:
        err = _closure_error(cd, w, Q)
        if err < tol:
            _jacobian(cd, w.R, w.p, w.cols, w.K, w.m3, w.v3)
            for a in range(cd.act.size):
                w.q_prev[a] = q[a]
            w.ok[0] = 1.0
            return True
        if chord and (it >= 12 or not err < 1e-3):
            chord, it = False, 0
            w.ok[1] = 0.0
            continue
        if not chord:
            if it == max_iter or not err < 1.0:
                break
            _jacobian(cd, w.R, w.p, w.cols, w.K, w.m3, w.v3)
            _gram(cd, w.K, G)
            if not _cholesky(G, nr):
                break
        for a in range(nr):
            lam[a] = -w.r[cd.rows[a]]
        _chol_solve(G, nr, lam)
        for v in range(cd.nv):
            dv[v] = 0.0
        use_y = chord and cd.idle != 0
        for k in range(npas):
            s = 0.0
            for a in range(nr):
                s += (w.Y[k, a] if use_y else w.K[cd.rows[a], cd.pas[k]]) * lam[a]
            dv[cd.pas[k]] = s
        _integrate(cd, Q, dv)
        it += 1
    w.ok[1] = 0.0
    w.ok[0] = 0.0
    return False


# ---- dynamics --------------------------------------------------------------------------------
@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False, inline="always")
def _body_inertia(cd, w, j, payload, out):
    """World spatial inertia of joint ``j``'s body (with the payload point if it rides there) as
    ``(m, h = m c [kg·m], I_O (3×3) about the base origin)`` packed in ``out`` (13,)."""
    Rj, pj = w.R[j], w.p[j]
    m = cd.mass[j]
    c = w.v3[4]
    for a in range(3):
        c[a] = pj[a] + Rj[a, 0] * cd.com[j, 0] + Rj[a, 1] * cd.com[j, 1] + Rj[a, 2] * cd.com[j, 2]
    Il = cd.inertia[j]
    out[:] = 0.0
    out[0] = m
    for a in range(3):
        out[1 + a] = m * c[a]
        for b in range(3):
            s = 0.0
            for k in range(3):
                for l in range(3):
                    s += Rj[a, k] * Il[k, l] * Rj[b, l]
            out[4 + 3 * a + b] = s
    cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    for a in range(3):
        out[4 + 4 * a] += m * cc
        for b in range(3):
            out[4 + 3 * a + b] -= m * c[a] * c[b]
    if payload > 0.0 and j == cd.pay_joint:
        pp = cd.pay_p
        for a in range(3):
            c[a] = pj[a] + Rj[a, 0] * pp[0] + Rj[a, 1] * pp[1] + Rj[a, 2] * pp[2]
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        out[0] += payload
        for a in range(3):
            out[1 + a] += payload * c[a]
            out[4 + 4 * a] += payload * cc
            for b in range(3):
                out[4 + 3 * a + b] -= payload * c[a] * c[b]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False, inline="always")
def _apply_inertia(I, V, out):
    """``out = I V`` for a packed spatial inertia ``I`` (13,) and a motion ``V = (v, ω)``: ``(m v + ω × h, h × v + I_O ω)``."""
    m, h0, h1, h2 = I[0], I[1], I[2], I[3]
    v0, v1, v2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
    out[0] = m * v0 + w1 * h2 - w2 * h1
    out[1] = m * v1 + w2 * h0 - w0 * h2
    out[2] = m * v2 + w0 * h1 - w1 * h0
    out[3] = h1 * v2 - h2 * v1 + I[4] * w0 + I[5] * w1 + I[6] * w2
    out[4] = h2 * v0 - h0 * v2 + I[7] * w0 + I[8] * w1 + I[9] * w2
    out[5] = h0 * v1 - h1 * v0 + I[10] * w0 + I[11] * w1 + I[12] * w2


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _tree_mass(cd, w, payload):
    """``w.Mt``: the tree's mass matrix at the last closure (composite rigid bodies, base frame)."""
    nj, nv = cd.parent.size, cd.nv
    Ic = w.Ic
    w.Mt[:, :] = 0.0
    for j in range(nj):
        _body_inertia(cd, w, j, payload, Ic[j])
    for j in range(nj - 1, -1, -1):
        par = cd.parent[j]
        if par >= 0:
            for k in range(13):
                Ic[par, k] += Ic[j, k]
    f = w.v6[3]
    for a in range(nv):
        j = cd.vjoint[a]
        _apply_inertia(Ic[j], w.cols[a], f)
        for b in range(nv):
            if cd.support[j, b] and (cd.vjoint[b] != j or b <= a):
                cb = w.cols[b]
                s = f[0] * cb[0] + f[1] * cb[1] + f[2] * cb[2] + f[3] * cb[3] + f[4] * cb[4] + f[5] * cb[5]
                w.Mt[a, b] = s
                w.Mt[b, a] = s
        w.Mt[a, a] += cd.armature[a]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _projection(cd, w):
    """``w.S`` (nv, na) at the last closure and the factor ``F`` with ``c_p = −F K̇Q̇``.

    Square ``K_p``: ``S_p = −K_p⁻¹ K_a`` (``F`` = the Cholesky factor of ``K_p K_pᵀ`` in ``w.G``,
    applied as ``K_pᵀ (K_p K_pᵀ)⁻¹``). With idle freedoms, the passive velocity of least kinetic
    energy: ``S_p = −W⁻¹ M_pa + Y G⁻¹ (K_p W⁻¹ M_pa − K_a)`` with ``W = M_pp``, ``Y = W⁻¹ K_pᵀ``,
    ``G = K_p Y``; ``c_p = −Y G⁻¹ K̇Q̇``. Needs ``w.Mt`` when idle. Returns False if singular.
    """
    nr, npas, na = cd.rows.size, cd.pas.size, cd.act.size
    S = w.S
    S[:, :] = 0.0
    for a in range(na):
        S[cd.act[a], a] = 1.0
    if npas == 0:
        return True
    G, Y, B = w.G, w.Y, w.B
    if cd.idle == 0:
        # G = K_p K_pᵀ, then S_p = −K_pᵀ G⁻¹ K_a
        _gram(cd, w.K, G)
        for a in range(nr):
            for c in range(na):
                w.ra[a, c] = w.K[cd.rows[a], cd.act[c]]
        if not _cholesky(G, nr):
            return False
        _chol_solve_cols(G, nr, w.ra)
        for k in range(npas):
            for c in range(na):
                s = 0.0
                for a in range(nr):
                    s += w.K[cd.rows[a], cd.pas[k]] * w.ra[a, c]
                S[cd.pas[k], c] = -s
        return True
    W, par = w.W, cd.pas_parent
    for k in range(npas):
        for l in range(k + 1):
            W[k, l] = w.Mt[cd.pas[k], cd.pas[l]]
        W[k, k] += 1e-12 * (1.0 + w.Mt[cd.pas[k], cd.pas[k]])
    if not _ltl(W, par, npas):
        return False
    col = w.x
    for c in range(na):  # B = W⁻¹ M_pa
        for k in range(npas):
            col[k] = w.Mt[cd.pas[k], cd.act[c]]
        _ltl_solve(W, par, npas, col)
        for k in range(npas):
            B[k, c] = col[k]
    for a in range(nr):  # Y = W⁻¹ K_pᵀ, column by column from each row's nonzeros
        ra = cd.rows[a]
        for k in range(npas):
            col[k] = 0.0
        for i in range(cd.row_nnz[a]):
            k = cd.row_nz[a, i]
            col[k] = w.K[ra, cd.pas[k]]
        _ltl_solve(W, par, npas, col)
        for k in range(npas):
            Y[k, a] = col[k]
    for a in range(nr):
        ra = cd.rows[a]
        for b in range(a + 1):
            s = 0.0
            for i in range(cd.row_nnz[a]):
                k = cd.row_nz[a, i]
                s += w.K[ra, cd.pas[k]] * Y[k, b]
            G[a, b] = s
        for c in range(na):  # K_p W⁻¹ M_pa − K_a
            s = -w.K[ra, cd.act[c]]
            for i in range(cd.row_nnz[a]):
                k = cd.row_nz[a, i]
                s += w.K[ra, cd.pas[k]] * B[k, c]
            w.ra[a, c] = s
    if not _cholesky(G, nr):
        return False
    _chol_solve_cols(G, nr, w.ra)
    for k in range(npas):
        for c in range(na):
            s = -B[k, c]
            for a in range(nr):
                s += Y[k, a] * w.ra[a, c]
            S[cd.pas[k], c] = s
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False, inline="always")
def _motion_cross(V, m, out):
    """``out = V × m`` for motions ``(v, ω)``: ``(ω × m_v + v × m_ω, ω × m_ω)``."""
    v0, v1, v2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
    out[0] = w1 * m[2] - w2 * m[1] + v1 * m[5] - v2 * m[4]
    out[1] = w2 * m[0] - w0 * m[2] + v2 * m[3] - v0 * m[5]
    out[2] = w0 * m[1] - w1 * m[0] + v0 * m[4] - v1 * m[3]
    out[3] = w1 * m[5] - w2 * m[4]
    out[4] = w2 * m[3] - w0 * m[5]
    out[5] = w0 * m[4] - w1 * m[3]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _bias(cd, w, qd, payload, gravity, out):
    """``out = Sᵀ (RNEA(Q, S q̇, c) + armature·c)``: the actuated bias [N·m] at the last closure and
    projection (``w.Mt`` and ``w.Ic`` must hold this closure's composite inertias), with gravity
    if ``gravity``. ``w.c`` ends holding ``c``."""
    nj, nv, na = cd.parent.size, cd.nv, cd.act.size
    Qd, V, A, F = w.Qd, w.V, w.A, w.F
    for v in range(nv):
        s = 0.0
        for a in range(na):
            s += w.S[v, a] * qd[a]
        Qd[v] = s
    tmp, hw, hv, I = w.v6[0], w.v6[1], w.v6[2], w.v13
    for j in range(nj):  # velocities and accelerations at Q̈ = 0 (without gravity)
        par = cd.parent[j]
        for k in range(6):
            V[j, k] = V[par, k] if par >= 0 else 0.0
            A[j, k] = A[par, k] if par >= 0 else 0.0
        v0 = cd.iv[j]
        nvj = 3 if cd.kind[j] == 2 else 1
        for c in range(nvj):
            for k in range(6):
                V[j, k] += w.cols[v0 + c, k] * Qd[v0 + c]
        for c in range(nvj):
            _motion_cross(V[j], w.cols[v0 + c], tmp)
            for k in range(6):
                A[j, k] += tmp[k] * Qd[v0 + c]
    # K̇ Q̇ on the loop rows: classical accelerations of the loop points
    Rf, xf = w.m3[3], w.v3[2]
    for i in range(cd.loop_size.size):
        r0 = cd.loop_row[i]
        for k in range(cd.loop_size[i]):
            w.drift[r0 + k] = 0.0
        for s in range(2):
            j = cd.loop_joint[i, s]
            if j < 0:
                continue
            sign = 1.0 if s == 0 else -1.0
            _frame(cd, w.R, w.p, j, cd.loop_R[i, s], cd.loop_p[i, s], Rf, xf)
            Vj, Aj = V[j], A[j]
            ux = Vj[0] + Vj[4] * xf[2] - Vj[5] * xf[1]
            uy = Vj[1] + Vj[5] * xf[0] - Vj[3] * xf[2]
            uz = Vj[2] + Vj[3] * xf[1] - Vj[4] * xf[0]
            w.drift[r0] += sign * (Aj[0] + Aj[4] * xf[2] - Aj[5] * xf[1] + Vj[4] * uz - Vj[5] * uy)
            w.drift[r0 + 1] += sign * (Aj[1] + Aj[5] * xf[0] - Aj[3] * xf[2] + Vj[5] * ux - Vj[3] * uz)
            w.drift[r0 + 2] += sign * (Aj[2] + Aj[3] * xf[1] - Aj[4] * xf[0] + Vj[3] * uy - Vj[4] * ux)
            if cd.loop_size[i] == 6:
                for k in range(3):
                    w.drift[r0 + 3 + k] += sign * Aj[3 + k]
    # c: zero on the actuated rows, c_p = −F K̇Q̇
    c = w.c
    for v in range(nv):
        c[v] = 0.0
    nr, npas = cd.rows.size, cd.pas.size
    if npas > 0 and nr > 0:
        lam = w.y
        for a in range(nr):
            lam[a] = w.drift[cd.rows[a]]
        _chol_solve(w.G, nr, lam)  # G⁻¹ K̇Q̇, G's factor left by _projection
        for k in range(npas):
            s = 0.0
            if cd.idle == 0:
                for a in range(nr):
                    s += w.K[cd.rows[a], cd.pas[k]] * lam[a]
            else:
                for a in range(nr):
                    s += w.Y[k, a] * lam[a]
            c[cd.pas[k]] = -s
    # RNEA: A += (S columns)·c along the tree, plus the base's −g; forces back to the base
    g = cd.gravity
    for j in range(nj):
        par = cd.parent[j]
        for k in range(6):
            tmp[k] = F[par, k] if par >= 0 else 0.0  # F holds the c-part of the accelerations for now
        v0 = cd.iv[j]
        for cc in range(3 if cd.kind[j] == 2 else 1):
            for k in range(6):
                tmp[k] += w.cols[v0 + cc, k] * c[v0 + cc]
        for k in range(6):
            F[j, k] = tmp[k]
    for j in range(nj):
        for k in range(6):
            tmp[k] = A[j, k] + F[j, k]
        if gravity:
            for k in range(3):
                tmp[k] -= g[k]
        _body_inertia(cd, w, j, payload, I)
        _apply_inertia(I, tmp, hw)
        _apply_inertia(I, V[j], hv)
        Vj = V[j]
        # f = I a + V ×* (I V), V ×* h = (ω × h_lin, v × h_lin + ω × h_ang)
        F[j, 0] = hw[0] + Vj[4] * hv[2] - Vj[5] * hv[1]
        F[j, 1] = hw[1] + Vj[5] * hv[0] - Vj[3] * hv[2]
        F[j, 2] = hw[2] + Vj[3] * hv[1] - Vj[4] * hv[0]
        F[j, 3] = hw[3] + Vj[1] * hv[2] - Vj[2] * hv[1] + Vj[4] * hv[5] - Vj[5] * hv[4]
        F[j, 4] = hw[4] + Vj[2] * hv[0] - Vj[0] * hv[2] + Vj[5] * hv[3] - Vj[3] * hv[5]
        F[j, 5] = hw[5] + Vj[0] * hv[1] - Vj[1] * hv[0] + Vj[3] * hv[4] - Vj[4] * hv[3]
    for j in range(nj - 1, -1, -1):
        par = cd.parent[j]
        if par >= 0:
            for k in range(6):
                F[par, k] += F[j, k]
    tt = w.tau_t
    for v in range(nv):
        cv, f = w.cols[v], F[cd.vjoint[v]]
        tt[v] = cv[0] * f[0] + cv[1] * f[1] + cv[2] * f[2] + cv[3] * f[3] + cv[4] * f[4] + cv[5] * f[5]
        tt[v] += cd.armature[v] * c[v]
    for a in range(na):
        s = 0.0
        for v in range(nv):
            s += w.S[v, a] * tt[v]
        out[a] = s


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _project_mass(cd, w, M):
    """``M = Sᵀ M_t S`` (na, na), exactly symmetric."""
    na, nv = cd.act.size, cd.nv
    for a in range(na):
        for b in range(a + 1):
            s = 0.0
            for u in range(nv):
                Su = w.S[u, a]
                if Su == 0.0:
                    continue
                t = 0.0
                for v in range(nv):
                    t += w.Mt[u, v] * w.S[v, b]
                s += Su * t
            M[a, b] = s
            M[b, a] = s


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _prepare(cd, w, q, payload):
    """Closure, tree mass matrix and projection at ``q``; False if the loops or a solve failed."""
    if not chain_close(cd, w, q):
        return False
    _tree_mass(cd, w, payload)
    if not _projection(cd, w):
        w.ok[0] = 0.0
        w.ok[1] = 0.0
        return False
    w.ok[1] = 1.0
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_mass_bias(cd, w, q, qd, payload, M, h):
    """``M(q)`` [kg·m²] and ``h = C q̇ + G`` [N·m] of the chain carrying ``payload`` [kg]; False on failure."""
    if not _prepare(cd, w, q, payload):
        return False
    _project_mass(cd, w, M)
    _bias(cd, w, qd, payload, True, h)
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_accel(cd, w, q, qd, tau, payload, a):
    """Joint acceleration ``a = M⁻¹ (τ − h)`` [rad/s², m/s²] under actuator forces ``tau`` [N·m, N]."""
    M, h = w.M, w.h
    if not chain_mass_bias(cd, w, q, qd, payload, M, h):
        return False
    na = cd.act.size
    for i in range(na):
        a[i] = tau[i] - h[i]
    if not _cholesky(M, na):
        return False
    _chol_solve(M, na, a)
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_terms(cd, w, q, qd, payload, M, C, G):
    """``M(q)``, the Christoffel ``C(q, q̇)`` [N·m·s/rad] and ``G(q)`` [N·m]; False on failure.

    ``C y = b(q̇, y)`` with ``b(x, y) = ½ (h_v(x + y) − h_v(x) − h_v(y))`` and ``h_v`` the
    velocity part of the bias, which is a quadratic form in the rate: exact up to rounding.
    """
    if not _prepare(cd, w, q, payload):
        return False
    _project_mass(cd, w, M)
    na = cd.act.size
    z = w.h
    for i in range(na):
        z[i] = 0.0
    _bias(cd, w, z, payload, True, G)
    hq, x, h1, h2 = w.vn[0], w.vn[1], w.vn[2], w.vn[3]
    _bias(cd, w, qd, payload, False, hq)
    s = 0.0
    for i in range(na):
        s = max(s, abs(qd[i]))
    s = max(s, 1.0)
    for j in range(na):
        for i in range(na):
            x[i] = qd[i]
            z[i] = 0.0
        x[j] += s
        z[j] = s
        _bias(cd, w, x, payload, False, h1)
        _bias(cd, w, z, payload, False, h2)
        for i in range(na):
            C[i, j] = 0.5 * (h1[i] - hq[i] - h2[i]) / s
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_point(cd, w, out):
    """Position [m] of the payload frame (the base origin without one) at the last closure."""
    j = cd.pay_joint
    if j < 0:
        out[:] = 0.0
        return
    for a in range(3):
        out[a] = w.p[j, a] + w.R[j, a, 0] * cd.pay_p[0] + w.R[j, a, 1] * cd.pay_p[1] + w.R[j, a, 2] * cd.pay_p[2]


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_point_state(cd, w, q, qd, x, xd):
    """Position ``x`` [m] and velocity ``xd`` [m/s] of the payload frame at ``(q, q̇)`` (zeros without one)."""
    if not _prepare(cd, w, q, 0.0):
        return False
    chain_point(cd, w, x)
    for a in range(3):
        xd[a] = 0.0
    j = cd.pay_joint
    if j < 0:
        return True
    for v in range(cd.nv):
        if not cd.support[j, v]:
            continue
        s = 0.0
        for b in range(cd.act.size):
            s += w.S[v, b] * qd[b]
        c = w.cols[v]
        xd[0] += s * (c[0] + c[4] * x[2] - c[5] * x[1])
        xd[1] += s * (c[1] + c[5] * x[0] - c[3] * x[2])
        xd[2] += s * (c[2] + c[3] * x[1] - c[4] * x[0])
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy", _nrt=False)
def chain_point_states(cd, w, q, qd, X, Xd):
    """:func:`chain_point_state` for every row of ``q``, ``qd`` (m, na) into ``X``, ``Xd`` (m, 3); the
    index of the first row whose loops did not close, else −1."""
    for k in range(q.shape[0]):
        if not chain_point_state(cd, w, q[k], qd[k], X[k], Xd[k]):
            return k
    return -1
