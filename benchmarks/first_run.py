"""First-run time of ``t3kr reproduce``: with the kernels compiled at install time, and without.

Run: ``python benchmarks/first_run.py`` (about 1 min 30 s). It sets this source tree's numba
cache aside (restored at the end, Ctrl-C included) and measures, in one go:

1. the set-up's step, ``t3kr precompile``, on an empty cache (``scripts/_setup.sh`` runs it after
   ``pip install -e .``: this is what it adds to the install);
2. ``t3kr reproduce`` three times after it: the first run of a fresh editable install, then warm runs;
3. ``t3kr reproduce`` on an empty cache (what a regular, non-editable install's first run pays).

Wall times of whole commands (interpreter start included); ratios are to the median warm run.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine

ROOT = Path(__file__).resolve().parents[1]
_DIRS = ("t3kr_pin", "control", "trajectories")


def _cache_files() -> list[Path]:
    out = []
    for d in _DIRS:
        for pattern in ("*.nbi", "*.nbc", "t3kr-*.ok"):
            out += (ROOT / d).rglob(pattern)
    return out


def _clear() -> None:
    for f in _cache_files():
        f.unlink()


def _wall(args, cwd) -> float:
    start = time.perf_counter()
    subprocess.run(args, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    print(f"machine: {machine()}")
    reproduce = [sys.executable, "-m", "t3kr_pin.cli", "reproduce", "--no-progress", "--out"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        saved = tmp / "saved"
        try:
            for f in _cache_files():  # set the tree's cache aside (put back below, whatever happens)
                dest = saved / f.relative_to(ROOT)
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(f, dest)
            compile_s = _wall([sys.executable, "-m", "t3kr_pin.cli", "precompile"], tmp)
            runs = [_wall(reproduce + [str(tmp / f"warm{i}")], tmp) for i in range(3)]
            _clear()
            cold = _wall(reproduce + [str(tmp / "cold")], tmp)
        finally:
            _clear()
            for f in saved.rglob("*"):
                if f.is_file():
                    dest = ROOT / f.relative_to(saved)
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    shutil.move(f, dest)
    warm = float(np.median(runs[1:]))
    print(f"set-up precompile (t3kr precompile, empty cache): {compile_s:.1f} s")
    print(f"t3kr reproduce, first run after it: {runs[0]:.1f} s  ({runs[0] / warm:.2f}x the warm median)")
    print(f"t3kr reproduce, warm runs: {runs[1]:.1f} s, {runs[2]:.1f} s  (median {warm:.1f} s)")
    print(f"t3kr reproduce on an empty cache (no precompile): {cold:.1f} s  ({cold / warm:.2f}x)")


if __name__ == "__main__":
    main()
