"""Identified models of any loaded chain on disk: its bodies' inertial parameters and its motors', read back into the
compiled dynamics.

``t3kr identify`` on a scenario whose robot is a loaded chain writes the physically consistent standard parameters
it estimated (each body's ten, Pinocchio's ``toDynamicParameters`` order, in its joint's frame; each motor's
reflected rotor inertia and friction)::

    format = "t3kr-chain-model/1"
    [robot]                           # what it was identified on (the scenario's [robot])
    name = "delta"
    [bodies]                          # m [kg], m c [kg m], I about the joint origin [kg m^2]
    "upper_arm_0" = [0.3, 0.03, 0.0, 0.0, 0.001, 0.0, 0.004, 0.0, 0.0, 0.004]
    [motors]                          # rotor inertia [kg m^2], Coulomb [N m], viscous [N m s/rad]
    motor_0 = [0.0, 0.17, 0.069]

A scenario's ``[controllers] model = "identified:PATH"`` gives its model-based controllers :meth:`IdentifiedChainModel.dynamics`:
the chain's geometry with these inertias, compiled. The friction is identified and kept for laws that use it.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.chain.regressor import body_names
from t3kr_pin.errors import ModelFileError

__all__ = ["IdentifiedChainModel", "load_identified_chain_model", "cached_identified_chain_model", "per_file_version", "read_model_file", "CHAIN_FORMAT"]

#: The file's format tag.
CHAIN_FORMAT = "t3kr-chain-model/1"


@dataclass(frozen=True)
class IdentifiedChainModel:
    """An identified model of a loaded chain (SI units).

    Attributes:
        robot: The robot it was identified on: the scenario's :class:`~t3kr_pin.robots.RobotSpec` fields.
        bodies: ``{body name: (10,)}`` each body's dynamic parameters (:data:`~t3kr_pin.chain.regressor.INERTIAL_NAMES`).
        motors: ``{motor: (rotor inertia [kg·m²], Coulomb [N·m], viscous [N·m·s/rad])}``, joint side.
        rel_std_pct: %σ of the base parameters' estimate, by their written name.
        source: Provenance (scenario, seed, method), as strings.
    """

    robot: dict
    bodies: dict
    motors: dict
    rel_std_pct: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    def dynamics(self, robot, payload: float = 0.0) -> ChainDynamics:
        """The compiled dynamics of ``robot`` (a :class:`~t3kr_pin.chain.robot.ChainRobot` of the same chain) with these
        parameters: its geometry and tool, the bodies' inertias and the motors' rotor inertias of this model.

        Raises:
            ModelFileError: a robot whose bodies or motors are not this model's (names both).
        """
        chain = robot.chain
        names = body_names(chain.model)
        if set(names) != set(self.bodies) or set(chain.actuated) != set(self.motors):
            raise ModelFileError(f"identified model of {self.robot.get('name')!r} (bodies {sorted(self.bodies)[:4]}..., motors "
                                 f"{sorted(self.motors)}) does not fit robot {robot.name!r} (bodies {sorted(names)[:4]}..., "
                                 f"motors {sorted(chain.actuated)})")
        base = robot.dynamics("exact")
        d = base.data
        mass, com, inertia = d.mass.copy(), d.com.copy(), d.inertia.copy()
        for j, name in enumerate(names):
            I = pin.Inertia.FromDynamicParameters(np.asarray(self.bodies[name], dtype=float))
            mass[j], com[j], inertia[j] = I.mass, I.lever, I.inertia
        armature = d.armature.copy()
        armature[d.act] = [self.motors[m][0] for m in chain.actuated]
        data = d._replace(mass=mass, com=com, inertia=inertia, armature=armature)
        return ChainDynamics(data, base.home_tree, base.home, base.actuated, f"identified {base.source}", base.torque_limit,
                             base.gear_ratio, payload)

    def to_toml(self) -> str:
        """The file's text."""
        lines = [f"# An identified model of {self.robot.get('name')!r} (t3kr identify); read by [controllers] model = \"identified:PATH\"",
                 f'format = "{CHAIN_FORMAT}"', "", "[source]"]
        lines += [f"{k} = {_str(v)}" for k, v in self.source.items()]
        lines += ["", "[robot]  # what it was identified on"]
        lines += [f"{k} = {_str(v) if isinstance(v, str) else repr(float(v))}" for k, v in self.robot.items() if v is not None]
        lines += ["", "[bodies]  # m [kg], mx my mz [kg m], Ixx Ixy Iyy Ixz Iyz Izz [kg m^2] about the joint frame's origin"]
        lines += [f"{_str(n)} = [{', '.join(repr(float(x)) for x in v)}]" for n, v in self.bodies.items()]
        lines += ["", "[motors]  # rotor inertia [kg m^2], Coulomb [N m], viscous [N m s/rad], joint side"]
        lines += [f"{_str(n)} = [{', '.join(repr(float(x)) for x in v)}]" for n, v in self.motors.items()]
        if self.rel_std_pct:
            lines += ["", "[rel_std_pct]  # 100 sigma / |value| [%] of each base parameter"]
            lines += [f"{_str(n)} = {float(v)!r}" for n, v in self.rel_std_pct.items() if math.isfinite(v)]
        return "\n".join(lines) + "\n"


