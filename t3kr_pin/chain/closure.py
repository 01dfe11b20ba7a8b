"""Loop closure of a closed-chain model: position, velocity and acceleration level.

With tree coordinates ``Q`` (all joints, passive included) and actuated coordinates
``q``, the loops impose ``Φ(Q) = 0`` and, differentiated, ``K(Q) Q̇ = 0`` with the
constraint Jacobian ``K``. Splitting ``K = [K_a K_p]`` into actuated and passive
columns, every admissible velocity is ``Q̇ = S q̇`` with

    S = [I ; −K_p⁻¹ K_a]                      (rows ordered as the tree's velocity vector)

and every admissible acceleration ``Q̈ = S q̈ + c`` with ``c = [0 ; −K_p⁻¹ K̇ Q̇]``.
All vectors are expressed in the base (world) frame: loop rows compare the two frames'
positions (and, for ``6d`` loops, orientations) in ``LOCAL_WORLD_ALIGNED`` axes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from t3kr_pin.chain.model import ClosedChainModel
from t3kr_pin.errors import LoopClosureError

__all__ = ["ClosedChain"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ClosedChain:
    """Closure solver and velocity/acceleration maps of a :class:`ClosedChainModel`.

    Args:
        chain: The loaded model.
        seed: Optional ``seed(q) -> Q`` giving a tree configuration close to (or on) the
            closure of actuated angles ``q`` [rad]; without it, Newton starts from the
            guess given to :meth:`closure` (default: the neutral tree with the home angles).
        seed_is_exact: The seed is a closed-form closure (tested to close the loops);
            :meth:`closure` with ``verify=False`` then returns it without a residual check.
    """

    def __init__(
        self,
        chain: ClosedChainModel,
        seed: Callable[[np.ndarray], np.ndarray] | None = None,
        seed_is_exact: bool = False,
    ):
        self.chain = chain
        self.model = chain.model
        self.data = self.model.createData()
        self.seed = seed
        self.seed_is_exact = bool(seed_is_exact and seed is not None)
        nv = self.model.nv
        self.idx_v_act = chain.idx_v
        self.idx_q_act = chain.idx_q
        self.idx_v_pas = np.setdiff1d(np.arange(nv), chain.idx_v)
        self.n_act = len(chain.idx_v)
        if chain.home_tree is not None:  # the closed home the loader found
            self._Q_home = np.array(chain.home_tree, dtype=float)
        else:
            self._Q_home = pin.neutral(self.model)
            self._Q_home[self.idx_q_act] = chain.home
        self._rows = []
        r = 0
        for lp in chain.loops:
            self._rows.append((lp, slice(r, r + lp.size)))
            r += lp.size
        self.nc = r
        self._zero_v = np.zeros(nv)
        self._cdatas, self._cdyn_data = None, None  # constraintDynamics' data, made on first use
        self._S = np.zeros((nv, self.n_act))
        self._S[self.idx_v_act, np.arange(self.n_act)] = 1.0
        # the size of a restart's random move per passive velocity: 0.3 rad for a rotation (revolute,
        # ball), 0.03 m for a translation; applied through pin.integrate (ball joints are quaternions)
        v_prism = set()
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            if jm.shortname().startswith("JointModelP"):
                v_prism.update(range(jm.idx_v, jm.idx_v + jm.nv))
        self._restart_scale_all = np.array([0.03 if i in v_prism else 0.3 for i in range(nv)])
        self._restart_scale = self._restart_scale_all[self.idx_v_pas]

    # ---- position level --------------------------------------------------------------
    def residual(self, Q: np.ndarray) -> np.ndarray:
        """Loop-closure residual ``Φ(Q)`` [m, rad], shape ``(nc,)``."""
        pin.framesForwardKinematics(self.model, self.data, Q)
        return self._residual_from_frames()

    def _residual_from_frames(self) -> np.ndarray:
        out = np.empty(self.nc)
        for lp, sl in self._rows:
            M1, M2 = self.data.oMf[lp.frame1_id], self.data.oMf[lp.frame2_id]
            out[sl.start : sl.start + 3] = M1.translation - M2.translation
            if lp.size == 6:
                out[sl.start + 3 : sl.stop] = pin.log3(M1.rotation @ M2.rotation.T)
        return out

    def closure(
        self,
        q: np.ndarray,
        tol: float = 1e-12,
        max_iter: int = 200,
        verify: bool = True,
        Q0: np.ndarray | None = None,
        restarts: int = 0,
        seed: int = 0,
    ) -> np.ndarray:
        """Tree configuration ``Q`` closing every loop for actuated angles ``q`` [rad].

        Levenberg–Marquardt on the passive coordinates (see :meth:`_levenberg_marquardt`), from
        ``seed(q)`` if a seed was given, else from ``Q0`` (default: the neutral tree with the home
        angles). A step is taken only if it lowers ``‖Φ‖₂`` (halving it up to 12 times, then
        raising the damping), so the residual never grows and the iterate returned or reported is
        the best one reached. ``restarts`` further attempts start from the best point moved by up
        to 0.3 rad / 0.03 m at random (``seed``); the result depends on the arguments only. The
        returned ``Q`` has ``‖Φ(Q)‖∞ < tol`` [m, rad]. With ``verify=False`` and an exact seed,
        the seed is returned unchecked (hot path).

        Raises:
            LoopClosureError: no closure within ``max_iter`` steps per attempt; names ``q``, the best
                residual reached and the loop that is farthest from closing there.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self.idx_q_act),) or not np.all(np.isfinite(q)):
            what = "base pose (7) and actuated values" if self.chain.floating_base else "actuated values"
            raise LoopClosureError(
                f"{self.chain.source}: closure expects {len(self.idx_q_act)} finite {what}, got {q!r}"
            )
        if self.chain.floating_base and abs(np.linalg.norm(q[3:7]) - 1.0) > 1e-9:
            raise LoopClosureError(
                f"{self.chain.source}: the base orientation {q[3:7]!r} is not a unit quaternion (x, y, z, w); |q| = "
                f"{np.linalg.norm(q[3:7]):.6g}"
            )
        if self.seed_is_exact and not verify:
            return self.seed(q)
        if self.seed is not None:
            Q = self.seed(q)
        else:
            Q = np.array(self._Q_home if Q0 is None else Q0, dtype=float)
            if Q.shape != (self.model.nq,):
                raise LoopClosureError(f"{self.chain.source}: Q0 must have {self.model.nq} tree coordinates, got shape {Q.shape}")
        Q[self.idx_q_act] = q
        if self.nc == 0:
            return Q
        best = (np.inf, Q)
        rng = np.random.default_rng(seed)
        for attempt in range(restarts + 1):
            if attempt:
                move = self._zero_v.copy()
                move[self.idx_v_pas] = rng.uniform(-1.0, 1.0, self.idx_v_pas.size) * self._restart_scale
                Q = pin.integrate(self.model, best[1], move)
            Q, done = self._levenberg_marquardt(Q, tol, max_iter)
            err = float(np.max(np.abs(self.residual(Q))))
            if err < best[0]:
                best = (err, Q)
            if done:
                return Q
        err, Q = best
        raise LoopClosureError(
            f"{self.chain.source}: the loops cannot be closed for actuated q = "
            f"{np.array2string(q, precision=5)}: best residual {err:.3e} (tolerance {tol:g}) after "
            f"{max_iter} Levenberg-Marquardt steps x {restarts + 1} attempt(s); {self._worst_loop(Q)}. "
            "The configuration is unreachable, or the loop frames do not match."
        )

    def _worst_loop(self, Q: np.ndarray) -> str:
        """``worst loop A = B (kind, residual)`` at ``Q``, for error messages."""
        r = self.residual(Q)
        worst, size = max(((lp, float(np.max(np.abs(r[sl])))) for lp, sl in self._rows), key=lambda x: x[1])
        return f"worst loop {worst.frame1} = {worst.frame2} ({worst.kind}, {size:.3e})"

    def nearest_closure(
        self, Q0: np.ndarray | None = None, tol: float = 1e-12, max_iter: int = 200, restarts: int = 8, seed: int = 0
    ) -> np.ndarray:
        """The closed tree configuration nearest to ``Q0``, every coordinate free (motors included).

        Nearest in the tree's tangent space with unit weights (rad for rotations, m for
        translations): ``min ‖Q ⊖ Q0‖²`` subject to ``Φ(Q) = 0``, as the collection's closed-loop
        inverse kinematics finds a closed configuration near its neutral one. Levenberg–Marquardt
        on all coordinates closes the loops from ``Q0`` (its small-damping steps are minimum-norm);
        then the gap ``Q0 ⊖ Q``'s part along the closed set (the null space of the residual
        Jacobian) is stepped and the loops closed again, until that part is below 1e-10 (the
        first-order condition of the nearest point: the gap is normal to the closed set).
        ``restarts`` further attempts start from ``Q0`` moved at random (``seed``) when the
        loops do not close.

        Args:
            Q0: Tree configuration to start from (default: the neutral tree with the home values).
            tol: Closure tolerance ``‖Φ‖∞`` [m, rad].
            max_iter: Levenberg–Marquardt steps per closing.
            restarts: Further random starts if the first does not close.
            seed: Seed of the restarts' moves.

        Raises:
            LoopClosureError: the loops close from none of the starts; names the best residual and
                the loop farthest from closing there.
        """
        Q0 = np.array(self._Q_home if Q0 is None else Q0, dtype=float)
        if Q0.shape != (self.model.nq,) or not np.all(np.isfinite(Q0)):
            raise LoopClosureError(f"{self.chain.source}: Q0 must have {self.model.nq} finite tree coordinates, got {Q0!r}")
        if self.nc == 0:
            return Q0
        every = np.arange(self.model.nv)
        rng = np.random.default_rng(seed)
        best = (np.inf, Q0)
        for attempt in range(restarts + 1):
            start = Q0 if attempt == 0 else pin.integrate(self.model, Q0, rng.uniform(-1, 1, self.model.nv) * self._restart_scale_all)
            Q, done = self._levenberg_marquardt(start, tol, max_iter, every)
            if done:
                break
            err = float(np.max(np.abs(self.residual(Q))))
            if err < best[0]:
                best = (err, Q)
        else:
            err, Q = best
            raise LoopClosureError(
                f"{self.chain.source}: the loops cannot be closed anywhere near Q0 with every coordinate free: best "
                f"residual {err:.3e} (tolerance {tol:g}) over {restarts + 1} start(s); {self._worst_loop(Q)}"
            )
        for _ in range(100):  # slide along the closed set towards Q0
            gap = pin.difference(self.model, Q, Q0)
            K = self._residual_jacobian(Q)
            along = gap - np.linalg.pinv(K, rcond=1e-10) @ (K @ gap)
            if np.linalg.norm(along) < 1e-10:
                break
            for _ in range(20):
                Qn, done = self._levenberg_marquardt(pin.integrate(self.model, Q, along), tol, max_iter, every)
                if done and np.linalg.norm(pin.difference(self.model, Qn, Q0)) < np.linalg.norm(gap):
                    break
                along = 0.5 * along
            else:
                break  # no shorter closed configuration along the set: Q is the nearest found
            Q = Qn
        return Q

    def _levenberg_marquardt(
        self, Q: np.ndarray, tol: float, max_iter: int, columns: np.ndarray | None = None
    ) -> tuple[np.ndarray, bool]:
        """``(Q, converged)``: damped Gauss–Newton steps that never increase ``‖Φ‖₂``.

        Levenberg's damping ``(KᵀK + λI) δ = −Kᵀ Φ`` on the passive coordinates (or on the
        velocity ``columns`` given: all of them for :meth:`nearest_closure`), with the exact
        residual Jacobian (:meth:`_residual_jacobian`) and Nielsen's update of ``λ`` from the ratio
        of the actual to the predicted decrease. A full step that does not lower the residual is
        searched back (halving, up to 12 times); a step found that way is taken but counts as a
        poor prediction (``λ`` grows), and if none lowers the residual ``λ`` grows and the step is
        recomputed. Marquardt's diagonal scaling, used before, let λ fall while the steps crawled
        along a near-singular direction (collection robots whose neutral pose is far from closed).
        """
        r = self.residual(Q)
        f = float(r @ r)
        lam, nu = 1e-6, 2.0
        dv = self._zero_v.copy()
        cols = self.idx_v_pas if columns is None else columns
        n = len(cols)
        for _ in range(max_iter):
            if np.max(np.abs(r)) < tol:
                return Q, True
            Kp = self._residual_jacobian(Q)[:, cols]
            A = Kp.T @ Kp
            g = Kp.T @ r
            while True:
                step = np.linalg.solve(A + lam * np.eye(n), -g)
                predicted = -float(2.0 * g @ step + step @ A @ step)  # decrease of ‖Φ‖² the linear model predicts
                alpha, accepted = 1.0, False
                for _ in range(13):
                    dv[cols] = alpha * step
                    Qn = pin.integrate(self.model, Q, dv)
                    rn = self.residual(Qn)
                    fn = float(rn @ rn)
                    if fn < f:
                        accepted = True
                        break
                    alpha *= 0.5
                if accepted:
                    break
                lam, nu = lam * nu, nu * 2.0
                if lam > 1e15:  # no descent direction left: a local minimum of the residual
                    return Q, False
            rho = (f - fn) / predicted if alpha == 1.0 and predicted > 0 else 0.0
            if rho > 0:
                lam, nu = lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 2.0
            else:
                lam, nu = lam * nu, nu * 2.0
            lam = min(max(lam, 1e-15), 1e15)
            Q, r, f = Qn, rn, fn
        return Q, bool(np.max(np.abs(r)) < tol)

    def _residual_jacobian(self, Q: np.ndarray) -> np.ndarray:
        """``∂Φ/∂Q`` (nc, nv) away from closure, for the closure's Gauss–Newton steps.

        Equal to ``K`` on a closed configuration. Off it, a 6-D loop's rotation rows are the
        derivative of ``log3(R)`` with ``R = R₁ R₂ᵀ``: ``Ṙ = [ω₁ − R ω₂]× R``, so the rows are
        ``Jlog3(R) (R₂ R₁ᵀ J₁ − J₂)``, not ``J₁ − J₂`` (their value at ``R = I``), so that the
        Gauss–Newton model is right for frames that start far apart in orientation (1–3 rad, as
        in URDFs whose neutral pose is not the assembled one).
        """
        return self._jacobian_computed(Q, exact_rotation=True)

    # ---- velocity level ---------------------------------------------------------------
    def constraint_jacobian(self, Q: np.ndarray) -> np.ndarray:
        """``K(Q)``, shape ``(nc, nv)``: loop-row velocities in base-frame axes."""
        return self._jacobian_computed(Q)

    def _jacobian_computed(self, Q: np.ndarray, exact_rotation: bool = False) -> np.ndarray:
        """``K(Q)``; with ``exact_rotation`` a 6-D loop's rotation rows are ``∂ log3(R₁R₂ᵀ)/∂Q``
        (see :meth:`_residual_jacobian`) instead of their value at closure, ``J₁ − J₂``."""
        pin.computeJointJacobians(self.model, self.data, Q)
        if exact_rotation:
            pin.updateFramePlacements(self.model, self.data)
        K = np.empty((self.nc, self.model.nv))
        for lp, sl in self._rows:
            J1 = pin.getFrameJacobian(self.model, self.data, lp.frame1_id, _LWA)
            J2 = pin.getFrameJacobian(self.model, self.data, lp.frame2_id, _LWA)
            K[sl] = J1[: lp.size] - J2[: lp.size]
            if exact_rotation and lp.size == 6:
                R = self.data.oMf[lp.frame1_id].rotation @ self.data.oMf[lp.frame2_id].rotation.T
                K[sl.start + 3 : sl.stop] = pin.Jlog3(R) @ (R.T @ J1[3:] - J2[3:])
        return K

    def projection(self, Q: np.ndarray) -> np.ndarray:
        """``S(Q)`` with ``Q̇ = S q̇``, shape ``(nv, n_act)``."""
        return self.projection_and_factor(Q)[0]

    def projection_and_factor(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``(S, K_p⁺)``: the projection and the (pseudo-)inverse of the passive block of ``K``.

        ``K_p⁺`` [shape ``(n_passive, nc)``, ``None`` without loops] is what
        :meth:`acceleration_correction` and :meth:`projection_derivative` need at the same ``Q``.
        With idle freedoms (``chain.idle``) the passive velocity is the one with no idle momentum
        (see :meth:`_idle_projection`); :meth:`projection_derivative` then leaves out the rate of
        change of that choice. What it leaves out is an idle motion, which ``Sᵀ M`` annihilates,
        so the actuated C ``Sᵀ (C_tree S + M Ṡ)`` is exact all the same (tested: ``Ṁ − 2C`` skew).
        """
        if self.nc == 0:
            return self._S.copy(), None
        K = self._jacobian_computed(Q)
        S = self._S.copy()
        Kp = K[:, self.idx_v_pas]
        Ka = K[:, self.idx_v_act]
        if self.chain.idle:
            return self._idle_projection(Q, Kp, Ka)
        Kp_inv = np.linalg.inv(Kp) if Kp.shape[0] == Kp.shape[1] else np.linalg.pinv(Kp, rcond=1e-10)
        S[self.idx_v_pas] = -(Kp_inv @ Ka)
        return S, Kp_inv

    def _idle_projection(self, Q, Kp, Ka):
        """``(S, factor)`` with idle freedoms: of the passive velocities that close the loops, the one with
        no idle momentum (orthogonal to the idle motions in the kinetic-energy metric, ``Nᵀ M Q̇ = 0``).

        Then ``Sᵀ M N = 0``: the actuated equations do not see the idle motions' accelerations, so
        the actuated dynamics equal the tree's constrained dynamics at that velocity whatever the idle
        inertia (Euclidean minimum norm would couple them through it). ``factor`` is
        ``P_pp K_p⁺`` with ``P = I − N (Nᵀ M N)⁺ Nᵀ M``.
        """
        _, sv, vt = np.linalg.svd(Kp)
        rank = int(np.sum(sv > 1e-10 * max(sv[0], 1e-300))) if sv.size else 0
        Np = vt[rank:].T  # passive rows of the idle motions at this Q, (n_passive, k)
        Kp_inv = np.linalg.pinv(Kp, rcond=1e-10)
        S = self._S.copy()
        Mt = np.array(pin.crba(self.model, self.data, Q))
        Mt = np.triu(Mt) + np.triu(Mt, 1).T
        M_pp = Mt[np.ix_(self.idx_v_pas, self.idx_v_pas)]
        M_pa = Mt[np.ix_(self.idx_v_pas, self.idx_v_act)]
        # (Nᵀ M N)⁺ on the idle motions that carry inertia; one that carries none (a massless link
        # turning) has M N = 0 and is left as the Euclidean minimum norm leaves it
        w, V = np.linalg.eigh(Np.T @ M_pp @ Np)
        keep = w > 1e-12 * max(float(np.abs(Mt).max()), 1e-300)
        G = (V[:, keep] / w[keep]) @ V[:, keep].T
        P_pp = np.eye(len(self.idx_v_pas)) - Np @ G @ Np.T @ M_pp
        factor = P_pp @ Kp_inv
        S[self.idx_v_pas] = -(Np @ G @ Np.T @ M_pa) - factor @ Ka
        return S, factor

    def constraint_dynamics(self, Q: np.ndarray, Qd: np.ndarray, tau, proximal: bool = False) -> np.ndarray:
        """Actuated accelerations [rad/s², m/s²] from Pinocchio's ``constraintDynamics`` at the tree state ``(Q, Q̇)``.

        ``tau`` [N·m, N] acts on the actuated (given) coordinates, zero elsewhere; Pinocchio solves
        the constrained tree dynamics itself, idle freedoms included. ``proximal`` uses its proximal
        solver (``ProximalSettings(1e-14, 1e-10, 200)``), needed when loop rows are redundant
        (planar loops); a tree whose mass matrix is singular (a massless moving link) has no answer.
        """
        if self._cdatas is None:
            self._cdatas = pin.StdVec_RigidConstraintData()
            for cm in self.chain.constraint_models:
                self._cdatas.append(cm.createData())
            self._cdyn_data = self.model.createData()
            pin.initConstraintDynamics(self.model, self._cdyn_data, self.chain.constraint_models, self._cdatas)
        tau_tree = np.zeros(self.model.nv)
        tau_tree[self.idx_v_act] = tau
        args = (self.model, self._cdyn_data, Q, Qd, tau_tree, self.chain.constraint_models, self._cdatas)
        if proximal:
            args += (pin.ProximalSettings(1e-14, 1e-10, 200),)
        return np.array(pin.constraintDynamics(*args))[self.idx_v_act]

    # ---- acceleration level -------------------------------------------------------------
    def drift(self, Q: np.ndarray, Qd: np.ndarray) -> np.ndarray:
        """``K̇ Q̇`` [m/s², rad/s²]: loop-row accelerations at zero tree acceleration."""
        pin.forwardKinematics(self.model, self.data, Q, Qd, self._zero_v)
        out = np.empty(self.nc)
        for lp, sl in self._rows:
            a1 = pin.getFrameClassicalAcceleration(self.model, self.data, lp.frame1_id, _LWA)
            a2 = pin.getFrameClassicalAcceleration(self.model, self.data, lp.frame2_id, _LWA)
            out[sl.start : sl.start + 3] = a1.linear - a2.linear
            if lp.size == 6:
                out[sl.start + 3 : sl.stop] = a1.angular - a2.angular
        return out

    def acceleration_correction(self, Q: np.ndarray, Qd: np.ndarray, factor: np.ndarray | None = None) -> np.ndarray:
        """``c`` with ``Q̈ = S q̈ + c`` (zero on actuated rows), shape ``(nv,)`` [m/s², rad/s²].

        ``factor``: the ``K_p⁺`` of :meth:`projection_and_factor` at the same ``Q`` (computed if omitted).
        """
        c = self._zero_v.copy()
        if self.nc == 0:
            return c
        if factor is None:
            factor = self.projection_and_factor(Q)[1]
        c[self.idx_v_pas] = -(factor @ self.drift(Q, Qd))
        return c

    def jacobian_time_variation(self, Q: np.ndarray, Qd: np.ndarray) -> np.ndarray:
        """``K̇(Q, Q̇)``, shape ``(nc, nv)``."""
        Kd = np.empty((self.nc, self.model.nv))
        pin.computeJointJacobiansTimeVariation(self.model, self.data, Q, Qd)
        for lp, sl in self._rows:
            d1 = pin.getFrameJacobianTimeVariation(self.model, self.data, lp.frame1_id, _LWA)
            d2 = pin.getFrameJacobianTimeVariation(self.model, self.data, lp.frame2_id, _LWA)
            Kd[sl] = d1[: lp.size] - d2[: lp.size]
        return Kd

    def projection_derivative(
        self, Q: np.ndarray, Qd: np.ndarray, S: np.ndarray, factor: np.ndarray | None = None
    ) -> np.ndarray:
        """``Ṡ`` (time derivative of :meth:`projection` along ``Q̇ = S q̇``), shape ``(nv, n_act)``.

        ``factor``: the ``K_p⁺`` of :meth:`projection_and_factor` at the same ``Q`` (computed if omitted).
        """
        Sd = np.zeros_like(S)
        if self.nc == 0:
            return Sd
        if factor is None:
            factor = self.projection_and_factor(Q)[1]
        Kd = self.jacobian_time_variation(Q, Qd)
        Sd[self.idx_v_pas] = -(factor @ (Kd @ S))
        return Sd
