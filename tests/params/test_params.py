"""Every parameter declares what it admits (``params.Bound``), and one validator holds every set to it.

Reference: each field's declared bound, probed at values just inside and just outside it (the ends
themselves where they are admitted), independent of how the validator is written."""

import dataclasses
import math

import pytest

from t3kr_pin.errors import ParameterError
from t3kr_pin.params import Bound, FailureCriteria, FeedbackBudget, IdentificationParams, PlantParams, T3KRParams, bound_of

SETS = (T3KRParams, PlantParams, FailureCriteria, IdentificationParams, FeedbackBudget)
FIELDS = [(cls, f.name) for cls in SETS for f in dataclasses.fields(cls)]


def _outside(b: Bound, default):
    """Values the bound must refuse."""
    if b.kind == "choice":
        return ["nope", None]
    if b.kind == "text":
        return ["", 3, None]
    out = [True, "1", math.nan, math.inf] + ([] if b.optional else [None])
    if b.low is not None:
        out.append(b.low if b.low_open else b.low - 1)
    if b.high is not None:
        out.append(b.high if b.high_open else b.high + 1e-9)
    if b.kind == "integer":
        out.append(float(default))  # 4.0 is no integer
    return out


def _inside(b: Bound, default):
    """Values the bound must admit besides the default."""
    if b.kind in ("choice", "text"):
        return list(b.choices) if b.kind == "choice" else ["x"]
    out = [None] if b.optional else []
    if b.low is not None and not b.low_open:
        out.append(b.low)
    if b.high is not None and not b.high_open:
        out.append(b.high)
    return out


@pytest.mark.parametrize("cls, name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_each_field_is_held_to_its_declared_bound(cls, name):
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    b = bound_of(cls, name)
    assert f.metadata["unit"] and f.metadata["reason"] and isinstance(b, Bound)
    default = getattr(cls(), name)
    assert b.admits(default), (name, default)
    for value in _inside(b, default):
        assert getattr(cls(**{name: value}), name) == value
    for value in _outside(b, default):
        with pytest.raises(ParameterError) as info:
            cls(**{name: value})
        message = str(info.value)
        assert message.startswith(f"{cls.__name__}.{name} = {value!r} [{f.metadata['unit']}] is not admissible; expected ")
        assert message.endswith(b.describe())


def test_the_bounds_read_as_their_ranges():
    assert Bound().describe() == "a finite number > 0"
    assert Bound(low_open=False).describe() == "a finite number >= 0"
    assert Bound(low=0.0, high=0.5, high_open=True).describe() == "a finite number in (0, 0.5)"
    assert Bound("integer", 2, low_open=False).describe() == "an integer >= 2"
    assert Bound("choice", choices=("rod", "dumbbell")).describe() == "one of ['rod', 'dumbbell']"
    assert bound_of(T3KRParams, "plate_mass_fraction").admits(0.44) and not bound_of(T3KRParams, "plate_mass_fraction").admits(0.5)
