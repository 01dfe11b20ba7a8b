"""The build backend that compiles the numba kernels at (editable) install time (``_build/``).

The precompile step imports the package from the source tree, before it is installed, and the
kernels it caches must be the ones an installed run looks up: numba keys a cache entry by the
source file, the bytecode and the argument types, and a NamedTuple type by its class, so the
subpackages that ``pyproject.toml`` maps (``control/`` -> ``t3kr_pin.control``) must get the same
module names. The test compiles one law that way, in a process that cannot see the installed
package, and checks that an ordinary process then loads it from the cache instead of compiling it.
"""

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "_build"))

import backend  # noqa: E402
import precompile  # noqa: E402


def test_the_build_environment_gets_the_runtime_dependencies(monkeypatch):
    with open(ROOT / "pyproject.toml", "rb") as f:
        runtime = tomllib.load(f)["project"]["dependencies"]
    # setuptools' own answer needs a setuptools new enough for this pyproject (the build environment's)
    monkeypatch.setattr(backend._setuptools, "get_requires_for_build_editable", lambda config_settings=None: ["wheel"])
    monkeypatch.delenv("T3KR_NO_PRECOMPILE", raising=False)
    assert set(runtime) <= set(backend.get_requires_for_build_editable())
    monkeypatch.setenv("T3KR_NO_PRECOMPILE", "1")
    assert not set(runtime) & set(backend.get_requires_for_build_editable())


def test_mapped_subpackages_load_from_their_directories():
    for name, d in (("t3kr_pin.control", "control"), ("t3kr_pin.trajectories", "trajectories")):
        spec = precompile._PackageDirFinder().find_spec(name)
        assert Path(spec.origin) == ROOT / d / "__init__.py"
        assert spec.submodule_search_locations == [str(ROOT / d)]
    assert precompile._PackageDirFinder().find_spec("t3kr_pin.sim") is None  # the rest: the normal path


_CALL_PD = """
import json, numpy as np
from t3kr_pin.control.pd import PDGains, pd_step
z = np.zeros(4)
pd_step(PDGains(np.ones(4), np.ones(4), 1.0), z, 0.0, False, z, z, z, z, z, np.zeros((4, 4)), np.zeros((4, 4)), z, np.empty(4))
import t3kr_pin.control.pd as m
print(json.dumps({"file": m.__file__, "hits": sum(pd_step.stats.cache_hits.values()), "misses": sum(pd_step.stats.cache_misses.values())}))
"""


def _run(code, env):
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_kernel_compiled_from_the_source_tree_is_loaded_by_an_installed_run(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    # as in the build environment, before the package is installed: without the editable
    # install's finder, the package from the source tree through precompile's finder
    source = (
        "import sys\n"
        "sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, '__module__', type(f).__module__).startswith('__editable__')]\n"
        "assert not any('editable' in repr(f) for f in sys.meta_path), sys.meta_path\n"
        f"sys.path.insert(0, {str(ROOT / '_build')!r}); import precompile; precompile.import_from_source()\n" + _CALL_PD
    )
    built = _run(source, env)
    assert built["misses"] == 1 and built["hits"] == 0  # compiled and written to the cache
    installed = _run(_CALL_PD, env)
    assert Path(installed["file"]) == Path(built["file"]) == ROOT / "control" / "pd.py"
    assert installed["hits"] == 1 and installed["misses"] == 0  # loaded, not compiled again