def _str(v) -> str:
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def read_model_file(path: str | Path) -> tuple[dict, str]:
    """``(table, where)`` of an identified model's TOML file (any robot's), ``where`` naming it in errors.

    Raises:
        ModelFileError: a missing or unreadable file, or malformed TOML (one line naming the file).
    """
    path = Path(path)
    where = f"identified model '{path}'"
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), where
    except FileNotFoundError:
        raise ModelFileError(f"{where} does not exist (write one with `t3kr identify SCENARIO --out DIR`)") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ModelFileError(f"{where} cannot be read: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ModelFileError(f"{where}: malformed TOML: {err}") from None


def load_identified_chain_model(path: str | Path) -> IdentifiedChainModel:
    """Read and check a chain's ``model.toml``.

    Raises:
        ModelFileError: a missing or unreadable file, malformed TOML, another format, or a body or motor entry that
            is not 10 (3) finite numbers (one line naming the file, the key and what was expected).
    """
    data, where = read_model_file(path)
    if data.get("format") != CHAIN_FORMAT:
        raise ModelFileError(f"{where}: format = {data.get('format')!r}; expected {CHAIN_FORMAT!r}")
    extra = set(data) - {"format", "source", "robot", "bodies", "motors", "rel_std_pct"}
    if extra:
        raise ModelFileError(f"{where}: unknown keys {sorted(extra)}; expected format, [source], [robot], [bodies], [motors], [rel_std_pct]")
    out = {}
    for table, size in (("bodies", 10), ("motors", 3)):
        entries = data.get(table)
        if not isinstance(entries, dict) or not entries:
            raise ModelFileError(f"{where}: [{table}] is missing or empty")
        for name, v in entries.items():
            ok = isinstance(v, list) and len(v) == size and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
            if not ok:
                raise ModelFileError(f"{where}: {table}.{name} = {v!r}; expected {size} finite numbers")
        out[table] = {k: tuple(float(x) for x in v) for k, v in entries.items()}
    for name, (rotor, fc, fv) in out["motors"].items():
        if min(rotor, fc, fv) < 0:
            raise ModelFileError(f"{where}: motors.{name} = {[rotor, fc, fv]!r}; expected rotor inertia and friction >= 0")
    robot = data.get("robot", {})
    if not isinstance(robot, dict) or "name" not in robot:
        raise ModelFileError(f"{where}: [robot] must name the robot it was identified on")
    return IdentifiedChainModel(dict(robot), out["bodies"], out["motors"], dict(data.get("rel_std_pct", {})),
                                {k: str(v) for k, v in data.get("source", {}).items()})


def per_file_version(loader):
    """``loader(path)`` cached per file version (path, modification time, size): a model file read once per
    process however many runs use it, and read again when it changes. A missing file reaches ``loader`` (its error)."""

    @functools.lru_cache(maxsize=32)
    def cached(path: str, mtime_ns: int, size: int):
        return loader(path)

    def read(path: str | Path):
        p = Path(path)
        try:
            st = p.stat()
        except OSError:
            return loader(p)
        return cached(str(p), st.st_mtime_ns, st.st_size)

    read.__doc__ = f":func:`{loader.__name__}` of ``path``, read once per file version (path, modification time, size)."
    return read


#: :func:`load_identified_chain_model`, read once per file version.
cached_identified_chain_model = per_file_version(load_identified_chain_model)
