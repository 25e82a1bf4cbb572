"""Batches on Dask (beyond the paper; issue 17): many projects' builds as one task graph, and
long renders split into frame ranges, on a local cluster or any Dask scheduler. Needs the
``dask`` extra (``pip install "facesynth[dask]"``)."""

from facesynth.batch.build import BatchReport, ProjectResult, batch_build
from facesynth.batch.cluster import WORKER_ENV, connect, dashboard_link, require_dask
from facesynth.batch.render import render_in_chunks

__all__ = [
    "WORKER_ENV",
    "BatchReport",
    "ProjectResult",
    "batch_build",
    "connect",
    "dashboard_link",
    "render_in_chunks",
    "require_dask",
]
