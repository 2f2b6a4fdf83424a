"""One BLAS/OpenMP thread per process unless the environment says otherwise, set before numpy loads.

The matrices of cpsdesign have at most a few hundred rows, where BLAS threads gain nothing, and
on a shared machine they cost much more than that (docs/decisions.md, "One BLAS thread"). The
console script calls :func:`single_blas_thread` first; so do the test suite and the benchmarks.
This module imports nothing but :mod:`os`, so it can run before numpy does.
"""

from __future__ import annotations

import os

__all__ = ["BLAS_THREAD_VARS", "single_blas_thread"]

#: The thread-count variables numpy's BLAS (OpenBLAS, MKL) and OpenMP read when they load.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_blas_thread() -> None:
    """Set every :data:`BLAS_THREAD_VARS` the environment leaves unset to 1 (no effect once numpy is loaded)."""
    for var in BLAS_THREAD_VARS:
        os.environ.setdefault(var, "1")
