"""The build backend: setuptools', plus the numba kernels compiled once at install time.

An editable install (``pip install -e .``, the README's set-up) ends by running
``_build/precompile.py``: it runs ``t3kr reproduce --no-figures`` once in a scratch directory,
so numba writes every kernel that the main job uses to its on-disk cache beside the sources
(``__pycache__``), and the user's first ``t3kr`` command loads them instead of compiling them
(~16 s on a 2-core machine). To run it, the isolated build environment gets the project's own
runtime dependencies on top of setuptools. If it fails, the install still succeeds and the
first command compiles (and says so). ``T3KR_NO_PRECOMPILE=1`` skips it.

A regular (non-editable) install does not precompile: the kernels would be cached beside the
build tree's sources, not the installed ones.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F401,F403  (every other hook is setuptools')

_ROOT = Path(__file__).resolve().parents[1]


def _runtime_dependencies() -> list[str]:
    with open(_ROOT / "pyproject.toml", "rb") as f:
        return list(tomllib.load(f)["project"]["dependencies"])


def get_requires_for_build_editable(config_settings=None):
    extra = [] if os.environ.get("T3KR_NO_PRECOMPILE") else _runtime_dependencies()
    return _setuptools.get_requires_for_build_editable(config_settings) + extra


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    name = _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
    if not os.environ.get("T3KR_NO_PRECOMPILE"):
        try:
            code = subprocess.run([sys.executable, str(_ROOT / "_build" / "precompile.py")], cwd=_ROOT, timeout=900).returncode
        except subprocess.TimeoutExpired:
            code = "timeout (900 s)"
        if code != 0:
            print(f"t3kr-pin: precompiling the kernels failed ({code}); the first t3kr command will compile them", file=sys.stderr)
    return name
