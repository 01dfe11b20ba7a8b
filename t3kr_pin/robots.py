"""The robot registry: the T3KR, the project's example robots, or any URDF + loop YAML, as a :class:`~t3kr_pin.interfaces.Robot`.

``load_robot("t3kr")`` is the T3KR with its closed forms; ``load_robot("delta")`` and
``load_robot("five_bar")`` are the project's spatial Delta and planar five-bar (their files ship with the
package, ``t3kr_pin/robot_files/NAME/robot.urdf`` and ``robot.yaml``, shown in ``examples/robots``);
``load_robot("my.urdf", "my.yaml", tool_frame=…)`` loads any closed chain the loader reads.
"""

from __future__ import annotations

from pathlib import Path

from t3kr_pin.chain.loader import load_closed_chain
from t3kr_pin.chain.robot import ChainRobot
from t3kr_pin.errors import ModelFileError
from t3kr_pin.interfaces import Robot
from t3kr_pin.t3kr.robot import T3KR

__all__ = ["ROBOTS", "EXAMPLE_ROBOTS", "load_robot", "robot_files"]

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
