"""One place for numba: the floating-point flags every kernel is compiled with, and the on-disk
markers by which a command knows, before it starts, whether it will compile and for how long.

numba writes each compiled kernel to its cache beside the source (``__pycache__``); a
:class:`CompileMarker` is an empty file there, named for a digest of the kernels' sources and
numba's version, touched once a run has compiled them. Its absence means the next command
compiles: the CLI says so in one line, with the estimate.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["FASTMATH", "CompileMarker", "sources_digest"]

#: LLVM floating-point flags of every compiled kernel: fused multiply-add, reassociation,
#: reciprocals and signed zeros may be used; NaN and infinity keep their IEEE meaning, so
#: non-finite values are still detected (a diverging run is still reported as such).
#:
#: Kernels that allocate nothing are compiled with ``_nrt=False`` (no reference counting): with
#: it, every array inside a NamedTuple argument is incref'd and decref'd around each call that
#: LLVM cannot prune (measured: 460 ns against 6 ns for the plant's pose check).
FASTMATH = {"contract", "reassoc", "arcp", "nsz"}


def sources_digest(files: Sequence[Path]) -> bytes:
    """SHA-1 of the ``files``' bytes, in order: what a compiled kernel's cache entry depends on."""
    h = hashlib.sha1()
    for f in files:
        h.update(Path(f).read_bytes())
    return h.digest()


class CompileMarker:
    """Whether a group of kernels is in numba's on-disk cache.

    Args:
        name: The group's name in the marker's file name (``kernels``, ``planner``).
        digest: :func:`sources_digest` of the group's source files.
        cache_dir: Returns numba's cache directory for the group (a kernel's ``stats.cache_path``).
        estimate_s: Measured wall time [s] of compiling the group on an empty cache (the 2-core
            machine the documentation quotes), for the CLI's one-line notice.
    """

    def __init__(self, name: str, digest: bytes, cache_dir: Callable[[], str], estimate_s: float):
        self.name, self.digest, self.cache_dir, self.estimate_s = name, digest, cache_dir, estimate_s
        self._marked = False

    def path(self) -> Path:
        """The marker file: named for the sources' digest and numba's version."""
        import numba  # here: the notice's check is the only numba import a command may skip

        return Path(self.cache_dir()) / f"t3kr-{self.name}-{self.digest.hex()[:16]}-numba{numba.__version__}.ok"

    def cached(self) -> bool:
        """Whether the kernels of these sources and this numba are in the cache."""
        return self.path().exists()

    def mark(self) -> None:
        """Record that the kernels are cached (after a run compiled them; once per process); silent if
        the cache is read-only."""
        if self._marked:
            return
        self._marked = True
        try:
            self.path().touch()
        except OSError:
            pass
