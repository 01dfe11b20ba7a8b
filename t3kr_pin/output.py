"""Writing the command line's results so that none is ever lost or half-written.

Every output path is checked before the work starts. Results are written into a staging
directory beside the target and moved into place only when all of them are written, so an
error or Ctrl-C leaves the earlier results exactly as they were and no partial files. An
existing result is never replaced silently: the caller must pass ``force``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from t3kr_pin.errors import T3KRError

__all__ = [
    "OutputError", "check_directory", "check_file", "staged_directory", "staged_file", "sigint_deferred",
    "sigint_ignored_by_children", "replace_atomically",
]


class OutputError(T3KRError):
    """An output path cannot be written, or would replace earlier results without ``--force``."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _check_parent(path: Path, what: str) -> None:
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{what} '{path}': directory '{parent}' does not exist")
    try:  # a real write: permission bits say nothing for root or on a read-only mount
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as err:
        raise OutputError(f"{what} '{path}': directory '{parent}' is not writable ({err.strerror})") from None


def check_directory(path: str | Path, force: bool, what: str = "--out") -> Path:
    """Check, before any work, that results can go to directory ``path`` [created if missing]; ``what``
    names the option in messages and ``force`` allows replacing earlier results.

    Raises:
        OutputError: ``path`` is a file, its parent is missing or read-only, or it holds earlier
            results and ``force`` is false.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} '{path}' is a file; expected a directory for the results")
    _check_parent(path.absolute(), what)
    if path.is_dir():
        held = sorted(p.name for p in path.iterdir())
        if held and not force:
            shown = ", ".join(held[:4]) + (", ..." if len(held) > 4 else "")
            raise OutputError(
                f"{what} '{path}' holds earlier results ({shown}); pass --force to replace them, or choose another {what}"
            )
    return path


def check_file(path: str | Path, force: bool, what: str) -> Path:
    """Check, before any work, that file ``path`` can be written (and replaced only with ``force``); ``what`` names the option."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} '{path}' is a directory; expected a file name")
    _check_parent(path.absolute(), what)
    if path.exists() and not force:
        raise OutputError(f"{what} '{path}' exists; pass --force to replace it")
    return path


@contextlib.contextmanager
def staged_directory(path: str | Path, force: bool, what: str = "--out") -> Iterator[Path]:
    """Yield a staging directory; on success it replaces ``path`` as a whole, on any exit else it vanishes
    (``force`` and ``what`` as in :func:`check_directory`)."""
    path = check_directory(path, force, what).absolute()
    stage = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.parent))
    os.chmod(stage, 0o777 & ~_umask())  # mkdtemp's 0700 would outlive the rename
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
        os.replace(path, old / path.name)
    os.replace(stage, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_file(path: str | Path, force: bool, what: str) -> Iterator[Path]:
    """Yield a temporary file beside ``path``; renamed onto it on success, removed otherwise (``force``
    and ``what`` as in :func:`check_file`)."""
    path = check_file(path, force, what).absolute()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.partial-", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)


def replace_atomically(path: str | Path, write: Callable, newline: str | None = None) -> None:
    """Write text file ``path`` through ``write(fh)`` into a temporary file beside it, then rename it
    into place: a reader never sees half a file, an error leaves the old one. The file gets the mode
    an ordinary ``open`` would give it (0666 less the umask), not ``mkstemp``'s 0600.

    Args:
        path: The file to write or replace.
        write: Called with the open text file (UTF-8).
        newline: ``open``'s newline argument (``""`` for the csv module).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.partial-", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def sigint_ignored_by_children() -> Iterator[None]:
    """Start child processes that ignore Ctrl-C for good (SIGINT set to SIG_IGN, which survives exec).

    For children that reset the signal mask on start (Dask's spawned workers); a Ctrl-C pressed
    within this block is lost in this process too (POSIX discards an ignored signal), so keep it
    short. Outside the main thread nothing changes.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) back while child processes are started, then deliver it.

    A child inherits the blocked signal and never sees the user's Ctrl-C (the caller stops it),
    so it cannot print a traceback of its own; this process gets the signal as soon as the block
    ends, so no Ctrl-C is lost. Outside the main thread, or where POSIX signal masks do not exist,
    nothing is blocked.
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
