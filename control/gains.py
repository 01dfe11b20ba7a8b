"""Declared gains: what each controller's gains are, in one typed record per gain.

A controller class lists its gains in ``GAINS`` (a tuple of :class:`GainSpec`): the name it takes as a
keyword, the unit, the default, the range a tuner searches, and the paper's Table 2 value where the
paper gives one. :func:`~t3kr_pin.control.make_controller`, the scenario check and the tuner
(``t3kr tune``, ``t3kr frontier``) read these records, never the constructors' signatures. The number of
actuated joints is no gain: it comes from the model (or, for a law without one, is asked for).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t3kr_pin.errors import GainError

__all__ = ["GainSpec", "gain", "resolve_gains"]


@dataclass(frozen=True)
class GainSpec:
    """One declared gain of a controller.

    Attributes:
        name: The keyword the controller takes, and the key of a scenario's ``[gains.NAME]`` table.
        unit: Its SI unit, e.g. ``"N·m/rad"`` (``"1"`` when dimensionless).
        default: The value used when none is given (Table 2's where the paper gives one; otherwise its
            reason is in ``doc``).
        tuning: ``(low, high)`` searched log-uniformly by the tuner, or ``None``: not tuned (a setting, such
            as the feedback scale, which the scenario derives from the gear ratio).
        table2: The paper's Table 2 value, or ``None`` where the paper gives none.
        positive: ``> 0`` required (else ``>= 0``).
        per_joint: A diagonal (a scalar or one value per joint); ``False``: one scalar.
        doc: What it is, and the reason for a default the paper does not give.
    """

    name: str
    unit: str
    default: float
    tuning: tuple[float, float] | None
    table2: float | None = None
    positive: bool = False
    per_joint: bool = True
    doc: str = ""

    def __post_init__(self):
        if self.tuning is not None and not (0 < self.tuning[0] < self.tuning[1]):
            raise GainError(f"gain {self.name!r}: tuning range {self.tuning}; expected 0 < low < high")

    @classmethod
    def around(cls, name: str, unit: str, default: float, table2: float | None = None, **kw) -> GainSpec:
        """A tuned gain searched from a tenth to ten times ``default`` (the tuner's equal-budget space)."""
        return cls(name, unit, default, (default / 10.0, default * 10.0), table2, **kw)


def gain(owner: str, name: str, value, n: int = 4, allow_zero: bool = True) -> np.ndarray:
    """Validate a diagonal gain: a scalar or ``n`` per-joint values, finite and ``>= 0`` (``> 0`` if not ``allow_zero``).

    Returns the ``(n,)`` diagonal.

    Raises:
        GainError: names ``owner`` and the gain, the value and what was expected.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, (str, bool)) else None
    expected = f"a finite {'non-negative' if allow_zero else 'positive'} scalar or {n} per-joint values"
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (n,)):
        shape = f"type {type(value).__name__}" if arr is None else f"shape {arr.shape}"
        raise GainError(f"{owner} gain '{name}' = {value!r} has {shape}; expected {expected}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise GainError(f"{owner} gain '{name}' = {value!r}; expected {expected}")
    return np.broadcast_to(arr, (n,)).astype(float).copy()


def resolve_gains(owner: str, specs: tuple[GainSpec, ...], given: dict, n: int) -> dict:
    """``name -> value`` for every spec: the given value (``None``: the default), validated.

    A per-joint gain becomes its ``(n,)`` diagonal, a scalar gain a float.

    Raises:
        GainError: a name that is no declared gain (listing the valid ones), or a bad value.
    """
    names = [s.name for s in specs]
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise GainError(f"{owner} has no gain {unknown}; its gains: {names}")
    out = {}
    for s in specs:
        value = given.get(s.name)
        value = s.default if value is None else value
        diag = gain(owner, s.name, value, n=n if s.per_joint else 1, allow_zero=not s.positive)
        out[s.name] = diag if s.per_joint else float(diag[0])
    return out
