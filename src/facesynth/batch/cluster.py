"""Where a batch runs: a Dask cluster, local by default (beyond the paper; issue 17).

A local cluster is one process per worker with one thread each (facesynth's stages are
single-threaded numpy with compiled kernels; two threads of one process would contend for the
interpreter), and in every worker BLAS, OpenMP and numba are pinned to one thread so that N
workers use N cores, not N squared. A scheduler address instead connects to a running cluster
(``dask scheduler`` and ``dask worker`` started by hand, dask-jobqueue, dask-kubernetes...):
its workers must see the projects at the same paths (a shared file system).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
from collections.abc import Iterator
from typing import TYPE_CHECKING

from facesynth.errors import InputError

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["WORKER_DASK_CONFIG", "WORKER_ENV", "connect", "dashboard_link", "require_dask"]

# Each worker process's thread pools: one thread each (a worker is one core's worth of work).
WORKER_ENV: dict[str, str] = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "FACESYNTH_BLAS_THREADS": "1",
}
# Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536 (freed memory goes back to
# the system at once, so that its memory monitor reads true). Setting it also freezes glibc's
# mmap threshold at 128 KiB: every array above that is then a fresh mapping, page-faulted in
# as it is filled. facesynth's stages make and drop such arrays all the time: one UTwente
# expression took 41-45 s in a worker against 26 s in a plain process, 30.6 s with the
# variable unset (glibc's own, adaptive thresholds). Unset for the local cluster; for workers
# started by hand, the same in a Dask configuration file (see the README).
WORKER_DASK_CONFIG: dict[str, object] = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def require_dask() -> None:
    """Raise a clear error when Dask's distributed scheduler is not installed."""
    if importlib.util.find_spec("distributed") is None or importlib.util.find_spec("dask") is None:
        raise InputError(
            'batch: Dask is not installed; install it with pip install "facesynth[dask]" '
            "(dask and distributed)"
        )


@contextlib.contextmanager
def connect(
    workers: int | None = None, scheduler: str | None = None, *, timeout_s: float = 30.0
) -> Iterator[Client]:
    """A Dask client: connected to ``scheduler`` (an address such as ``tcp://10.0.0.5:8786``)
    or, without one, to a local cluster of ``workers`` processes (default: the machine's
    cores) that is shut down on leaving. ``timeout_s``: how long to wait for the scheduler.

    Raises:
        InputError: both given, a worker count below 1, Dask missing, or no scheduler answering
            at the address.
    """
    require_dask()
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None and workers is not None:
        raise InputError("workers: give a worker count for a local cluster, or a scheduler, not both")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"scheduler: no Dask scheduler answers at {scheduler} ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    if not (isinstance(n, int) and n >= 1):
        raise InputError(f"workers: expected 1 or more, got {workers!r}")
    with (
        dask.config.set(WORKER_DASK_CONFIG),
        LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: two batches at once must not collide
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def dashboard_link(client: Client) -> str | None:
    """The scheduler's dashboard address, where it can show one (Dask draws it with bokeh,
    which facesynth does not install: ``pip install bokeh`` for the live task view)."""
    if importlib.util.find_spec("bokeh") is None or "dashboard" not in client.scheduler_info().get(
        "services", {}
    ):
        return None
    return str(client.dashboard_link)
