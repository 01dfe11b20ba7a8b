"""Every public function and class is documented, and so is each of its arguments (python-control style)."""

import importlib
import inspect
import subprocess
import sys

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


def test_the_package_imports_its_parts_on_first_use():
    # `import t3kr_pin.cli` loads neither Pinocchio nor numba (the command line's Ctrl-C handler
    # covers their import); every public name then resolves, and an unknown one is refused
    code = (
        "import sys, t3kr_pin.cli, t3kr_pin\n"
        "print(sorted(m for m in ('pinocchio', 'numba', 'casadi') if m in sys.modules))\n"
        "print(all(getattr(t3kr_pin, n) is not None for n in t3kr_pin.__all__))\n"
        "print('pinocchio' in sys.modules)\n"
        "try:\n    t3kr_pin.T3RK\nexcept AttributeError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == ["[]", "True", "True", "module 't3kr_pin' has no attribute 'T3RK'"]
