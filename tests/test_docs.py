"""Every public function and class is documented, and so is each of its arguments (python-control style)."""

import importlib
import inspect

import pytest

MODULES = [
    "t3kr_pin", "t3kr_pin.sim", "t3kr_pin.experiments", "t3kr_pin.experiments.reproduce",
    "t3kr_pin.experiments.tuning", "t3kr_pin.experiments.report", "t3kr_pin.plots", "t3kr_pin.viz",
    "t3kr_pin.control", "t3kr_pin.trajectories", "t3kr_pin.studies", "t3kr_pin.mjcf", "t3kr_pin.output",
]


def public_callables():
    seen = set()
    for modname in MODULES:
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and id(obj) not in seen:
                seen.add(id(obj))
                yield f"{modname}.{name}", obj


def _documented_parameters(obj):
    if inspect.isclass(obj):
        if issubclass(obj, BaseException) or not obj.__dict__.get("__init__") and not hasattr(obj, "__dataclass_fields__"):
            return [], (obj.__doc__ or "")
        sig = inspect.signature(obj)
        doc = (obj.__doc__ or "") + (obj.__init__.__doc__ or "")
    else:
        sig = inspect.signature(obj)
        doc = obj.__doc__ or ""
    names = [p for p in sig.parameters if p not in ("self", "cls") and sig.parameters[p].kind not in (inspect.Parameter.VAR_KEYWORD, inspect.Parameter.VAR_POSITIONAL)]
    return names, doc


@pytest.mark.parametrize("qualname,obj", list(public_callables()), ids=lambda x: x if isinstance(x, str) else "")
def test_public_api_is_documented(qualname, obj):
    names, doc = _documented_parameters(obj)
    assert (obj.__doc__ or "").strip(), f"{qualname} has no docstring"
    fields = getattr(obj, "__dataclass_fields__", {})
    # a parameter-set field documents itself with its unit and reason (see t3kr_pin.params.describe)
    missing = [n for n in names if n not in doc and not (n in fields and fields[n].metadata.get("reason"))]
    assert not missing, f"{qualname}: arguments {missing} are not mentioned in its docstring"
