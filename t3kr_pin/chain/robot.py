"""Any loaded closed chain as a :class:`~t3kr_pin.interfaces.Robot`: its tool frame's kinematics, its limits, its dynamics.

The tool frame's position comes from the compiled chain (:class:`~t3kr_pin.chain.compiled.ChainDynamics`:
closure, then the frame's placement); its Jacobian column ``j`` is the frame's velocity for the unit rate
of motor ``j`` (velocity kinematics through the loop projection, exact, no finite difference). The task
coordinates are the base-frame axes along which the tool moves at all: a planar robot has a planar task.
Inverse kinematics is Levenberg–Marquardt on those coordinates, every evaluation a closed configuration.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.model import ClosedChainModel
from t3kr_pin.errors import LoopClosureError, ModelFileError, ParameterError, WorkspaceError
from t3kr_pin.interfaces import Dynamics, Robot, RobotLimits

__all__ = ["ChainRobot", "TASK_TOLERANCE", "IK_TOLERANCE"]

#: An axis belongs to the task when the tool moves along it faster than this fraction of its fastest axis,
#: over the probe poses (home and small offsets of it) [-]: a planar robot's out-of-plane rates are rounding, ~1e-16.
TASK_TOLERANCE = 1e-9
#: Inverse kinematics stops when the tool is this close to the target [m]: ten times the closure's own
#: residual bound (1e-12 m is what the compiled closure reaches), far below any tracking figure.
IK_TOLERANCE = 1e-11
_AXES = ("x", "y", "z")


class ChainRobot(Robot):
    """A loaded closed chain (URDF spanning tree + loop YAML) as a :class:`~t3kr_pin.interfaces.Robot`.

    Args:
        chain: The loaded chain (:func:`~t3kr_pin.load_closed_chain`); fixed base, revolute, prismatic and
            spherical joints (what the compiled dynamics compute).
        name: The robot's name (default: the chain's source).
        tool_frame: A frame of the URDF that carries the tool and the payload (default: the YAML's
            ``payload_frame``; ``None`` and none there: no task-space call).
        torque_limit: Joint-side torque limit [N·m] (default: the YAML's motor limit × gear ratio, else the
            smallest URDF ``effort`` of the actuated joints).

    Raises:
        ModelFileError: a tool frame the URDF does not have, or a home pose whose gravity torque the drives
            cannot hold (the message gives both).
        ParameterError: a chain the compiled dynamics do not compute, or no torque limit anywhere.
    """

    def __init__(self, chain: ClosedChainModel, name: str | None = None, tool_frame: str | None = None,
                 torque_limit: float | None = None):
        if tool_frame is not None and tool_frame != chain.payload_frame:
            if not chain.model.existFrame(str(tool_frame)):
                links = [f.name for f in chain.model.frames if str(f.type).endswith("BODY")]
                raise ModelFileError(f"{chain.source}: tool_frame '{tool_frame}' is not a frame of the URDF; its links: {links}")
            chain = dataclasses.replace(chain, payload_frame=str(tool_frame))
        self.chain = chain
        self.name = name or chain.source
        self._dyn = ChainDynamics.from_chain(chain, torque_limit=torque_limit)
        G = self._dyn.gravity(self._dyn.home)
        worst = int(np.argmax(np.abs(G)))
        if abs(G[worst]) > self._dyn.torque_limit:
            raise ModelFileError(
                f"{chain.source}: holding the home pose against gravity takes {abs(G[worst]):.4g} N m at joint "
                f"'{chain.actuated[worst]}', beyond the torque limit {self._dyn.torque_limit:.4g} N m (joint side): the "
                "drives cannot hold it; raise the torque limit or the gear ratio, or choose another home"
            )
        speeds = [float(chain.model.velocityLimit[v]) for v in chain.idx_v]
        speed = min(speeds) if speeds and min(speeds) < 1e300 and min(speeds) > 0 else None
        self._limits = RobotLimits(self._dyn.torque_limit, chain.gear_ratio, speed, None)
        self._axes = self._task_axes() if chain.payload_frame is not None else ()

    # ---- the Robot interface ----------------------------------------------------------------
    @property
    def actuated(self) -> tuple[str, ...]:
        return tuple(self.chain.actuated)

    @property
    def home(self) -> np.ndarray:
        return self._dyn.home.copy()

    @property
    def limits(self) -> RobotLimits:
        return self._limits

    @property
    def tool_frame(self) -> str | None:
        return self.chain.payload_frame

    @property
    def task_axes(self) -> tuple[str, ...]:
        return tuple(_AXES[a] for a in self._axes)

    @property
    def gravity(self) -> float:
        """The URDF model's gravity magnitude [m/s²] (Pinocchio's default 9.81 along −z)."""
        return float(np.linalg.norm(self.chain.model.gravity.linear))

    def forward_kinematics(self, q) -> np.ndarray:
        """The tool frame's origin along :attr:`task_axes` [m], base frame, at actuated ``q`` [rad or m].

        Raises:
            ParameterError: no tool frame, or ``q`` of the wrong size. LoopClosureError: ``q`` cannot be assembled.
        """
        self._need_tool("forward_kinematics")
        return self._dyn.point(q)[0][list(self._axes)]

    def jacobian(self, q) -> np.ndarray:
        """``J`` (k × dof) [m/rad or m/m] with ``Ẋ = J q̇``: column ``j`` is the tool's velocity for a unit rate of motor ``j``."""
        self._need_tool("jacobian")
        return self._full_jacobian(q)[list(self._axes)]

    def inverse_kinematics(self, X, guess=None, max_iterations: int = 100) -> np.ndarray:
        """Actuated ``q`` that puts the tool at ``X`` (k,) [m] along :attr:`task_axes`: Levenberg–Marquardt from
        ``guess`` (default: home) to :data:`IK_TOLERANCE`, the least-norm step where the robot is redundant.

        Args:
            X: Target task coordinates [m], base frame.
            guess: Starting joint values (dof,) (``None``: home). A step whose configuration does not close
                is refused and the damping raised.
            max_iterations: Iterations before giving up.

        Raises:
            ParameterError: no tool frame, or ``X`` / ``guess`` of the wrong size or not finite.
            WorkspaceError: the target is not reached (its distance, the best joint values found).
        """
        self._need_tool("inverse_kinematics")
        X = np.asarray(X, dtype=float)
        if X.shape != (len(self._axes),) or not np.all(np.isfinite(X)):
            raise ParameterError(f"{self.name}: inverse_kinematics X = {X!r}; expected {len(self._axes)} finite values "
                                 f"along {list(self.task_axes)} [m]")
        q = self.home if guess is None else np.array(guess, dtype=float)
        if q.shape != (self.dof,) or not np.all(np.isfinite(q)):
            raise ParameterError(f"{self.name}: inverse_kinematics guess = {guess!r}; expected {self.dof} finite values")
        r = self.forward_kinematics(q) - X
        damping = 1e-6
        for _ in range(max_iterations):
            err = float(np.linalg.norm(r))
            if err < IK_TOLERANCE:
                return q
            J = self.jacobian(q)
            while damping < 1e6:
                step = np.linalg.solve(J.T @ J + damping * np.eye(self.dof), -J.T @ r) if J.shape[0] >= self.dof \
                    else J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), -r)
                try:
                    r_new = self.forward_kinematics(q + step) - X
                except LoopClosureError:
                    damping *= 10.0
                    continue
                if np.linalg.norm(r_new) < err:
                    q, r, damping = q + step, r_new, max(damping / 10.0, 1e-12)
                    break
                damping *= 10.0
            else:
                break
        raise WorkspaceError(
            f"{self.name}: inverse_kinematics cannot reach X = {np.array2string(X, precision=5)} m "
            f"({list(self.task_axes)}): {np.linalg.norm(r):.3e} m away at q = {np.array2string(q, precision=5)} "
            "(unreachable, or a guess on another branch)"
        )

    def dynamics(self, name: str = "exact", payload: float = 0.0) -> Dynamics:
        """The chain's joint-space dynamics: ``"exact"`` (compiled, :class:`~t3kr_pin.chain.compiled.ChainDynamics`,
        what the simulator and the compiled controllers run) with ``payload`` [kg] at the tool frame.

        Raises:
            ParameterError: another name (lists the valid ones), or a payload without a tool frame.
        """
        if name != "exact":
            raise ParameterError(f"{self.name}: dynamics model {name!r}; a loaded chain has ['exact']")
        return self._dyn if payload == 0.0 else self._dyn.with_payload(payload)

    @property
    def links(self) -> tuple[str, ...]:
        """Names of the URDF's links (Pinocchio's body frames), in tree order."""
        return tuple(f.name for f in self.chain.model.frames if str(f.type).endswith("BODY"))

    def dynamics_with_error(self, error: float = 0.0, links: dict | None = None, payload: float = 0.0) -> Dynamics:
        """The exact dynamics of this chain as a model with an inertia error (what a controller's model may get wrong).

        Every body's mass and rotational inertia is ``(1 + error)`` times the true one, and a body carried by a link
        named in ``links`` is ``(1 + links[name])`` times it instead (its centre of mass kept). Bodies welded by fixed
        joints form one Pinocchio body: naming any of them scales that body.

        Args:
            error: Relative error on every body [-] (``0.25``: 25 % too heavy), finite and > −1.
            links: ``{link name: relative error}`` overriding ``error`` for those links' bodies.
            payload: [kg] at the tool frame.

        Raises:
            ParameterError: an error that is not a finite number > −1, or a link the URDF does not have (lists them).
        """
        model = self.chain.model
        scale = np.full(model.njoints - 1, 1.0 + self._relative(error, "model error"))
        for link, e in (links or {}).items():
            if not model.existFrame(str(link)) or not str(model.frames[model.getFrameId(str(link))].type).endswith("BODY"):
                raise ParameterError(f"{self.name}: model error on link {link!r}, which the URDF does not have; its links: "
                                     f"{list(self.links)}")
            joint = model.frames[model.getFrameId(str(link))].parentJoint
            if joint == 0:
                raise ParameterError(f"{self.name}: link {link!r} is fixed to the base: an error on its inertia changes no dynamics")
            scale[joint - 1] = 1.0 + self._relative(e, f"model error of link {link!r}")
        dyn = self._dyn if np.all(scale == 1.0) else self._dyn.with_mass_scale(scale)
        return dyn if payload == 0.0 else dyn.with_payload(payload)

    def _relative(self, e, what: str) -> float:
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not math.isfinite(e) or e <= -1.0:
            raise ParameterError(f"{self.name}: {what} = {e!r}; expected a finite relative error > -1 (0.25: 25 % too heavy)")
        return float(e)

    # ---- helpers ------------------------------------------------------------------------------
    def _need_tool(self, what: str) -> None:
        if self.chain.payload_frame is None:
            raise ParameterError(f"{self.name} has no tool frame, so {what} has nothing to compute: pass tool_frame= "
                                 "(a frame of its URDF) or give its YAML a payload_frame")

    def _full_jacobian(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return np.stack([self._dyn.point(q, e)[1] for e in np.eye(self.dof)], axis=1)

    def _task_axes(self) -> tuple[int, ...]:
        """The base-frame axes the tool moves along, at home and at offsets of it (to avoid a chance zero)."""
        rng = np.random.default_rng(0)  # fixed probe poses: the task of a robot never depends on a caller's seed
        rates = np.zeros(3)
        for k in range(4):
            q = self._dyn.home + (0.0 if k == 0 else 0.02 * rng.standard_normal(self.dof))
            try:
                rates = np.maximum(rates, np.abs(self._full_jacobian(q)).max(axis=1))
            except LoopClosureError:
                continue
        top = float(rates.max())
        if not top > 0 or not math.isfinite(top):
            raise ModelFileError(f"{self.chain.source}: the tool frame '{self.chain.payload_frame}' does not move with the motors")
        return tuple(a for a in range(3) if rates[a] > TASK_TOLERANCE * top)

    def __repr__(self) -> str:
        return (f"ChainRobot({self.name}: {self.dof} motors {list(self.actuated)}, tool {self.tool_frame!r} "
                f"along {list(self.task_axes)}, {self._limits.joint_torque:.4g} N m)")
