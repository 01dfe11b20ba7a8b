"""The set-up's precompile step (``t3kr precompile``, run by ``scripts/_setup.sh`` after the install):
what it compiles is what later commands load, so they compile nothing and say nothing."""

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_STATS = """
import json, numpy as np
from t3kr_pin.control.pd import PDGains, pd_step
z = np.zeros(4)
pd_step(PDGains(np.ones(4), np.ones(4), 1.0), z, 0.0, False, z, z, z, z, z, np.zeros((4, 4)), np.zeros((4, 4)), z, np.empty(4))
print(json.dumps({"hits": sum(pd_step.stats.cache_hits.values()), "misses": sum(pd_step.stats.cache_misses.values())}))
"""


def test_precompile_fills_the_cache_that_later_commands_load(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONWARNINGS="ignore")
    cli = [sys.executable, "-m", "t3kr_pin.cli"]
    first = subprocess.run(cli + ["precompile"], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr
    lines = first.stderr.strip().splitlines()
    assert lines[0].startswith("t3kr: compiling the simulation kernels and the release planner once, ~")  # said while it compiles
    assert lines[-1].startswith("t3kr: every kernel is in numba's cache (")
    # a law reproduce does not run (PD) is loaded, not compiled; and a later command announces nothing
    stats = subprocess.run([sys.executable, "-c", _STATS], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert json.loads(stats.stdout.strip().splitlines()[-1]) == {"hits": 1, "misses": 0}, stats.stderr
    later = subprocess.run(cli + ["simulate", "scenario1", "--controller", "pd+", "--no-progress"], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert later.returncode == 0 and later.stderr == "", later.stderr


def test_the_build_is_plain_setuptools_and_ships_its_data():
    with open(ROOT / "pyproject.toml", "rb") as f:
        project = tomllib.load(f)
    assert project["build-system"]["build-backend"] == "setuptools.build_meta"  # no second, isolated install of the runtime
    packages = project["tool"]["setuptools"]["packages"]
    # every directory of the package that holds files is a listed package (setuptools warned about scenarios/)
    for d in (ROOT / "t3kr_pin").rglob("*"):
        if d.is_dir() and d.name != "__pycache__" and any(p.suffix in (".py", ".toml") for p in d.iterdir()):
            assert "t3kr_pin." + ".".join(d.relative_to(ROOT / "t3kr_pin").parts) in packages, d


def test_a_compile_marker_names_its_sources_and_numba(tmp_path):
    import numba

    from t3kr_pin.jit import CompileMarker, sources_digest

    src = tmp_path / "kernel.py"
    src.write_text("x = 1\n")
    marker = CompileMarker("kernels", sources_digest([src]), lambda: str(tmp_path), 5)
    assert not marker.cached()
    marker.mark()
    assert marker.cached() and marker.path().name.endswith(f"-numba{numba.__version__}.ok")
    src.write_text("x = 2\n")  # another source: another marker, not yet there
    assert not CompileMarker("kernels", sources_digest([src]), lambda: str(tmp_path), 5).cached()
    # a read-only cache is not an error
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        CompileMarker("kernels", sources_digest([src]), lambda: str(ro), 5).mark()
    finally:
        ro.chmod(0o700)
