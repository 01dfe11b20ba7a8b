"""Identified T3KR models on disk: ``model.toml`` as ``t3kr identify`` writes it, read back into a dynamics model.

The file holds the five lumped constants θ (:mod:`t3kr_pin.t3kr.lumped`) with their units and
relative standard deviations, and each motor's Coulomb and viscous friction::

    format = "t3kr-identified-model/1"
    [constants]                       # SI units, see [units]
    i_arm = 0.2973
    ...
    [rel_std_pct]                     # 100·σ/|value| of each identified value
    i_arm = 0.02
    ...
    [friction]
    coulomb = [0.5, 0.5, 0.5, 0.5]    # N*m, joint side
    viscous = [0.2, 0.2, 0.2, 0.2]    # N*m*s/rad

A scenario's ``[controllers] model = "identified:PATH"`` (or ``--model identified:PATH``) gives every
model-based controller :meth:`IdentifiedModel.dynamics`: the closed form with these constants on the
nominal geometry. The paper's controllers use no friction model; the friction is identified and
kept in the file for laws that do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from t3kr_pin.chain.identified import per_file_version, read_model_file
from t3kr_pin.errors import ModelFileError, T3KRError
from t3kr_pin.params import T3KRParams
from t3kr_pin.t3kr.lumped import LUMPED_NAMES, LUMPED_UNITS, LumpedDynamics

__all__ = ["IdentifiedModel", "load_identified_model", "cached_identified_model", "identified_path", "resolve_identified",
           "IDENTIFIED_PREFIX", "FORMAT"]

#: The file's format tag.
FORMAT = "t3kr-identified-model/1"
#: How a model name refers to a model file: ``"identified:PATH"``.
IDENTIFIED_PREFIX = "identified:"


@dataclass(frozen=True)
class IdentifiedModel:
    """An identified T3KR model.

    Attributes:
        constants: θ by name (:data:`~t3kr_pin.t3kr.lumped.LUMPED_NAMES`), SI units.
        rel_std_pct: Relative standard deviation [%] of each identified value, by name (may be empty).
        coulomb: Coulomb friction per motor [N·m, joint side]; viscous: viscous friction [N·m·s/rad].
        source: Provenance (scenario, seed, ...), as strings.
    """

    constants: dict
    rel_std_pct: dict = field(default_factory=dict)
    coulomb: tuple = (0.0, 0.0, 0.0, 0.0)
    viscous: tuple = (0.0, 0.0, 0.0, 0.0)
    source: dict = field(default_factory=dict)

    def dynamics(self, params: T3KRParams | None = None, payload: float = 0.0) -> LumpedDynamics:
        """The model on the nominal geometry ``params`` (default :class:`~t3kr_pin.params.T3KRParams`)."""
        return LumpedDynamics(params or T3KRParams(), [self.constants[n] for n in LUMPED_NAMES], payload)

    def to_toml(self) -> str:
        """The file's text."""
        lines = ["# An identified T3KR model (t3kr identify); read by [controllers] model = \"identified:PATH\"",
                 f'format = "{FORMAT}"', "", "[source]"]
        lines += [f"{k} = {_str(v)}" for k, v in self.source.items()]
        lines += ["", "[constants]  # the lumped constants of the closed-form dynamics (t3kr_pin.t3kr.lumped)"]
        lines += [f"{n} = {float(self.constants[n])!r}  # {u}" for n, u in zip(LUMPED_NAMES, LUMPED_UNITS, strict=True)]
        if self.rel_std_pct:
            lines += ["", "[rel_std_pct]  # 100 sigma / |value| [%]"]
            lines += [f"{_key(n)} = {float(v)!r}" for n, v in self.rel_std_pct.items()]
        lines += ["", "[friction]  # per motor, joint side",
                  f"coulomb = [{', '.join(repr(float(v)) for v in self.coulomb)}]  # N*m",
                  f"viscous = [{', '.join(repr(float(v)) for v in self.viscous)}]  # N*m*s/rad", ""]
        return "\n".join(lines)


