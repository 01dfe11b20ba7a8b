"""Check the layer contracts of ``pyproject.toml`` ([tool.importlinter]) with import-linter.

import-linter finds a package's modules on disk, under the package's directory; ``control/`` and
``trajectories/`` are installed as ``t3kr_pin.control`` and ``t3kr_pin.trajectories`` from the top of
the repository (setuptools' ``package-dir``), so they are not there. This copies the sources into
a scratch tree laid out as the installed package and runs ``lint-imports`` on it.

Run: ``python tools/lint_imports.py`` (exit code: lint-imports').
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MAPPED = {"t3kr_pin": "t3kr_pin", "control": "t3kr_pin/control", "trajectories": "t3kr_pin/trajectories"}


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        for src, dest in _MAPPED.items():
            for f in (ROOT / src).rglob("*.py"):
                if "__pycache__" in f.parts:
                    continue
                target = Path(tmp, dest, f.relative_to(ROOT / src))
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(f, target)
        env = dict(os.environ, PYTHONPATH=tmp + os.pathsep + os.environ.get("PYTHONPATH", ""))
        exe = Path(sys.executable).with_name("lint-imports")
        return subprocess.run([str(exe), str(ROOT / "pyproject.toml")], cwd=tmp, env=env).returncode


if __name__ == "__main__":
    sys.exit(main())
