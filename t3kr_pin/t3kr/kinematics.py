"""Closed-form kinematics of the T3KR: inverse and forward kinematics, J and J̇q̇.

Frames and conventions (see :mod:`t3kr_pin.params`): base frame at the centre of the
actuator circle, ``z`` up. Chain ``i`` (0-based) has its actuator at
``A_i = R·e_i`` with ``e_i = (cos θ_i, sin θ_i, 0)``, ``θ_i = i·90°``, and its axis
along ``a_i = e_i × z``. The actuated angle ``q_i`` is 0 with the rear arm horizontal
and positive when the arm rises, so the elbow is
``B_i = A_i + L (cos q_i e_i + sin q_i z)``.

The pose is ``X = (x, y, z, ψ)``: the TCP position [m] in the base frame and the
angle ψ [rad] of the nacelle's link about ``z``. Half-plate A (chains 0, 1) has its
centre at ``P + (m/2) d(ψ)``, half-plate B (chains 2, 3) at ``P − (m/2) d(ψ)``,
``d(ψ) = (cos(ψ0+ψ), sin(ψ0+ψ), 0)``; chain ``i`` attaches at ``r·e_i`` from its
half-plate's centre. Each chain closes ``|C_i − B_i| = l``.

All functions accept batches: ``X`` of shape ``(..., 4)`` and ``q`` of shape ``(..., 4)``.
"""

from __future__ import annotations

import numpy as np

from t3kr_pin.errors import ArgumentError, WorkspaceError
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr import kinematics_kernels as kk

__all__ = ["T3KRKinematics"]

_Z = np.array([0.0, 0.0, 1.0])


