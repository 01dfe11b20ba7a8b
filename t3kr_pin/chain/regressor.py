"""The closed chain's torque regressor ``τ = W(q, q̇, q̈) π`` and its identifiable base parameters.

For a loaded closed chain (:class:`~t3kr_pin.chain.dynamics.ExactDynamics`), the actuated
torques are the spanning tree's joint torques projected through the loop closure,
``τ = Sᵀ τ_tree(Q, Q̇, Q̈)`` with ``Q̇ = S q̇`` and ``Q̈ = S q̈ + c`` (the closure's velocity and
acceleration levels). The tree's torques are linear in each body's ten inertial parameters
(Pinocchio's ``computeJointTorqueRegressor``, ``Y_tree``), so ``W = Sᵀ Y_tree`` for the bodies,
beside one column per motor for its reflected rotor inertia (``q̈_i``), Coulomb friction
(``tanh(q̇_i / v_s)``, the plant's smooth sign) and viscous friction (``q̇_i``), and one for the
payload's mass at the payload frame.

Each body's parameters are Pinocchio's ``toDynamicParameters`` of the inertia of the body attached
to a joint, in that joint's frame: ``m`` [kg], ``mx, my, mz`` [kg·m] (mass times centre of mass),
``Ixx, Ixy, Iyy, Ixz, Iyz, Izz`` [kg·m²] (about the joint frame's origin).

With idle freedoms (a rod spinning about its own axis) the passive velocity is chosen by the
nominal inertias (:meth:`~t3kr_pin.chain.closure.ClosedChain.projection_and_factor`); ``W`` is
then exact wherever the idle motions carry no inertia, as a rod's spin about its axis does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from t3kr_pin.chain.dynamics import ExactDynamics
from t3kr_pin.errors import ParameterError

__all__ = ["ChainRegressor", "BaseParameters", "INERTIAL_NAMES", "base_parameters", "body_names"]

#: The ten inertial parameters of a body, in Pinocchio's ``toDynamicParameters`` order.
INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
_UNITS = {"m": "kg", "mx": "kg*m", "my": "kg*m", "mz": "kg*m", "rotor": "kg*m^2", "fc": "N*m", "fv": "N*m*s/rad"}


def body_names(model: pin.Model) -> list[str]:
    """A name per joint 1..njoints−1 of the Pinocchio ``model``: the first link (BODY frame) it carries, else the
    joint's own name (the bodies of the chain's regressor and of an identified model file)."""
    names = []
    for j in range(1, model.njoints):
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        names.append(links[0] if links else model.names[j])
    return names


class ChainRegressor:
    """``τ = W(q, q̇, q̈) π`` for the actuated joints of a loaded closed chain [N·m, N].

    Args:
        dynamics: The chain's :class:`~t3kr_pin.chain.dynamics.ExactDynamics` (its payload and
            ``arm_inertia_error`` are read by :meth:`standard`; the regressor itself does not depend
            on them).
        coulomb_velocity_scale: ``v_s`` [rad/s] of the Coulomb column ``tanh(q̇ / v_s)``, the plant's
            smooth sign (:class:`~t3kr_pin.params.PlantParams`' ``friction_velocity_scale``); 0 for ``sign(q̇)``.

    Attributes:
        names: One name per column: ``<link>.<parameter>`` for the bodies (:data:`INERTIAL_NAMES`),
            ``<motor>.rotor``, ``<motor>.fc``, ``<motor>.fv`` per motor, ``payload.m`` if the chain has a payload frame.
        units: The SI unit of each column's parameter.
    """

    def __init__(self, dynamics: ExactDynamics, coulomb_velocity_scale: float = 0.0):
        if not isinstance(dynamics, ExactDynamics):
            raise ParameterError(f"ChainRegressor needs an ExactDynamics (a loaded chain's), got {type(dynamics).__name__}")
        if not (np.isfinite(coulomb_velocity_scale) and coulomb_velocity_scale >= 0):
            raise ParameterError(f"coulomb_velocity_scale = {coulomb_velocity_scale!r} rad/s; expected a finite value >= 0")
        self.dynamics = dynamics
        self.coulomb_velocity_scale = float(coulomb_velocity_scale)
        base = dynamics.base_chain
        self._model = pin.Model(base.model)  # without the payload: its mass has its own column
        self._data = self._model.createData()
        self._nb = self._model.njoints - 1
        self._idx_v = np.asarray(base.idx_v)
        n = len(self._idx_v)
        bodies = [f"{b}.{p}" for b in body_names(self._model) for p in INERTIAL_NAMES]
        motors = [f"{m}.{p}" for m in base.actuated for p in ("rotor", "fc", "fv")]
        self._payload_point = None
        if base.payload_frame is not None:
            frame = self._model.frames[self._model.getFrameId(base.payload_frame)]
            unit = pin.Inertia(1.0, frame.placement.translation, np.zeros((3, 3))).toDynamicParameters()
            self._payload_point = (frame.parentJoint, np.asarray(unit))
        self.names = tuple(bodies + motors + (["payload.m"] if self._payload_point is not None else []))
        self.units = tuple(_UNITS.get(nm.rsplit(".", 1)[1], "kg*m^2") for nm in self.names)
        self._n = n

    @property
    def size(self) -> int:
        """The number of standard parameters (columns)."""
        return len(self.names)

    @property
    def preference(self) -> np.ndarray:
        """The columns in the order :func:`base_parameters` prefers them as representatives: bodies from
        the base to the tip, each body's inertias, then first moments, then mass; the motors; the payload."""
        within = [INERTIAL_NAMES.index(p) for p in ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz", "mx", "my", "mz", "m")]
        bodies = [10 * b + k for b in range(self._nb) for k in within]
        return np.array(bodies + list(range(10 * self._nb, self.size)))

    def base_parameters(self, q, qd, qdd, tolerance: float = 1e-8) -> BaseParameters:
        """The base set from the stacked regressor at the samples ``q``, ``qd``, ``qdd`` (m, n) (see :func:`base_parameters`)."""
        return base_parameters(self.stacked(q, qd, qdd), self.names, self.preference, tolerance)

    def standard(self, coulomb=0.0, viscous=0.0) -> np.ndarray:
        """The model's own parameter vector ``π`` (SI units, :attr:`names` order).

        Args:
            coulomb, viscous: Friction per motor, ``τ_f = coulomb·tanh(q̇/v_s) + viscous·q̇``
                [N·m], [N·m·s/rad] (scalars or one per motor).
        """
        dyn = self.dynamics
        bodies = np.concatenate([np.asarray(self._model.inertias[j].toDynamicParameters()) for j in range(1, self._model.njoints)])
        rotor = np.asarray(self._model.armature)[self._idx_v] + dyn.arm_inertia_error * dyn.arm_inertia_reference
        fc = np.broadcast_to(np.asarray(coulomb, dtype=float), (self._n,))
        fv = np.broadcast_to(np.asarray(viscous, dtype=float), (self._n,))
        motors = np.column_stack([rotor, fc, fv]).ravel()
        payload = [dyn.payload] if self._payload_point is not None else []
        return np.concatenate([bodies, motors, payload])

    def matrix(self, q, qd, qdd) -> np.ndarray:
        """``W`` (n, :attr:`size`) at the actuated angles ``q`` [rad], rates ``qd`` [rad/s], accelerations ``qdd`` [rad/s²].

        Raises:
            LoopClosureError: the loops cannot be closed at ``q``.
        """
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        for name, a in (("q", q), ("qd", qd), ("qdd", qdd)):
            if a.shape != (self._n,) or not np.isfinite(a).all():
                raise ParameterError(f"ChainRegressor.matrix: {name} = {a!r}; expected {self._n} finite values")
        Q, S, Qd, factor = self.dynamics.tree_state(q, qd)
        Qdd = S @ qdd + self.dynamics.chain.acceleration_correction(Q, Qd, factor)
        Y = np.asarray(pin.computeJointTorqueRegressor(self._model, self._data, Q, Qd, Qdd))
        bodies = S.T @ Y
        n = self._n
        motors = np.zeros((n, 3 * n))
        vs = self.coulomb_velocity_scale
        for i in range(n):
            motors[i, 3 * i] = qdd[i]
            motors[i, 3 * i + 1] = np.tanh(qd[i] / vs) if vs > 0 else np.sign(qd[i])
            motors[i, 3 * i + 2] = qd[i]
        cols = [bodies, motors]
        if self._payload_point is not None:
            j, unit = self._payload_point
            cols.append((bodies[:, 10 * (j - 1) : 10 * j] @ unit)[:, None])
        return np.hstack(cols)

    @property
    def bodies(self) -> int:
        """The number of bodies: the first ``10·bodies`` columns are their inertial parameters."""
        return self._nb

    def stacked(self, q, qd, qdd, coulomb=None) -> np.ndarray:
        """``W`` of ``m`` samples stacked row-wise, ``(m·n, size)``: ``q``, ``qd``, ``qdd`` are ``(m, n)``.

        ``coulomb`` (m, n) replaces the Coulomb columns ``tanh(q̇/v_s)`` (e.g. the filtered ones of
        :attr:`~t3kr_pin.identification.processing.Samples.coulomb`).
        """
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        W = np.vstack([self.matrix(q[k], qd[k], qdd[k]) for k in range(q.shape[0])])
        if coulomb is not None:
            sign = np.asarray(coulomb, dtype=float)
            if sign.shape != q.shape or not np.isfinite(sign).all():
                raise ParameterError(f"ChainRegressor.stacked: coulomb of shape {sign.shape}; expected {q.shape} finite values")
            n = self._n
            for i in range(n):
                W[i::n, 10 * self._nb + 3 * i + 1] = sign[:, i]  # each motor's columns: rotor, fc, fv
        return W


@dataclass(frozen=True)
class BaseParameters:
    """An identifiable base set: ``β = K π`` with ``W π = W_b β`` for every motion, ``W_b = W[:, columns]``.

    Attributes:
        columns: The standard parameters kept as representatives (indices into the regressor's names).
        combination: ``K`` (len(columns), p): each base parameter as a combination of standard ones.
        names: Each base parameter written out (``rear_arm_1.Izz + 0.09 forearm_1.m``), coefficients in SI units.
        standard_names: The regressor's names.
        unidentifiable: Standard parameters that no motion excites (all-zero columns), by name.
    """

    columns: np.ndarray
    combination: np.ndarray
    names: tuple[str, ...]
    standard_names: tuple[str, ...]
    unidentifiable: tuple[str, ...]

    @property
    def size(self) -> int:
        """The number of base parameters."""
        return len(self.columns)

    def of(self, pi) -> np.ndarray:
        """The base parameters ``β = K π`` of a standard parameter vector."""
        return self.combination @ np.asarray(pi, dtype=float)

    def reduce(self, W) -> np.ndarray:
        """``W_b``: the columns of a regressor (or stacked regressor) that the base set keeps."""
        return np.asarray(W)[..., self.columns]


def _written(coeffs: np.ndarray, names, lead: int) -> str:
    parts = [names[lead]]
    for k in np.flatnonzero(coeffs):
        if k == lead:
            continue
        c = coeffs[k]
        mag = f"{abs(c):.6g}"
        parts.append(f"{'-' if c < 0 else '+'} {'' if mag == '1' else mag + ' '}{names[k]}")
    return " ".join(parts)


def base_parameters(W_stacked, names, order=None, tolerance: float = 1e-8) -> BaseParameters:
    """The base parameters of a stacked regressor, by numerical reduction in a fixed order of preference.

    The columns are taken in ``order`` (:attr:`ChainRegressor.preference`: bodies from the base
    to the tip, each body's inertias before its first moments before its mass, then the motors'
    columns, then the payload), and a column is kept when it is not a combination of those kept
    before it: the diagonal of an unpivoted QR factorisation of the normalised columns,
    ``|R_kk| > tolerance``. The others are written as combinations of the kept ones (least squares,
    exact for consistent data), which folds, say, a distal body's mass into the proximal body's
    first moment and inertia, as the textbook grouping does.

    Args:
        W_stacked: ``W`` at many random, exciting states, stacked (``(rows, p)``, rows well above
            the base set's size), e.g. :meth:`ChainRegressor.stacked`.
        names: The ``p`` standard parameter names.
        order: The columns in order of preference (default: as given).
        tolerance: Relative size of a column's part outside the kept columns' span below which it is
            dependent (``1e-8``: the regressor is exact to ~1e-12, so dependence is clear-cut).

    Raises:
        ParameterError: ``W_stacked`` is not finite or does not have ``len(names)`` columns, or
            ``order`` is not a permutation of its columns.
    """
    W = np.asarray(W_stacked, dtype=float)
    if W.ndim != 2 or W.shape[1] != len(names) or not np.isfinite(W).all():
        raise ParameterError(f"base_parameters: W_stacked of shape {W.shape}; expected finite rows of {len(names)} columns")
    order = np.arange(W.shape[1]) if order is None else np.asarray(order)
    if sorted(order.tolist()) != list(range(W.shape[1])):
        raise ParameterError(f"base_parameters: order must be a permutation of the {W.shape[1]} columns")
    norms = np.linalg.norm(W, axis=0)
    live = order[norms[order] > tolerance * max(float(norms.max()), 1e-300)]
    _, R = scipy.linalg.qr(W[:, live] / norms[live], mode="economic")
    diag = np.abs(np.diag(R))
    keep = live[diag > tolerance]
    dep = np.setdiff1d(np.arange(W.shape[1]), keep)
    B = np.linalg.lstsq(W[:, keep], W[:, dep], rcond=None)[0] if dep.size else np.zeros((keep.size, 0))
    K = np.zeros((keep.size, W.shape[1]))
    K[np.arange(keep.size), keep] = 1.0
    # what is left of a dependence below 1e-7 (SI) is the regressor's rounding (or the idle projection's
    # nominal inertias, see the module's docstring), not a combination: lengths, squared or not, are far larger
    scale = np.maximum(np.abs(B).max(initial=0.0), 1.0)
    B[np.abs(B) < 1e-7 * scale] = 0.0
    K[:, dep] = B
    written = tuple(_written(K[i], names, keep[i]) for i in range(keep.size))
    dead = tuple(names[k] for k in np.setdiff1d(np.arange(W.shape[1]), live))
    return BaseParameters(keep, K, written, tuple(names), dead)
