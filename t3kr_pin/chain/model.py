"""The closed-chain model as the loader returns it: a Pinocchio spanning tree, its loops and actuation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from t3kr_pin.errors import ModelFileError

__all__ = ["IdleFreedom", "Loop", "ClosedChainModel", "LOOP_TYPES", "frame_id"]

#: Loop kinds of the YAML convention and their number of constraint rows.
LOOP_TYPES = {"3d": 3, "6d": 6}


@dataclass(frozen=True)
class Loop:
    """One loop closure: frames ``frame1`` and ``frame2`` coincide (``kind`` '3d') or are rigidly joined ('6d').

    ``frame1_id`` and ``frame2_id`` are their indices in the Pinocchio model.
    """

    frame1: str
    frame2: str
    kind: str
    frame1_id: int
    frame2_id: int

    @property
    def size(self) -> int:
        """Number of constraint rows."""
        return LOOP_TYPES[self.kind]


@dataclass(frozen=True)
class IdleFreedom:
    """One idle freedom of a loaded mechanism.

    Attributes:
        joints: The tree joints that move along it, largest share first.
        direction: The motion as a unit tree velocity (nv,) (zero on the actuated joints).
        inertia: ``nᵀ M n`` at home [kg·m² per (rad/s)² for revolute joints]: 0 when nothing
            with inertia turns, else the motion would change the actuated dynamics were it to spin.
        com_speed: The largest speed of a body's centre of mass along the motion at home
            [m/s per unit rate, i.e. m/rad for revolute joints]; 0 (below 1 µm/rad) for a spin that
            moves no mass, such as a rod turning about its own axis.
        moved_body: The joint whose body's centre of mass moves fastest, ``None`` when none moves.
        gravity: The generalized gravity force along the motion at home [N·m per rad]: what would
            start it moving with the motors locked (0 when no centre of mass moves).
    """

    joints: tuple
    direction: np.ndarray
    inertia: float
    com_speed: float = 0.0
    moved_body: str | None = None
    gravity: float = 0.0

    @property
    def moves_mass(self) -> bool:
        """Whether the motion moves a centre of mass (gravity and inertia can drive it)."""
        return self.moved_body is not None


@dataclass
class ClosedChainModel:
    """A Pinocchio spanning tree with its loops and actuation (what the loader returns).

    Attributes:
        model: The spanning tree (``pinocchio.Model``), armature set to the reflected rotor inertia.
        loops: The loop closures.
        constraint_models: The same loops as Pinocchio ``RigidConstraintModel`` objects
            (``StdVec_RigidConstraintModel``), for use with Pinocchio's constraint algorithms.
        actuated: Names of the actuated joints, in the order of ``q``.
        idx_q, idx_v: Their indices in the tree's configuration and velocity vectors.
        home: Actuated angles [rad] of the home pose.
        gear_ratio: Joint torque / motor torque [-].
        rotor_inertia: Motor-side rotor inertia [kg·m²].
        motor_torque_limit: Motor-side torque limit [N·m] (``inf`` if not given).
        payload_frame: Frame carrying the payload, or ``None``.
        source: Description of the files, for messages.
        urdf_text: The URDF itself (its visuals are what the viewer draws).
        floating_base: The tree's root is a free-flyer; ``idx_q`` (7 + motors), ``idx_v`` (6 + motors)
            and ``home`` then start with the base pose (position [m], unit quaternion), which the
            closure and the dynamics take as given like the motors.
        idle: The idle freedoms found at home (motions with the motors locked that move no
            centre of mass), one :class:`IdleFreedom` each; the closed chain then takes the
            passive velocity with no idle momentum.
        home_tree: The closed tree configuration at home (nq,) the loader found, from which the
            closure starts by default (``None``: the neutral tree with the home values). When the
            given home could not be closed, the loader moved the home there (see
            :func:`~t3kr_pin.load_closed_chain`'s ``move_home``).
    """

    model: pin.Model
    loops: list[Loop]
    constraint_models: object
    actuated: list[str]
    idx_q: np.ndarray
    idx_v: np.ndarray
    home: np.ndarray
    gear_ratio: float = 1.0
    rotor_inertia: float = 0.0
    motor_torque_limit: float = float("inf")
    payload_frame: str | None = None
    source: str = "<memory>"
    urdf_text: str = ""
    idle: tuple = ()
    floating_base: bool = False
    home_tree: np.ndarray | None = None
    n_constraints: int = field(init=False)

    def __post_init__(self) -> None:
        self.n_constraints = sum(lp.size for lp in self.loops)

    def __repr__(self) -> str:
        """One line: the files, the tree's size, the loops and the motors (not the URDF text it holds)."""
        motors = ", ".join(self.actuated[:6]) + (", ..." if len(self.actuated) > 6 else "")
        return (
            f"ClosedChainModel({self.source}: nq {self.model.nq}, nv {self.model.nv}, {len(self.loops)} loops "
            f"({self.n_constraints} rows), {len(self.actuated)} motors [{motors}], {len(self.idle)} idle freedom(s)"
            f"{', floating base' if self.floating_base else ''})"
        )


def frame_id(model: pin.Model, name: str, where: str = "model") -> int:
    """The id of frame ``name``: a link's (BODY) frame where a joint shares the link's name, as
    URDF allows; any other name given to several frames is refused.

    Args:
        model: The Pinocchio model.
        name: The frame's name.
        where: How the caller is named in the error (``"'robot.yaml': closed_loop[0]"``).

    Raises:
        ModelFileError: no frame, or several frames none of them a link's, have that name.
    """
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    matches = [i for i in range(model.nframes) if model.frames[i].name == name]
    if len(matches) != 1:
        kinds = sorted(str(model.frames[i].type).rsplit(".", 1)[-1] for i in matches)
        raise ModelFileError(f"{where} names frame '{name}', which names {len(matches)} frames {kinds}; expected one: rename one of them")
    return matches[0]