class T3KRKinematics:
    """Closed-form geometry of one :class:`~t3kr_pin.params.T3KRParams` set.

    Args:
        params: Geometry (SI units).
    """

    #: :class:`~t3kr_pin.t3kr.kinematics_kernels.Geometry` of this parameter set, read by the
    #: compiled kernels (set in ``__init__``).
    geometry: kk.Geometry

    #: Smallest admissible ``1 − |cos|`` of the elbow angle before a chain is declared
    #: at its serial singularity (rear arm and forearm aligned).
    SERIAL_MARGIN = 1e-3

    def __init__(self, params: T3KRParams):
        self.params = params
        th = np.arange(4) * (np.pi / 2)
        self.e = np.stack([np.cos(th), np.sin(th), np.zeros(4)], axis=1)  # radial, (4, 3)
        self.a = np.cross(self.e, _Z)  # actuator axes, (4, 3)
        self.A = params.base_radius * self.e  # actuator centres, (4, 3)
        self.side = np.array([1.0, 1.0, -1.0, -1.0])  # +1: half-plate A, -1: half-plate B
        self.offset = params.plate_radius * self.e  # attachment offsets on the plates
        self._half = 0.5 * params.psi_link_length
        self._L = params.rear_arm_length
        self._l = params.forearm_length
        self.home = np.array([0.0, 0.0, params.home_height, 0.0])
        self._offset_minus_A = self.offset - self.A
        self._side_half = self.side * self._half
        self.geometry = kk.Geometry(
            float(self._L),
            float(self._l),
            float(params.psi_link_angle),
            np.ascontiguousarray(self._side_half, dtype=float),
            np.ascontiguousarray(self._offset_minus_A, dtype=float),
            np.ascontiguousarray(self.e, dtype=float),
        )

    # ---- points ---------------------------------------------------------------
    def link_direction(self, psi):
        """Unit vector ``d(ψ)`` from half-plate B to A in the base frame, shape ``(..., 3)``."""
        ang = self.params.psi_link_angle + np.asarray(psi, dtype=float)
        return np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=-1)

    def plate_centres(self, X):
        """Centres of half-plates A and B [m], shape ``(..., 2, 3)``."""
        X = np.asarray(X, dtype=float)
        d = self.link_direction(X[..., 3]) * self._half
        P = X[..., :3]
        return np.stack([P + d, P - d], axis=-2)

    def attachment_points(self, X):
        """Forearm attachment points ``C_i`` on the half-plates [m], shape ``(..., 4, 3)``."""
        X = np.asarray(X, dtype=float)
        d = self.link_direction(X[..., 3]) * self._half
        return X[..., None, :3] + self.side[:, None] * d[..., None, :] + self.offset

    def elbow_points(self, q):
        """Elbow points ``B_i`` [m], shape ``(..., 4, 3)``."""
        q = np.asarray(q, dtype=float)
        c, s = np.cos(q)[..., None], np.sin(q)[..., None]
        return self.A + self._L * (c * self.e + s * _Z)

    # ---- inverse kinematics -----------------------------------------------------
    def _array(self, value, name: str, method: str, batch_ok: bool = True) -> np.ndarray:
        """``value`` as floats of shape ``(4,)`` (or ``(..., 4)`` if ``batch_ok``), else :class:`ArgumentError`."""
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"{method}: {name} = {value!r} is not numeric; expected 4 numbers") from None
        if a.ndim == 0 or a.shape[-1] != 4 or (not batch_ok and a.shape != (4,)):
            shape = "(4,)" if not batch_ok else "(4,) or (n, 4)"
            meaning = "poses (x, y, z [m], psi [rad])" if name.startswith("X") else "joint values, one per actuator"
            raise ArgumentError(f"{method}: {name} has shape {a.shape}; expected {shape} {meaning}")
        return a

    def inverse_kinematics(self, X):
        """Actuated angles ``q`` [rad] of pose ``X = (x, y, z, ψ)`` [m, m, m, rad].

        Branch: the elbow-out solution ``q_i = atan2(d_z, d_e) + acos(k/ρ)``, the one in
        which each elbow lies outside the line from actuator to attachment point (the
        usual Delta/Par4 working mode, arms near horizontal at the workspace centre).

        Raises:
            WorkspaceError: a chain cannot reach its attachment point, or its rear arm
                and forearm are aligned (serial singularity).
            ArgumentError: ``X`` is not of shape ``(4,)`` or ``(n, 4)``.
        """
        Xa = X = self._array(X, "X", "inverse_kinematics")
        if Xa.shape == (4,):
            q = np.empty(4)
            if kk.ik(Xa, self.geometry, self.SERIAL_MARGIN, q) < 0:
                return q
        C = self.attachment_points(X)
        D = C - self.A
        de = np.einsum("...ij,ij->...i", D, self.e)
        dz = D[..., 2]
        rho = np.hypot(de, dz)
        L, l = self._L, self._l
        k = (L * L + np.einsum("...ij,...ij->...i", D, D) - l * l) / (2.0 * L)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = k / rho
        if not np.all(np.abs(c) <= 1.0 - self.SERIAL_MARGIN):
            self._raise_unreachable(X, D, c)
        return np.arctan2(dz, de) + np.arccos(c)

    def _raise_unreachable(self, X, D, c):
        X = np.asarray(X, dtype=float)
        flat_c = np.atleast_2d(c)
        flat_X = X.reshape(-1, 4)
        flat_D = D.reshape(-1, 4, 3)
        bad = np.argwhere(~(np.abs(flat_c) <= 1.0 - self.SERIAL_MARGIN))[0]
        n, i = int(bad[0]), int(bad[1])
        dist = float(np.linalg.norm(flat_D[n, i]))
        L, l = self._L, self._l
        pose = np.array2string(flat_X[n], precision=4)
        if not np.isfinite(flat_c[n, i]):
            raise WorkspaceError(f"pose X = {pose} is not finite", chain=i)
        raise WorkspaceError(
            f"chain {i}: attachment point at {dist:.4f} m from the actuator axis centre for pose "
            f"X = {pose}; reachable (with the serial-singularity margin) only between "
            f"|L - l| = {abs(L - l):.3f} m and L + l = {L + l:.3f} m, and not on the arm's own "
            f"line (cos of the elbow angle {float(flat_c[n, i]):.4f}, limit +-{1 - self.SERIAL_MARGIN})",
            chain=i,
        )

    # ---- velocity level -----------------------------------------------------------
    def _velocity_matrices(self, q, X):
        """``A_X`` (…,4,4), ``b`` (…,4) with ``A_X Ẋ = diag(b) q̇``, and helpers."""
        C = self.attachment_points(X)
        B = self.elbow_points(q)
        w = C - B
        psi = np.asarray(X, dtype=float)[..., 3]
        ang = self.params.psi_link_angle + psi
        dp = np.stack([-np.sin(ang), np.cos(ang), np.zeros_like(ang)], axis=-1)  # d'(ψ)
        col4 = self.side * self._half * np.einsum("...ij,...j->...i", w, dp)
        AX = np.concatenate([w, col4[..., None]], axis=-1)
        qa = np.asarray(q, dtype=float)
        bprime = self._L * (-np.sin(qa)[..., None] * self.e + np.cos(qa)[..., None] * _Z)
        b = np.einsum("...ij,...ij->...i", w, bprime)
        return AX, b, w, dp, bprime

    def joint_path(self, X, Xd, Xdd, t=None):
        """``(q, q̇, q̈, cond_bound)`` along ``n`` sampled poses ``X`` moving with ``Ẋ``, ``Ẍ`` (each (n, 4)).

        :meth:`inverse_kinematics` and the joint rates and accelerations in one compiled pass (the planner's
        hot path; equal to the NumPy route of ``tests/oracles`` to rounding, tested): ``q`` [rad], ``q̇`` [rad/s], ``q̈``
        [rad/s²] (n, 4), and ``cond_bound`` (n,) ``= ‖J‖_F ‖J⁻¹‖_F ≥ cond₂(J)``, a cheap
        upper bound of the Jacobian's condition number.

        Args:
            X: Poses (n, 4) [m, m, m, rad] in the base frame.
            Xd, Xdd: Their rates [m/s, rad/s] and accelerations [m/s², rad/s²] (n, 4).
            t: The samples' times (n,) [s], to name a failing sample by its time (default: by its index).

        Raises:
            WorkspaceError: a pose is unreachable (names the sample or its time, the chain and the
                pose) or at a parallel singularity.
            ArgumentError: an array is not of shape (n, 4).
        """
        X = np.ascontiguousarray(self._array(X, "X", "joint_path"))
        Xd = np.ascontiguousarray(self._array(Xd, "Xd", "joint_path"))
        Xdd = np.ascontiguousarray(self._array(Xdd, "Xdd", "joint_path"))
        if X.ndim != 2 or Xd.shape != X.shape or Xdd.shape != X.shape:
            raise ArgumentError(
                f"joint_path: X, Xd, Xdd have shapes {X.shape}, {Xd.shape}, {Xdd.shape}; expected the same (n, 4)"
            )
        n = X.shape[0]
        q, qd, qdd, bound = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4)), np.empty(n)
        k = kk.joint_path(X, Xd, Xdd, self.geometry, self.SERIAL_MARGIN, q, qd, qdd, bound)
        if k >= 0:
            where = f"sample {k} of the path" if t is None else f"path at t = {float(t[k]):.4f} s"
            try:
                self.inverse_kinematics(X[k])  # raises the unreachable pose's own message
            except WorkspaceError as err:
                raise WorkspaceError(f"{where}: {err}", chain=err.chain) from None
            raise WorkspaceError(f"{where}: parallel singularity at X = {np.array2string(X[k], precision=4)}")
        return q, qd, qdd, bound

    def jacobian(self, q, X=None):
        """Jacobian ``J`` with ``Ẋ = J q̇`` (rows x, y, z [m/rad], ψ [rad/rad]), shape ``(..., 4, 4)``.

        Args:
            q: Actuated angles [rad].
            X: The pose of ``q`` if already known (skips forward kinematics).
        """
        q = self._array(q, "q", "jacobian")
        if X is None:
            X = self.forward_kinematics(q) if q.ndim == 1 else self.forward_kinematics_batch(q.reshape(-1, 4)).reshape(q.shape)
        X = self._array(X, "X", "jacobian")
        AX, b, *_ = self._velocity_matrices(q, X)
        return np.linalg.solve(AX, b[..., None, :] * np.eye(4))

    def condition_number(self, q, X=None):
        """2-norm condition number of ``J`` at ``q`` [-]."""
        return np.linalg.cond(self.jacobian(q, X))

    def acceleration_bias(self, q, qd, X=None):
        """``J̇ q̇`` [m/s², rad/s²]: the pose acceleration at zero joint acceleration, ``(..., 4)``.

        ``Ẍ = J q̈ + J̇ q̇`` for actuated velocity ``q̇`` [rad/s].
        """
        q, qd = self._array(q, "q", "acceleration_bias"), self._array(qd, "qd", "acceleration_bias")
        if X is None:
            X = self.forward_kinematics(q)
        AX, b, w, dp, bprime = self._velocity_matrices(q, X)
        Xd = np.linalg.solve(AX, (b * qd)[..., None])[..., 0]
        psid = Xd[..., 3]
        d = self.link_direction(np.asarray(X, dtype=float)[..., 3])
        # ẇ_i = Ċ_i − Ḃ_i
        Cd = Xd[..., None, :3] + (self.side * self._half)[:, None] * (psid[..., None, None] * dp[..., None, :])
        wd = Cd - bprime * qd[..., None]
        qa = np.asarray(q, dtype=float)
        bsecond = self._L * (-np.cos(qa)[..., None] * self.e - np.sin(qa)[..., None] * _Z)
        rhs = (
            -np.einsum("...ij,...ij->...i", wd, wd)
            + self.side * self._half * psid[..., None] ** 2 * np.einsum("...ij,...j->...i", w, d)
            + qd**2 * np.einsum("...ij,...ij->...i", w, bsecond)
        )
        return np.linalg.solve(AX, rhs[..., None])[..., 0]

    def velocity_terms(self, q, qd, X):
        """``(J, J̇ q̇)`` for one configuration (compiled; the simulator's hot path).

        Args:
            q: Actuated angles (4,) [rad]; qd: rates (4,) [rad/s]; X: the pose of ``q`` [m, rad].
        """
        J, Jdqd = np.empty((4, 4)), np.empty(4)
        if not kk.velocity_at(
            np.asarray(q, dtype=float), np.asarray(qd, dtype=float), np.asarray(X, dtype=float), self.geometry, J, Jdqd
        ):
            raise WorkspaceError(f"q = {np.array2string(np.asarray(q), precision=5)} rad is at a parallel singularity")
        return J, Jdqd

    # ---- forward kinematics -------------------------------------------------------
    def forward_kinematics(self, q, X0=None):
        """Pose ``X`` [m, rad] of actuated angles ``q`` [rad] (Newton on the 4 loop equations).

        The result depends on ``q`` and ``X0`` only (no state is kept between calls).

        Args:
            q: One configuration, shape ``(4,)``.
            X0: Starting guess [m, rad]; ``None`` starts from the home pose, which selects
                the assembly mode with the nacelle below the base. Newton stops one step
                after the residual on ``|C_i − B_i|² − l²`` falls below
                :data:`~t3kr_pin.t3kr.kinematics_kernels.FK_TOL` [m²].

        Raises:
            WorkspaceError: Newton did not converge within
                :data:`~t3kr_pin.t3kr.kinematics_kernels.FK_MAX_ITER` steps (no assembly near the
                guess, or a parallel singularity).
        """
        q = self._array(q, "q", "forward_kinematics", batch_ok=False)
        if not np.isfinite(q).all():
            raise WorkspaceError(f"forward_kinematics expects 4 finite joint angles, got {q!r}")
        guess = self.home if X0 is None else np.asarray(X0, dtype=float)
        if guess.shape != (4,) or not np.isfinite(guess).all():
            raise WorkspaceError(f"forward_kinematics: the starting guess X0 must be 4 finite values, got {X0!r}")
        X = np.empty(4)
        if kk.fk_from(q, guess, self.geometry, X) >= 0:
            return X
        raise WorkspaceError(
            f"forward kinematics did not converge for q = {np.array2string(q, precision=5)} rad "
            f"in {kk.FK_MAX_ITER} Newton steps: no assembly near the guess, or a parallel singularity"
        )

    def forward_kinematics_batch(self, q, X0=None):
        """Poses for a batch of configurations ``q`` of shape ``(n, 4)``, each warm-started from the previous one.

        Args:
            q: Actuated angles [rad], ``(n, 4)``.
            X0: Starting guess for the first [m, rad]; ``None`` for the home pose.
        """
        q = self._array(q, "q", "forward_kinematics_batch")
        if q.ndim != 2:
            raise ArgumentError(f"forward_kinematics_batch: q has shape {q.shape}; expected (n, 4)")
        out = np.empty_like(q)
        X = X0
        for k in range(q.shape[0]):
            X = self.forward_kinematics(q[k], X0=X)
            out[k] = X
        return out

    # ---- workspace ---------------------------------------------------------------
    def check_pose(self, X, what="pose"):
        """Actuated angles of ``X``; raises if unreachable or ``cond(J)`` exceeds the limit.

        Args:
            X: Pose(s) ``(..., 4)`` [m, rad].
            what: Name of the pose in the error message.

        Raises:
            WorkspaceError: names the chain or the condition number.
        """
        try:
            q = self.inverse_kinematics(X)
        except WorkspaceError as err:
            raise WorkspaceError(f"{what}: {err}", chain=err.chain) from None
        cond = np.linalg.cond(self.jacobian(q, X))
        cmax = self.params.max_condition_number
        if not np.all(cond <= cmax):
            k = int(np.argmax(np.atleast_1d(cond)))
            Xs = np.asarray(X, dtype=float).reshape(-1, 4)[k]
            raise WorkspaceError(
                f"{what}: X = {np.array2string(Xs, precision=4)} is near a singularity: cond(J) = "
                f"{float(np.atleast_1d(cond)[k]):.1f} > max_condition_number = {cmax:g}"
            )
        return q

    def worst_condition_number(self, points_per_axis: int = 9) -> tuple[float, np.ndarray]:
        """``(cond, X)``: the largest 2-norm condition number of ``J`` over the workspace box and where.

        Evaluated on a grid of ``points_per_axis`` values per coordinate, bounds included: the
        worst pose is a corner of the box (the grid of 5 finds the same value as that of 13).
        """
        import itertools

        lo, hi = self.workspace_box()
        axes = [np.linspace(lo[i], hi[i], points_per_axis) for i in range(4)]
        X = np.array(list(itertools.product(*axes)))
        cond = self.condition_number(self.inverse_kinematics(X), X)
        k = int(np.argmax(cond))
        return float(cond[k]), X[k]

    def workspace_box(self):
        """Bounds ``(lower, upper)`` of the nominal workspace in X [m, rad], each shape ``(4,)``."""
        p = self.params
        h = p.workspace_half_width
        lo = np.array([-h, -h, p.home_height - p.workspace_height / 2, -p.workspace_psi])
        hi = np.array([h, h, p.home_height + p.workspace_height / 2, p.workspace_psi])
        return lo, hi
