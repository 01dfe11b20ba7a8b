"""The simulated robot: a dynamics model, actuator friction, payload and torque saturation — one class per kind.

Build one with :meth:`Plant.of` from a robot (or a dynamics model) and the perturbations, then run it with
:func:`~t3kr_pin.sim.simulate`::

    plant = Plant.of(load_robot("delta"), PlantParams(coulomb_friction=0.1))
    result = simulate(plant, reference, make_controller("ct", robot))

* :class:`T3KRPlant` — the T3KR: its closed form compiled (``"exact"``, ``"codourey"``), or any other
  :class:`~t3kr_pin.interfaces.Dynamics` of it (e.g. Pinocchio's, integrated by the same RK4 source in Python).
* :class:`ChainPlant` — any loaded closed chain, compiled (:class:`~t3kr_pin.chain.compiled.ChainDynamics`).

Each class owns what the loop asks of its kind: how an integration starts and advances, the pose it records
(the T3KR's TCP pose ``(x, y, z, ψ)``, a chain's tool-frame position), the tool's true velocity, and the
compiled hooks and controller models the compiled loop runs with. Friction on each joint (joint side):
``τ_f = τ_c·tanh(q̇/v_s) + b·q̇``. Saturation: the commanded joint torque ``τ`` becomes ``N·clip(τ/N, ±τ_max)``
with ``τ_max`` the motor limit.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.kernels import chain_work
from t3kr_pin.errors import ArgumentError, ParameterError, WorkspaceError
from t3kr_pin.interfaces import Dynamics, Robot
from t3kr_pin.params import PlantParams, T3KRParams
from t3kr_pin.sim import kernels as sk
from t3kr_pin.t3kr.kinematics import T3KRKinematics
from t3kr_pin.t3kr.models import DEFAULT_BACKEND, MODELS, Model
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["Plant", "T3KRPlant", "ChainPlant"]


class Plant(ABC):
    """Integrates a robot between control samples (RK4, fixed step, torque held constant).

    Attributes:
        perturbations: The :class:`~t3kr_pin.params.PlantParams` (friction, noise, timing) it runs with.
        dynamics: Its :class:`~t3kr_pin.interfaces.Dynamics` (the true robot's).
        model_name: What it integrates, for results and messages.
        limit: Joint-side torque limit [N·m] (gear ratio × motor limit). gear_ratio: Joint / motor torque [-].
        dof: Actuated joints. pose_width: Columns of the recorded pose (and of a reference's ``X``).
        compiled: The compiled model the loop integrates (a kernels NamedTuple), or ``None``: the Python loop.
    """

    perturbations: PlantParams
    dynamics: Dynamics
    model_name: str
    limit: float
    gear_ratio: float
    dof: int
    pose_width: int
    compiled: object = None
    #: The compiled loop's hook set (:data:`t3kr_pin.sim.kernels.PLANT_KINDS`) of this class.
    HOOKS: str = "closed_form"

    @staticmethod
    def of(robot, perturbations: PlantParams | None = None, model=Model.EXACT, backend: str = DEFAULT_BACKEND) -> Plant:
        """The plant of ``robot`` with ``perturbations`` (default :class:`~t3kr_pin.params.PlantParams`).

        Args:
            robot: A :class:`~t3kr_pin.interfaces.Robot` (the T3KR, whose parameters are the true robot's, or any loaded
                chain), the T3KR's :class:`~t3kr_pin.params.T3KRParams`, or a dynamics model: a
                :class:`~t3kr_pin.chain.compiled.ChainDynamics` (a chain) or another T3KR
                :class:`~t3kr_pin.interfaces.Dynamics`.
            perturbations: Friction, noise and timing.
            model: For the T3KR: a name of :data:`~t3kr_pin.t3kr.models.MODELS` (``"exact"``: the closed chain,
                ``"codourey"``) or a Dynamics of it. For a chain: ``"exact"`` (its only model) or its ChainDynamics.
            backend: The T3KR's ``"exact"``: ``"closed_form"`` (compiled; the default) or ``"pinocchio"`` (Python).

        Raises:
            ArgumentError: a robot or model this cannot simulate (names what it got and what it takes).
        """
        pp = perturbations if perturbations is not None else PlantParams()
        if not isinstance(pp, PlantParams):
            raise ArgumentError(f"Plant.of: perturbations = {pp!r}; expected a PlantParams or None")
        if isinstance(robot, ChainDynamics):
            return ChainPlant(robot, pp)
        if isinstance(robot, T3KR):
            return T3KRPlant(robot.params, pp, model, backend)
        if isinstance(robot, T3KRParams):
            return T3KRPlant(robot, pp, model, backend)
        if isinstance(robot, Robot):
            if isinstance(model, ChainDynamics):
                return ChainPlant(model, pp)
            if model != Model.EXACT:
                raise ArgumentError(f"Plant.of({robot.name}): model {model!r}; a loaded chain has 'exact' (or pass its ChainDynamics)")
            return ChainPlant(robot.dynamics("exact"), pp)
        if isinstance(robot, Dynamics):
            return T3KRPlant(T3KRParams(), pp, robot, backend)
        raise ArgumentError(f"Plant.of: robot = {robot!r} ({type(robot).__name__}); expected a t3kr_pin Robot (load_robot), "
                            "T3KRParams, ChainDynamics or a Dynamics of the T3KR")

    @property
    def pp(self) -> PlantParams:
        """:attr:`perturbations` (short name)."""
        return self.perturbations

    def _friction(self) -> sk.Friction:
        p = self.perturbations
        return sk.Friction(float(p.coulomb_friction), float(p.viscous_friction), float(p.friction_velocity_scale))

    # ---- integration -----------------------------------------------------------------------
    @abstractmethod
    def begin(self, q, X, payload: float = 0.0):
        """Integration state at angles ``q`` [rad] with known closure ``X`` (:meth:`pose`); pass it to :meth:`advance`."""

    @abstractmethod
    def advance(self, state, q, qd, tau, payload: float, duration: float, substeps: int):
        """Advance ``duration`` [s] in ``substeps`` RK4 steps under joint torque ``tau`` [N·m].

        Returns ``(q, qd, X, ok)``; ``ok`` is False when the mechanism left its assembly.
        """

    def step(self, q, qd, X, tau, payload: float, duration: float, substeps: int):
        """One-off :meth:`advance` from ``(q, qd)`` at the closure ``X``; returns ``(q, qd, X, ok)``."""
        return self.advance(self.begin(q, X, payload), q, qd, tau, payload, duration, substeps)

    @abstractmethod
    def pose(self, q, X0=None) -> np.ndarray:
        """The closure at ``q`` (what :meth:`begin` takes), from the guess ``X0`` where the kind uses one."""

    @abstractmethod
    def output(self, state) -> np.ndarray:
        """The recorded pose (:attr:`pose_width`,) of an integration state."""

    # ---- what the loop asks of the kind -------------------------------------------------------
    @property
    def tool(self) -> bool:
        """Whether the recorded pose is a tool's (a Cartesian error has a meaning)."""
        return True

    @abstractmethod
    def velocities(self, q, qd, X) -> np.ndarray:
        """The recorded pose's true velocity (n, 3..) at the samples ``q``, ``qd`` with poses ``X``."""

    def loop_start(self, X0, Xref0):
        """``(P0, C0)``: the plant's closure at the first sample and the controller model's warm start."""
        return X0, X0

    @abstractmethod
    def own_model(self):
        """The compiled model a law without a model (model point NONE) is handed (any of the kind's)."""

    @abstractmethod
    def controller_model(self, ctrl, model, name: str):
        """``(compiled controller model, base payload [kg])`` of a controller's ``model`` for this kind's compiled loop,
        or ``(None, why not)``; an incompatible model raises :class:`~t3kr_pin.errors.ArgumentError`."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.model_name}, {self.dof} joints, {self.limit:.4g} N m)"


class T3KRPlant(Plant):
    """The T3KR as a plant.

    Args:
        params: The true robot (:class:`~t3kr_pin.params.T3KRParams`).
        perturbations: Friction values and the integration step (``control_period / substeps``).
        model: A name of :data:`t3kr_pin.t3kr.models.MODELS` (``"exact"``: the closed chain's rigid-body dynamics;
            ``"codourey"``), or any :class:`~t3kr_pin.interfaces.Dynamics` of the T3KR.
        backend: For ``"exact"``: ``"closed_form"`` (the default; compiled; equal to Pinocchio to 1e-12, tested) or
            ``"pinocchio"`` (integrated in Python, slower; the cross-check).

    A model with a compiled form (:meth:`~t3kr_pin.t3kr.closed_form.ClosedFormDynamics.compiled_form`) is
    integrated by the compiled kernels of :mod:`t3kr_pin.sim.kernels`; any other by the same RK4 source run in
    Python. The recorded pose is the TCP's ``(x, y, z, ψ)`` [m, rad].
    """

    HOOKS = "closed_form"
    pose_width = 4
    dof = 4

    def __init__(self, params: T3KRParams, perturbations: PlantParams, model=Model.EXACT, backend: str = DEFAULT_BACKEND):
        if isinstance(model, ChainDynamics):
            raise ArgumentError(f"T3KRPlant: model is a chain ({model.source}); use ChainPlant or Plant.of")
        self.params = params
        self.perturbations = perturbations
        self.friction = self._friction()
        if isinstance(model, Dynamics):
            self.dynamics = model
            self.model_name = type(model).__name__
        elif isinstance(model, str) and model in MODELS:
            self.dynamics = T3KR.from_params(params).dynamics(model, backend=backend)
            self.model_name = str(model) if model != Model.EXACT else f"exact ({backend})"
        else:
            raise ParameterError(f"unknown plant model {model!r}; valid: {[str(m) for m in MODELS]} or a Dynamics instance")
        if self.dynamics.n != 4:
            raise ArgumentError(f"T3KRPlant: model {self.model_name} has {self.dynamics.n} joints; the T3KR has 4 (another "
                                "robot's dynamics: Plant.of(its robot))")
        self.kinematics = T3KRKinematics(params)
        self.limit = float(params.gear_ratio * params.motor_torque_limit)
        self.gear_ratio = float(params.gear_ratio)
        form = getattr(self.dynamics, "compiled_form", None)
        cf = form() if form is not None else None
        self.compiled = None if cf is None else sk.PlantModel(cf.geometry, cf.mass, self.friction)
        self._base_payload = 0.0 if cf is None else cf.payload

    def begin(self, q, X, payload: float = 0.0):
        return {"X": np.array(X, dtype=float), "payload": float(payload), "dyn": self.dynamics}

    def advance(self, state, q, qd, tau, payload: float, duration: float, substeps: int):
        h = duration / substeps
        q_out, qd_out = np.empty(4), np.empty(4)
        if self.compiled is not None:
            X = np.empty(4)
            ok = sk.advance(self.compiled, q, qd, state["X"], tau, h, substeps, float(payload) + self._base_payload,
                            q_out, qd_out, X)
            state["X"] = X
            return q_out, qd_out, X, bool(ok)
        q, qd, tau = (np.array(a, dtype=float) for a in (q, qd, tau))
        work = np.empty((6, 4))
        if payload != state["payload"]:
            state["dyn"] = self.dynamics.with_payload(payload)
            state["payload"] = payload
        ctx = (state["dyn"], self.friction)
        q_out[:], qd_out[:] = q, qd
        for _ in range(substeps):
            _RK4_PYTHON(ctx, None, q_out, qd_out, tau, h, work, q_out, qd_out)
        try:
            state["X"] = self.kinematics.forward_kinematics(q_out, X0=state["X"])
        except WorkspaceError:  # a failed assembly is reported through ok
            return q_out, qd_out, state["X"], False
        return q_out, qd_out, state["X"].copy(), bool(np.isfinite(qd_out).all())

    def pose(self, q, X0=None) -> np.ndarray:
        """The TCP pose [m, rad] at ``q``: forward kinematics from the guess ``X0`` (default home)."""
        return self.kinematics.forward_kinematics(q, X0=X0)

    def output(self, state) -> np.ndarray:
        return state["X"].copy()

    def velocities(self, q, qd, X) -> np.ndarray:
        """The TCP's true velocity ``Ẋ = J(q) q̇`` at every sample at once."""
        return np.einsum("nij,nj->ni", self.kinematics.jacobian(q, X), qd)

    def loop_start(self, X0, Xref0):
        return X0, np.array(Xref0, dtype=float)  # the controller model's pose starts from the reference's

    def own_model(self):
        return sk.ControllerModel(self.compiled.geometry, self.compiled.mass)

    def controller_model(self, ctrl, model, name: str):
        form = getattr(model, "compiled_form", None)
        if form is None:
            return None, f"controller {name}'s model {type(model).__name__} has no compiled form"
        cf = form()
        return (sk.ControllerModel(cf.geometry, cf.mass), cf.payload), ""


class ChainPlant(Plant):
    """Any loaded closed chain as a plant, compiled: its ``dynamics`` (:class:`~t3kr_pin.chain.compiled.ChainDynamics`,
    whose torque limit and gear ratio apply) under the ``perturbations`` (:class:`~t3kr_pin.params.PlantParams`).
    The recorded pose is its tool (payload) frame's position [m], base frame; a chain without one records its base
    origin and has no Cartesian error (:attr:`tool` False)."""

    HOOKS = "chain"
    pose_width = 3

    def __init__(self, dynamics: ChainDynamics, perturbations: PlantParams):
        if not isinstance(dynamics, ChainDynamics):
            raise ArgumentError(f"ChainPlant: dynamics is a {type(dynamics).__name__}; expected a loaded chain's ChainDynamics")
        self.perturbations = perturbations
        self.friction = self._friction()
        self.dynamics = dynamics
        self.model_name = f"chain ({dynamics.source})"
        self.kinematics = None
        self.limit = dynamics.torque_limit
        self.compiled = sk.ChainPlant(dynamics.data, self.friction)
        self.dof, self.gear_ratio = dynamics.n, dynamics.gear_ratio

    def begin(self, q, X, payload: float = 0.0):
        return {"work": chain_work(self.compiled.data, X, q), "payload": float(payload)}

    def advance(self, state, q, qd, tau, payload: float, duration: float, substeps: int):
        h = duration / substeps
        q_out, qd_out = np.empty(self.dof), np.empty(self.dof)
        ok = sk.chain_advance(self.compiled, state["work"], np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                              np.asarray(tau, dtype=float), h, substeps, float(payload), q_out, qd_out)
        return q_out, qd_out, self.output(state), bool(ok)

    def pose(self, q, X0=None) -> np.ndarray:
        """The closed tree configuration (nq,) at ``q``, from the last one the chain evaluated."""
        return self.dynamics.closure(q)

    def output(self, state) -> np.ndarray:
        x = np.zeros(3)
        sk.chain_point(self.compiled.data, state["work"], x)
        return x

    @property
    def tool(self) -> bool:
        return bool(self.dynamics.data.pay_joint >= 0)

    def velocities(self, q, qd, X) -> np.ndarray:
        """The tool frame's true velocity at every sample (one compiled pass)."""
        return self.dynamics.points(q, qd)[1]

    def own_model(self):
        return self.compiled.data

    def controller_model(self, ctrl, model, name: str):
        if not isinstance(model, ChainDynamics):
            return None, f"controller {name}'s model {type(model).__name__} is not a compiled chain model"
        if model.data.nq != self.compiled.data.nq or model.n != self.dof:
            raise ArgumentError(
                f"simulate: controller {name}'s model ({model.source}: nq {model.data.nq}, {model.n} motors) is not "
                f"the plant's chain ({self.dynamics.source}: nq {self.compiled.data.nq}, {self.dof} motors)"
            )
        return (model.data, model.payload), ""


def _python_accel(ctx, _scratch, q, qd, tau, a):
    """The RK4 right-hand side of a plant evaluated in Python (any ``Dynamics``)."""
    dyn, fr = ctx
    f = np.array([tau[j] - sk.friction_torque.py_func(qd[j], fr) for j in range(q.size)])
    a[:] = dyn.forward_dynamics(q.copy(), qd.copy(), f)
    return True


_RK4_PYTHON = sk.rk4_python(_python_accel)
