"""The robot registry: the T3KR, the project's example robots, or any URDF + loop YAML, as a :class:`~t3kr_pin.interfaces.Robot`.

``load_robot("t3kr")`` is the T3KR with its closed forms; ``load_robot("delta")`` and
``load_robot("five_bar")`` are the project's spatial Delta and planar five-bar (their files ship with the
package, ``t3kr_pin/robot_files/NAME/robot.urdf`` and ``robot.yaml``, shown in ``examples/robots``);
``load_robot("my.urdf", "my.yaml", tool_frame=…)`` loads any closed chain the loader reads.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t3kr_pin.chain.loader import load_closed_chain
from t3kr_pin.chain.robot import ChainRobot
from t3kr_pin.errors import ModelFileError
from t3kr_pin.interfaces import Robot
from t3kr_pin.params import PlantParams, T3KRParams
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["ROBOTS", "EXAMPLE_ROBOTS", "RobotSpec", "load_robot", "robot_files", "plant_defaults", "RK4_FRICTION_MARGIN"]

_FILES = Path(__file__).resolve().parent / "robot_files"
#: The project's example robots: name -> folder of its ``robot.urdf`` and ``robot.yaml``.
EXAMPLE_ROBOTS = {"delta": _FILES / "delta", "five_bar": _FILES / "five_bar"}
#: Every robot :func:`load_robot` knows by name.
ROBOTS = ("t3kr", *EXAMPLE_ROBOTS)


def robot_files(name: str) -> tuple[Path, Path]:
    """``(urdf, yaml)`` of example robot ``name`` (a key of :data:`EXAMPLE_ROBOTS`).

    Raises:
        ModelFileError: an unknown name (lists the valid ones).
    """
    if name not in EXAMPLE_ROBOTS:
        raise ModelFileError(f"no example robot {name!r}; the example robots: {list(EXAMPLE_ROBOTS)}")
    return EXAMPLE_ROBOTS[name] / "robot.urdf", EXAMPLE_ROBOTS[name] / "robot.yaml"


def load_robot(name_or_urdf: str | Path, yaml: str | Path | None = None, *, tool_frame: str | None = None,
               torque_limit: float | None = None, name: str | None = None) -> Robot:
    """A robot by registry name (:data:`ROBOTS`), or from a URDF and its loop-closure YAML.

    Args:
        name_or_urdf: ``"t3kr"``, an example robot's name, or the path of a URDF spanning tree.
        yaml: Its loop-closure YAML (required with a URDF path, refused with a name).
        tool_frame: The frame of the tool (default: the YAML's ``payload_frame``); not for the T3KR, whose
            tool is its TCP.
        torque_limit: Joint-side torque limit [N·m] of a loaded chain (default: from its files).
        name: The robot's name in messages and results (default: the registry name, or the URDF's stem).

    Raises:
        ModelFileError: an unknown name (lists the valid ones), missing or malformed files, a tool frame the
            URDF does not have, or a home the drives cannot hold against gravity.
    """
    key = str(name_or_urdf)
    if key == "t3kr":
        if yaml is not None or tool_frame is not None or torque_limit is not None:
            raise ModelFileError("load_robot('t3kr') takes no yaml, tool_frame or torque_limit: the T3KR's come from "
                                 "T3KRParams (build a variant with T3KR.from_params)")
        return T3KR.load()
    if key in EXAMPLE_ROBOTS:
        if yaml is not None:
            raise ModelFileError(f"load_robot({key!r}) is an example robot: it takes no yaml")
        urdf, yaml = robot_files(key)
        name = name or key
    else:
        if not key.endswith(".urdf") and not Path(key).exists():
            raise ModelFileError(f"no robot {key!r}: expected one of {list(ROBOTS)} or the path of a URDF (with its YAML)")
        if yaml is None:
            raise ModelFileError(f"load_robot({key!r}): a URDF needs its loop-closure YAML (load_robot(urdf, yaml))")
        urdf = Path(key)
        name = name or (urdf.parent.name if urdf.stem == "robot" else urdf.stem)  # the collection's DIR/robot.urdf
    return ChainRobot(load_closed_chain(urdf, yaml), name=name, tool_frame=tool_frame, torque_limit=torque_limit)


@dataclass(frozen=True)
class RobotSpec:
    """Which robot a scenario runs, as plain picklable data (a scenario's ``[robot]`` table): the T3KR, an example
    robot by name, or a URDF and its YAML. :meth:`load` gives the :class:`~t3kr_pin.interfaces.Robot`, once per process.

    Attributes:
        name: A name of :data:`ROBOTS`, or the robot's name in messages (with ``urdf``).
        urdf, yaml: Absolute paths of the URDF spanning tree and its loop-closure YAML (``None`` for a registry name).
        tool_frame: The tool (payload) frame (``None``: the YAML's ``payload_frame``); not for the T3KR.
        torque_limit: Joint-side torque limit [N·m] (``None``: from the robot's files); not for the T3KR.
    """

    name: str = "t3kr"
    urdf: str | None = None
    yaml: str | None = None
    tool_frame: str | None = None
    torque_limit: float | None = None

    @property
    def is_t3kr(self) -> bool:
        """Whether this is the T3KR (its closed forms, Codourey model and the paper's gains)."""
        return self.name == "t3kr" and self.urdf is None

    def load(self) -> Robot:
        """The robot (loaded once per process and spec; see :func:`load_robot`'s errors). The loader's warnings
        (e.g. idle freedoms) are kept, not shown: :meth:`load_warnings` gives them to whoever announces them once
        (``load_scenario``), so a study's workers do not repeat them."""
        return _load_spec(self)[0]

    def load_warnings(self) -> tuple:
        """The warnings (``warnings.WarningMessage``) the loader raised when this robot was loaded in this process."""
        return _load_spec(self)[1]


@functools.lru_cache(maxsize=8)
def _load_spec(spec: RobotSpec) -> tuple[Robot, tuple]:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if spec.urdf is None:
            robot = load_robot(spec.name, tool_frame=spec.tool_frame, torque_limit=spec.torque_limit)
        else:
            robot = load_robot(spec.urdf, spec.yaml, tool_frame=spec.tool_frame, torque_limit=spec.torque_limit, name=spec.name)
    return robot, tuple(caught)


#: The friction's stiffness ``h·τ_c / (v_s·m)`` (integration step h, Coulomb torque τ_c, smooth-sign scale v_s, smallest
#: joint inertia m) that a derived ``friction_velocity_scale`` keeps the plant at or below [-]: RK4's real stability
#: bound is 2.785 (``t3kr_pin.sim.loop.RK4_REAL_STABILITY``); 1 leaves the margin for the controller's own stiffness.
RK4_FRICTION_MARGIN = 1.0


def plant_defaults(robot: Robot, plant: PlantParams | None = None) -> dict:
    """The plant perturbations of ``robot`` that its files do not give, derived from it: ``{field: (value, reason)}``
    of :class:`~t3kr_pin.params.PlantParams` fields (the T3KR's own are :class:`PlantParams`' defaults).

    Friction scales with the drives: the T3KR's assumed joint-side Coulomb (0.5 N·m) and viscous (0.2 N·m·s/rad)
    friction are 0.17 % and 0.069 % (per rad/s) of its 289 N·m joint limit, and the same fractions of ``robot``'s
    joint torque limit are its defaults. The smooth sign's velocity scale is raised from the T3KR's 1 mrad/s where a
    light robot would make the friction too stiff for the integrator (:data:`RK4_FRICTION_MARGIN` on the smallest
    eigenvalue of ``M`` at home). ``arm_inertia_error`` is the T3KR's (I_arm): 0 for another robot, whose model error
    is the scenario's ``robot.model_error``. ``plant``: the timing (control period, substeps) it is derived for.
    """
    plant = plant or PlantParams()
    ref = T3KRParams()
    t3kr_limit = ref.gear_ratio * ref.motor_torque_limit
    nominal = PlantParams()
    limit = float(robot.limits.joint_torque)
    tc = nominal.coulomb_friction / t3kr_limit * limit
    b = nominal.viscous_friction / t3kr_limit * limit
    dyn = robot.dynamics("exact")
    m_min = float(np.linalg.eigvalsh(dyn.mass_matrix(robot.home)).min())
    h = plant.control_period / plant.substeps
    vs = max(nominal.friction_velocity_scale, h * tc / (RK4_FRICTION_MARGIN * m_min))
    share = f"of {robot.name}'s {limit:.4g} N m joint limit (the T3KR's share of its {t3kr_limit:.4g} N m)"
    return {
        "coulomb_friction": (tc, f"{100 * tc / limit:.3g} % {share}"),
        "viscous_friction": (b, f"{100 * b / limit:.3g} % per rad/s {share}"),
        "friction_velocity_scale": (vs, "the T3KR's 1e-3 rad/s" if vs == nominal.friction_velocity_scale else
                                    f"h tau_c / (v_s m_min) = {RK4_FRICTION_MARGIN:g} with m_min = {m_min:.4g} kg m^2 at "
                                    f"home: RK4 stays stable under the friction's stiffness"),
        "arm_inertia_error": (0.0, "the T3KR's I_arm error; this robot's model error is robot.model_error"),
    }
