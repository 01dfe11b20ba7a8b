"""Every public function and class is documented, and so is each of its arguments (python-control style)."""

import importlib
import inspect
import subprocess
import sys

import pytest

MODULES = [
    "t3kr_pin", "t3kr_pin.sim", "t3kr_pin.experiments", "t3kr_pin.experiments.reproduce",
    "t3kr_pin.experiments.delta_rule", "t3kr_pin.experiments.report", "t3kr_pin.plots", "t3kr_pin.viz",
    "t3kr_pin.control", "t3kr_pin.trajectories", "t3kr_pin.experiments.studies", "t3kr_pin.chain", "t3kr_pin.chain.mjcf",
    "t3kr_pin.t3kr", "t3kr_pin.output", "t3kr_pin.figures", "t3kr_pin.jit", "t3kr_pin.experiments.planning",
    "t3kr_pin.experiments.studies.montecarlo", "t3kr_pin.export", "t3kr_pin.export.c_library",
    "t3kr_pin.identification", "t3kr_pin.experiments.identify", "t3kr_pin.t3kr.lumped", "t3kr_pin.t3kr.identified",
    "t3kr_pin.chain.regressor", "t3kr_pin.params", "t3kr_pin.experiments.studies.frontier",
    "t3kr_pin.experiments.studies.tuning", "t3kr_pin.experiments.scenario",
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


def _python_blocks(text: str) -> list[str]:
    import re

    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_every_readme_code_block_runs_or_is_an_excerpt_of_an_example_that_runs(tmp_path):
    # the README's and the documentation pages' Python blocks: a block is run as it is, in a fresh interpreter; one that is an excerpt of examples/*.py (verbatim,
    # so it cannot drift from the file) is covered by the example's own run below
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    examples = [p.read_text() for p in sorted((root / "examples").glob("*.py"))]
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    blocks = list(dict.fromkeys(b for page in pages for b in _python_blocks(page.read_text())))  # each once
    assert len(blocks) >= 2
    ran = 0
    for block in blocks:
        if any(block.strip() in text for text in examples):
            continue
        done = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"README block failed:\n{block}\n{done.stderr[-2000:]}"
        ran += 1
    assert ran >= 1 and ran < len(blocks)  # the Use block runs; the custom controller is an excerpt


def test_the_examples_run_as_they_are(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for path in sorted((root / "examples").glob("*.py")):
        done = subprocess.run([sys.executable, str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{path.name}:\n{done.stderr[-2000:]}"
        if path.name == "custom_controller.py":  # the user's law ran inside the compiled loop, and tracked
            loop, rmse = done.stdout.split()[0], float(done.stdout.split("RMSE_x = ")[1].split()[0])
            assert loop == "compiled" and 0 < rmse < 5.0, done.stdout


def test_a_law_with_the_wrong_arguments_is_refused_in_one_line_before_numba():
    from numba import njit

    from t3kr_pin import ArgumentError
    from t3kr_pin.control import CompiledLaw

    @njit
    def no_reset(g, state, t, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
        tau[:] = 0.0

    with pytest.raises(ArgumentError) as info:
        CompiledLaw(no_reset, state_size=0)
    text = str(info.value)
    assert "\n" not in text and "'no_reset' takes (g, state, t, e, ed" in text
    assert "(gains, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau)" in text
    def fine(gains, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau):
        pass

    with pytest.raises(ArgumentError, match=r"state_size = -1; expected an integer >= 0"):
        CompiledLaw(fine, state_size=-1)
    with pytest.raises(ArgumentError, match=r"expected the 13 positional arguments"):
        CompiledLaw(lambda *args: None)