def _str(v) -> str:
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _key(name: str) -> str:
    return name if name.replace("_", "").isalnum() else _str(name)


def load_identified_model(path: str | Path) -> IdentifiedModel:
    """Read and check a ``model.toml``.

    Args:
        path: The file (as ``t3kr identify`` writes it).

    Raises:
        ModelFileError: a missing or unreadable file, malformed TOML, another format, or a missing,
            non-finite or negative constant (one line naming the file, the key and what was expected).
    """
    return _parse(*read_model_file(path))


def _parse(data: dict, where: str) -> IdentifiedModel:
    if data.get("format") != FORMAT:
        raise ModelFileError(f"{where}: format = {data.get('format')!r}; expected {FORMAT!r}")
    extra = set(data) - {"format", "source", "constants", "rel_std_pct", "friction"}
    if extra:
        raise ModelFileError(f"{where}: unknown keys {sorted(extra)}; expected format, [source], [constants], [rel_std_pct], [friction]")
    consts = data.get("constants")
    if not isinstance(consts, dict) or set(consts) != set(LUMPED_NAMES):
        got = sorted(consts) if isinstance(consts, dict) else consts
        raise ModelFileError(f"{where}: [constants] holds {got}; expected exactly {list(LUMPED_NAMES)}")
    values = {}
    for n, u in zip(LUMPED_NAMES, LUMPED_UNITS, strict=True):
        v = consts[n]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (n == "m_req" or v >= 0)
        if not ok or (n == "i_arm" and v <= 0):
            expected = "a finite number" if n == "m_req" else ("a finite number > 0" if n == "i_arm" else "a finite number >= 0")
            raise ModelFileError(f"{where}: constants.{n} = {v!r} [{u}]; expected {expected}")
        values[n] = float(v)
    fr = data.get("friction", {})
    friction = []
    for key in ("coulomb", "viscous"):
        v = fr.get(key, [0.0] * 4) if isinstance(fr, dict) else None
        arr = np.asarray(v, dtype=object)
        if arr.shape != (4,) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0 for x in arr):
            raise ModelFileError(f"{where}: friction.{key} = {v!r}; expected 4 finite numbers >= 0 (one per motor)")
        friction.append(tuple(float(x) for x in arr))
    rel = data.get("rel_std_pct", {})
    if not isinstance(rel, dict) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rel.values()):
        raise ModelFileError(f"{where}: [rel_std_pct] must map names to numbers")
    src = data.get("source", {})
    if not isinstance(src, dict):
        raise ModelFileError(f"{where}: [source] must be a table")
    model = IdentifiedModel(values, {k: float(v) for k, v in rel.items()}, friction[0], friction[1], {k: str(v) for k, v in src.items()})
    try:
        model.dynamics()
    except T3KRError as err:  # pragma: no cover - the checks above are LumpedDynamics'
        raise ModelFileError(f"{where}: {err}") from None
    return model


#: :func:`load_identified_model`, read once per file version (path, modification time, size).
cached_identified_model = per_file_version(load_identified_model)


def identified_path(name: str) -> Path | None:
    """The model file of a model name ``"identified:PATH"``; ``None`` for any other name (``"codourey"``...)."""
    return Path(name[len(IDENTIFIED_PREFIX):]) if name.startswith(IDENTIFIED_PREFIX) else None


def resolve_identified(name: str, base: str | Path) -> str:
    """``"identified:PATH"`` with ``PATH`` made absolute against the folder ``base`` and the file read (checked).

    Args:
        name: A model name starting with ``"identified:"``; base: the folder a relative ``PATH`` is relative to.

    Raises:
        ModelFileError: the file is missing or bad (see :func:`load_identified_model`).
    """
    path = Path(base) / identified_path(name).expanduser()
    load_identified_model(path)
    return IDENTIFIED_PREFIX + str(path.resolve())

