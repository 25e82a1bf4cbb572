"""Thread policy: one BLAS thread per process, parallelism from the compiled kernels.

facesynth's linear algebra is on small matrices (tens to a few hundred unknowns), where
OpenBLAS's threads cost more than they give; worse, after each call they spin for a while and
steal the cores from numba's parallel kernels. Measured on the 2-core development machine: an
RBF fit at 112 centres 45 ms -> 3 ms and its evaluation on 26,719 vertices 43 ms -> 18.5 ms with
one BLAS thread. Set ``FACESYNTH_BLAS_THREADS`` to choose another count (0 leaves BLAS alone).
"""

from __future__ import annotations

import os
import sys

__all__ = ["limit_blas_threads"]

ENV = "FACESYNTH_BLAS_THREADS"


def limit_blas_threads() -> None:
    """Apply the policy above, once, at import of facesynth."""
    wanted = int(os.environ.get(ENV, "1"))
    if wanted <= 0:
        return
    if "numpy" not in sys.modules:
        # Not loaded yet: OpenBLAS reads this when numpy and scipy load it.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", str(wanted))
        return
    # Already loaded by the caller: limit the loaded libraries (scipy's own copy included).
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=wanted, user_api="blas")
