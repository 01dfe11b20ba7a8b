"""Any loaded closed chain's exact dynamics through the compiled kernels of :mod:`t3kr_pin.chain.kernels`.

:class:`ChainDynamics` is a :class:`~t3kr_pin.interfaces.Dynamics` like
:class:`~t3kr_pin.chain.dynamics.ExactDynamics` (equal to it to ~1e-12, tested on every test
robot) that holds only arrays, so it pickles, and that the simulator's compiled loop can
evaluate for the plant and for a controller's model.
"""

from __future__ import annotations

import math

import numpy as np

from t3kr_pin.chain.closure import ClosedChain
from t3kr_pin.chain.kernels import (
    ChainData,
    chain_close,
    chain_data,
    chain_mass_bias,
    chain_point_state,
    chain_point_states,
    chain_terms,
    chain_work,
)
from t3kr_pin.chain.model import ClosedChainModel
from t3kr_pin.errors import LoopClosureError, ParameterError
from t3kr_pin.interfaces import Dynamics

__all__ = ["ChainDynamics"]


class ChainDynamics(Dynamics):
    """Exact joint-space dynamics of a loaded chain, compiled (see :mod:`t3kr_pin.chain.kernels`).

    Build one with :meth:`from_chain`. Coordinates are the chain's actuated joints in
    ``chain.actuated`` order [rad or m]; forces [N·m or N] act on them (joint side).

    Attributes:
        data: The chain's arrays (:class:`~t3kr_pin.chain.kernels.ChainData`).
        home_tree: A closed tree configuration at ``home`` (nq,), where evaluations start.
        home: Actuated values of the home pose.
        payload: Point mass [kg] at the chain's payload frame.
        torque_limit: Joint-side actuator limit [N·m] the simulator saturates at.
        gear_ratio: Joint torque / motor torque [-].
        source: The files it was loaded from (for messages).
        actuated: Names of the actuated joints.
    """

    name = "chain"

    def __init__(self, data: ChainData, home_tree, home, actuated, source: str, torque_limit: float,
                 gear_ratio: float = 1.0, payload: float = 0.0):
        if not (np.isfinite(payload) and payload >= 0):
            raise ParameterError(f"{source}: payload = {payload!r} kg; expected a finite mass >= 0")
        if payload > 0 and data.pay_joint < 0:
            raise ParameterError(f"{source} declares no payload_frame, so payload = {payload} kg has nowhere to go")
        if not (torque_limit > 0 and math.isfinite(torque_limit)):
            raise ParameterError(f"{source}: torque_limit = {torque_limit!r} N m; expected a finite limit > 0")
        self.data = data
        self.home_tree = np.array(home_tree, dtype=float)
        self.home = np.array(home, dtype=float)
        self.actuated = tuple(actuated)
        self.source = source
        self.torque_limit = float(torque_limit)
        self.gear_ratio = float(gear_ratio)
        self.payload = float(payload)
        self._work = chain_work(data, self.home_tree)
        self._work.q_prev[:] = self.home

    @classmethod
    def from_chain(cls, chain: ClosedChainModel, payload: float = 0.0, torque_limit: float | None = None) -> ChainDynamics:
        """The compiled dynamics of ``chain``.

        Args:
            chain: A loaded chain (:func:`~t3kr_pin.load_closed_chain`), fixed base, revolute,
                prismatic and spherical joints.
            payload: Point mass [kg] at its ``payload_frame``.
            torque_limit: Joint-side limit [N·m]; default ``gear_ratio × motor_torque_limit``, else
                the smallest URDF ``effort`` of the actuated joints.

        Raises:
            ParameterError: a joint the kernels do not compute, a floating base, or no finite limit.
        """
        if torque_limit is None:
            torque_limit = chain.gear_ratio * chain.motor_torque_limit
            if not math.isfinite(torque_limit):
                efforts = [float(chain.model.effortLimit[v]) for v in chain.idx_v]
                torque_limit = min(efforts) if efforts else float("inf")
                if not torque_limit < 1e300:
                    raise ParameterError(
                        f"{chain.source}: no torque limit: the YAML gives no motor limit and the actuated joints "
                        f"{list(chain.actuated)} no URDF effort; pass torque_limit [N m]"
                    )
        home_tree = ClosedChain(chain).closure(np.array(chain.home, dtype=float), Q0=chain.home_tree)
        return cls(chain_data(chain), home_tree, chain.home, chain.actuated, chain.source, torque_limit,
                   chain.gear_ratio, payload)

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_work"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._work = chain_work(self.data, self.home_tree)
        self._work.q_prev[:] = self.home

    @property
    def n(self) -> int:
        return int(self.data.act.size)

    def with_payload(self, payload: float) -> ChainDynamics:
        return ChainDynamics(self.data, self.home_tree, self.home, self.actuated, self.source, self.torque_limit,
                             self.gear_ratio, payload)

    def with_mass_scale(self, scale) -> ChainDynamics:
        """The same chain with its bodies' masses and rotational inertias scaled: a model with an inertia error.

        Args:
            scale: ``(nj,)`` factors, one per Pinocchio joint ``1..njoints−1`` (the body it carries, fixed
                links merged), each finite and > 0; the centres of mass stay where they are.

        Raises:
            ParameterError: a factor array of another length, or a factor that is not finite and > 0.
        """
        s = np.asarray(scale, dtype=float)
        if s.shape != self.data.mass.shape or not np.all(np.isfinite(s)) or not np.all(s > 0):
            raise ParameterError(f"{self.source}: mass scale {scale!r}; expected {self.data.mass.size} finite factors > 0")
        data = self.data._replace(mass=self.data.mass * s, inertia=self.data.inertia * s[:, None, None])
        return ChainDynamics(data, self.home_tree, self.home, self.actuated, self.source, self.torque_limit,
                             self.gear_ratio, self.payload)

    def _q(self, q, what="q"):
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ParameterError(f"{self.source}: {what} = {q!r}; expected {self.n} finite values {list(self.actuated)}")
        return q

    def _fail(self, q):
        return LoopClosureError(
            f"{self.source}: the loops do not close at actuated q = {np.array2string(q, precision=5)} from the last "
            "configuration evaluated (Newton steps from it diverged): the configuration is unreachable or far from it"
        )

    def mass_and_bias(self, q, qd):
        q, qd = self._q(q), self._q(qd, "qd")
        M, h = np.zeros((self.n, self.n)), np.zeros(self.n)
        if not chain_mass_bias(self.data, self._work, q, qd, self.payload, M, h):
            raise self._fail(q)
        return M, h

    def terms(self, q, qd):
        q, qd = self._q(q), self._q(qd, "qd")
        M, C, G = np.zeros((self.n, self.n)), np.zeros((self.n, self.n)), np.zeros(self.n)
        if not chain_terms(self.data, self._work, q, qd, self.payload, M, C, G):
            raise self._fail(q)
        return M, C, G

    def gravity(self, q):
        return self.terms(q, np.zeros(self.n))[2]

    def closure(self, q) -> np.ndarray:
        """The closed tree configuration (nq,) at actuated ``q`` reached from the last one evaluated."""
        q = self._q(q)
        if not chain_close(self.data, self._work, q):
            raise self._fail(q)
        return self._work.Q.copy()

    def point(self, q, qd=None) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and velocity [m/s] of the payload frame's origin, base frame (the base origin without one)."""
        q = self._q(q)
        qd = np.zeros(self.n) if qd is None else self._q(qd, "qd")
        x, xd = np.zeros(3), np.zeros(3)
        if not chain_point_state(self.data, self._work, q, qd, x, xd):
            raise self._fail(q)
        return x, xd

    def points(self, q: np.ndarray, qd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`point` for every row of ``q`` (m, n) [and ``qd``], in one compiled pass: positions and velocities (m, 3)."""
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.zeros_like(q) if qd is None else np.ascontiguousarray(qd, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.n or qd.shape != q.shape:
            raise ParameterError(f"{self.source}: points(q, qd) of shapes {q.shape}, {qd.shape}; expected (m, {self.n}) each")
        X, Xd = np.zeros((len(q), 3)), np.zeros((len(q), 3))
        k = chain_point_states(self.data, self._work, q, qd, X, Xd)
        if k >= 0:
            raise self._fail(q[k])
        return X, Xd

    def skeleton(self, q) -> np.ndarray:
        """The closed chain at ``q`` as line segments (k, 2, 3) [m], base frame: each joint to its child
        joints, to its loop frames and to the payload frame (for drawing a chain without visuals)."""
        self.closure(q)
        w, d = self._work, self.data
        segs = []
        for j in range(d.parent.size):
            if d.parent[j] >= 0:
                segs.append((w.p[d.parent[j]].copy(), w.p[j].copy()))
        for i in range(d.loop_size.size):
            for s in range(2):
                j = d.loop_joint[i, s]
                if j >= 0:
                    segs.append((w.p[j].copy(), w.p[j] + w.R[j] @ d.loop_p[i, s]))
        if d.pay_joint >= 0:
            segs.append((w.p[d.pay_joint].copy(), w.p[d.pay_joint] + w.R[d.pay_joint] @ d.pay_p))
        return np.array(segs)
