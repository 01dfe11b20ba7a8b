"""Parameter estimation for the inverse dynamic identification model (IDIM): ``y = W θ + ρ``.

* :func:`weighted_least_squares` — IDIM weighted least squares (Gautier): ordinary least squares
  first, then each joint's rows weighted by the inverse of that joint's residual standard
  deviation, with each parameter's standard deviation and relative standard deviation %σ.
* :func:`bounded_least_squares` — the same weighted problem with bounds (masses and inertias
  ≥ 0), for parameters whose physical consistency is a sign (the T3KR's lumped constants).
* :func:`consistent_chain_parameters` — the standard parameters of a chain's bodies with every
  body physically consistent: its pseudo-inertia matrix positive semidefinite (Wensing, Kim &
  Slotine, RA-L 2017), a linear matrix inequality per body, solved with cvxpy (Clarabel).

Torques [N·m] and the regressor's SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from t3kr_pin.errors import ParameterError

__all__ = ["Estimate", "weighted_least_squares", "bounded_least_squares", "consistent_chain_parameters",
           "ConsistentSolution", "pseudo_inertia", "torque_shares"]


@dataclass(frozen=True)
class Estimate:
    """A least-squares estimate of ``θ`` in ``y = W θ``.

    Attributes:
        values: ``θ̂`` (SI units of the regressor's columns).
        std: Each parameter's standard deviation (same units), from ``σ² (WᵀW)⁻¹`` of the weighted problem.
        rel_std_pct: ``100·std/|θ̂|`` [%] (infinite for a parameter estimated as 0).
        joint_std: Each joint's residual standard deviation [N·m], the weights' inverse.
        residual_rms: RMS of the unweighted residual ``y − W θ̂`` per joint [N·m].
        condition_number: 2-norm condition number of the weighted regressor with columns scaled by ``scale``.
    """

    values: np.ndarray
    std: np.ndarray
    rel_std_pct: np.ndarray
    joint_std: np.ndarray
    residual_rms: np.ndarray
    condition_number: float


def _check(W, y, joints):
    W, y = np.asarray(W, dtype=float), np.asarray(y, dtype=float)
    joints = np.asarray(joints)
    if W.ndim != 2 or y.shape != (W.shape[0],) or joints.shape != y.shape:
        raise ParameterError(f"least squares: W {W.shape}, y {y.shape}, joints {joints.shape}; expected (r, p), (r,), (r,)")
    if not (np.isfinite(W).all() and np.isfinite(y).all()):
        raise ParameterError("least squares: W or y holds a NaN or an infinity (a sample outside the model's domain?)")
    if W.shape[0] <= W.shape[1]:
        raise ParameterError(f"least squares: {W.shape[0]} rows for {W.shape[1]} parameters; expected more rows than parameters")
    return W, y, joints


def _row_weights(W, y, joints, theta):
    """1/σ_j per row: σ_j² = ‖ρ_j‖² / (r_j − p), the residual variance of joint j's rows."""
    rho = y - W @ theta
    groups = np.unique(joints)
    sigma = np.empty(groups.size)
    for g, j in enumerate(groups):
        rows = joints == j
        dof = max(int(rows.sum()) - W.shape[1], 1)
        sigma[g] = np.sqrt(np.sum(rho[rows] ** 2) / dof)
    floor = 1e-12 * max(float(np.abs(y).max()), 1.0)  # noise-free data: equal weights, not a division by 0
    sigma = np.maximum(sigma, floor)
    return 1.0 / sigma[np.searchsorted(groups, joints)], sigma


def weighted_least_squares(W, y, joints, scale=None) -> Estimate:
    """IDIM weighted least squares of ``y = W θ`` (rows of several joints), with %σ.

    Args:
        W: Regressor ``(r, p)``, full column rank (base parameters).
        y: Measured torques ``(r,)`` [N·m].
        joints: The joint of each row ``(r,)`` (each joint gets its own noise level).
        scale: Typical magnitude of each parameter (p,), for the reported condition number only
            (default 1: the regressor in SI units).

    Raises:
        ParameterError: shapes that do not match, non-finite data, fewer rows than parameters, or a rank-deficient W.
    """
    W, y, joints = _check(W, y, joints)
    p = W.shape[1]
    scale = np.ones(p) if scale is None else np.abs(np.asarray(scale, dtype=float))
    s = np.linalg.svd(W * scale, compute_uv=False)
    if s[-1] <= 1e-12 * s[0]:
        raise ParameterError(f"least squares: W is rank-deficient (cond {s[0] / max(s[-1], 1e-300):.3g}); reduce it to base parameters first")
    theta0 = np.linalg.lstsq(W, y, rcond=None)[0]
    w, sigma = _row_weights(W, y, joints, theta0)
    Ww, yw = W * w[:, None], y * w
    theta = np.linalg.lstsq(Ww, yw, rcond=None)[0]
    r = Ww.shape[0]
    var = float(np.sum((yw - Ww @ theta) ** 2)) / (r - p)
    cov = var * np.linalg.inv(Ww.T @ Ww)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(divide="ignore"):
        rel = np.where(theta != 0, 100.0 * std / np.abs(theta), np.inf)
    rho = y - W @ theta
    rms = np.array([np.sqrt(np.mean(rho[joints == j] ** 2)) for j in np.unique(joints)])
    sw = np.linalg.svd(Ww * scale, compute_uv=False)
    return Estimate(theta, std, rel, sigma, rms, float(sw[0] / sw[-1]))


def bounded_least_squares(W, y, joints, lower, upper) -> np.ndarray:
    """``θ`` minimising the IDIM-weighted residual within bounds (scipy's ``lsq_linear``), e.g. masses ≥ 0.

    The weights are those of :func:`weighted_least_squares` (each joint's residual level).

    Args:
        W, y, joints: As for :func:`weighted_least_squares`.
        lower, upper: Bounds on each parameter (``-inf``/``inf`` for none).
    """
    W, y, joints = _check(W, y, joints)
    theta0 = np.linalg.lstsq(W, y, rcond=None)[0]
    w, _ = _row_weights(W, y, joints, theta0)
    res = scipy.optimize.lsq_linear(W * w[:, None], y * w, bounds=(lower, upper), method="bvls", tol=1e-12)
    return res.x


def torque_shares(W, theta) -> np.ndarray:
    """Each parameter's share of the model's torque energy, ``‖W_k θ_k‖² / Σ_k ‖W_k θ_k‖²`` (sums to 1).

    Args:
        W: Regressor ``(r, p)``; theta: parameters ``(p,)`` (SI units).
    """
    parts = np.sum((np.asarray(W) * np.asarray(theta)) ** 2, axis=0)
    return parts / parts.sum()


def pseudo_inertia(params10) -> np.ndarray:
    """The 4×4 pseudo-inertia ``[[½ tr(I)·1 − I, h], [hᵀ, m]]`` of a body's ten parameters.

    ``params10`` in Pinocchio's ``toDynamicParameters`` order: ``m``, ``h = m·c``, then
    ``Ixx, Ixy, Iyy, Ixz, Iyz, Izz`` about the frame's origin. It is positive semidefinite exactly
    when some mass distribution has these parameters (Wensing, Kim & Slotine 2017).
    """
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = params10
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


@dataclass(frozen=True)
class ConsistentSolution:
    """Standard parameters with every body physically consistent (:func:`consistent_chain_parameters`).

    Attributes:
        values: The standard parameters ``π`` (the regressor's names and units).
        residual: Weighted residual norm ``‖w ⊙ (y − W π)‖`` of this solution, relative to ``‖w ⊙ y‖``.
        residual_least_squares: The same for the unconstrained least-squares solution (its lower bound).
        min_eigenvalue: The smallest eigenvalue over the bodies' pseudo-inertia matrices [kg·m²] (≥ 0 up to the solver's tolerance).
        solver: The solver used and its status.
    """

    values: np.ndarray
    residual: float
    residual_least_squares: float
    min_eigenvalue: float
    solver: str

    @property
    def cost_pct(self) -> float:
        """How much larger the residual is than plain least squares', in percent."""
        return 100.0 * (self.residual / self.residual_least_squares - 1.0) if self.residual_least_squares > 0 else 0.0


def consistent_chain_parameters(W, y, joints, bodies: int, prior, nonnegative=(), prior_weight: float = 1e-6) -> ConsistentSolution:
    """Physically consistent standard parameters of a chain from its (full, rank-deficient) regressor.

    Minimises ``‖w ⊙ (y − W π)‖² + λ‖(π − π₀)/s‖²`` subject to each body's pseudo-inertia
    ``⪰ 0`` and ``π_k ≥ 0`` for ``nonnegative`` (rotor inertias, friction), with ``w`` the IDIM
    weights and ``λ = prior_weight·‖w ⊙ y‖²``: the small pull towards the prior ``π₀`` (e.g. the
    CAD values) picks one solution among those the data cannot tell apart (the regressor's null
    space) and barely moves the residual.

    Args:
        W: The chain regressor ``(r, p)`` (:meth:`~t3kr_pin.chain.regressor.ChainRegressor.stacked`),
            its first ``10·bodies`` columns the bodies' parameters.
        y, joints: Measured torques [N·m] and each row's joint.
        bodies: How many bodies (blocks of ten columns) lead ``W``.
        prior: ``π₀`` (p,), e.g. :meth:`~t3kr_pin.chain.regressor.ChainRegressor.standard`.
        nonnegative: Indices of further parameters that must be ≥ 0.
        prior_weight: ``λ`` relative to the weighted torque energy.

    Raises:
        ParameterError: shapes that do not match, or the solver failed.
    """
    import cvxpy as cp

    W, y, joints = _check(W, y, joints)
    prior = np.asarray(prior, dtype=float)
    p = W.shape[1]
    if prior.shape != (p,) or 10 * bodies > p:
        raise ParameterError(f"consistent_chain_parameters: prior {prior.shape}, {bodies} bodies for {p} columns")
    theta0 = np.linalg.lstsq(W, y, rcond=None)[0]
    w, _ = _row_weights(W, y, joints, theta0)
    w = w / np.sqrt(np.sum((y * w) ** 2))  # ‖w ⊙ y‖ = 1: the conic solver sees a problem of unit scale
    Ww, yw = W * w[:, None], y * w
    ls = np.linalg.lstsq(Ww, yw, rcond=None)[0]
    res_ls = float(np.linalg.norm(yw - Ww @ ls))
    # ‖Ww π − yw‖² = ‖R π − Qᵀyw‖² + const: the same problem in p rows
    Q, R = np.linalg.qr(Ww)
    z = Q.T @ yw
    s = np.maximum(np.abs(prior), 1e-3 * np.abs(prior).max(initial=1.0))
    lam = prior_weight  # ‖w ⊙ y‖² = 1
    pi = cp.Variable(p)
    cons = []
    for b in range(bodies):
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (pi[10 * b + k] for k in range(10))
        tr = 0.5 * (ixx + iyy + izz)
        J = cp.bmat([[tr - ixx, -ixy, -ixz, hx], [-ixy, tr - iyy, -iyz, hy], [-ixz, -iyz, tr - izz, hz], [hx, hy, hz, m]])
        cons.append(J >> 0)
    if len(nonnegative):
        cons.append(pi[np.asarray(nonnegative)] >= 0)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(R @ pi - z) + lam * cp.sum_squares(cp.multiply(1.0 / s, pi - prior))), cons)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as err:
        raise ParameterError(f"consistent_chain_parameters: the LMI solver failed: {err}") from None
    if pi.value is None or problem.status not in ("optimal", "optimal_inaccurate"):
        raise ParameterError(f"consistent_chain_parameters: the LMI problem ended {problem.status!r}")
    values = np.asarray(pi.value)
    eig = min(float(np.linalg.eigvalsh(pseudo_inertia(values[10 * b : 10 * b + 10]))[0]) for b in range(bodies))
    return ConsistentSolution(values, float(np.linalg.norm(yw - Ww @ values)), res_ls, eig, f"Clarabel ({problem.status})")
