"""Compile and cache the numba kernels of ``t3kr reproduce``, and of the laws it does not run (run by
``_build/backend.py`` at install).

Runs from the source tree, before the package is installed: ``control/`` and ``trajectories/``
are mapped to ``t3kr_pin.control`` and ``t3kr_pin.trajectories`` as ``pyproject.toml``'s
``package-dir`` maps them, so the compiled kernels are keyed exactly as an installed run keys them.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.util
import io
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MAPPED = {"t3kr_pin.control": ROOT / "control", "t3kr_pin.trajectories": ROOT / "trajectories"}


class _PackageDirFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        d = _MAPPED.get(fullname)
        if d is None:
            return None
        return importlib.util.spec_from_file_location(fullname, d / "__init__.py", submodule_search_locations=[str(d)])


def import_from_source() -> None:
    """Make ``import t3kr_pin`` (and its mapped subpackages) load from this source tree."""
    sys.path.insert(0, str(ROOT))
    sys.meta_path.insert(0, _PackageDirFinder())


def main() -> int:
    import_from_source()
    from t3kr_pin.cli import main as t3kr  # noqa: PLC0415

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):  # the table: not needed
        code = t3kr(["reproduce", "--no-figures", "--no-progress", "--out", str(Path(tmp) / "out")])
    if code == 0:  # the laws that reproduce does not run (t3kr simulate --controller pd+, ...)
        from t3kr_pin.control import CONTROLLERS  # noqa: PLC0415
        from t3kr_pin.experiments import load_scenario  # noqa: PLC0415
        from t3kr_pin.experiments.run import warm_up  # noqa: PLC0415

        warm_up(load_scenario("scenario1"), [n for n in CONTROLLERS if n not in ("rise", "ffpd", "erise+")])
    print(f"t3kr-pin: compiled the simulation kernels in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
