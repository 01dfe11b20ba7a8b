"""Running a study's tasks on Dask.distributed: a local cluster by default, or an existing one."""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

__all__ = ["dask_client"]


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None, verbose: bool = False) -> Iterator[object]:
    """A ``dask.distributed.Client``: on ``scheduler`` (an address such as ``tcp://host:8786``, used
    as it is), else on a ``LocalCluster`` of ``workers`` processes with one thread each (default:
    one per core), closed on exit.

    A local cluster's logs are quiet (critical messages only) unless ``verbose``: a task that fails
    reaches the caller as its exception, raised by ``gather``, so the workers' own report of it
    (``Compute Failed`` and a traceback) would say it twice.
    """
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    from t3kr_pin.output import sigint_ignored_by_children

    with sigint_ignored_by_children():  # the workers never see a Ctrl-C: the client handles it
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.WARNING if verbose else logging.CRITICAL,
        )
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
