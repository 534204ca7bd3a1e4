"""BLAS threads: one per process unless the user chose otherwise.

mjslew's matrices are small (at most a few hundred rows); on them a threaded OpenBLAS spends
more time waking threads than computing (an 82x82 ``eigh``: 160 ms threaded, 1.2 ms on one
thread, measured on 2 cores), and parallel runs (one process per core) oversubscribe.  The
``mjslew`` command calls :func:`pin_blas` before numpy is imported; a program that starts
worker processes can call it at the top of each worker (or before importing numpy).

This module imports nothing heavy: importing it never loads numpy.
"""

from __future__ import annotations

import os
import sys

__all__ = ["BLAS_VARS", "pin_blas"]

# the variables the common BLAS builds read when they load (OpenBLAS, OpenMP builds, MKL)
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas(n: int = 1) -> str:
    """Limit BLAS to ``n`` threads in this process (and the processes it starts), unless the
    user set any of :data:`BLAS_VARS`.

    Parameters
    ----------
    n : int
        Threads per process (default 1).

    Returns
    -------
    str
        What happened: ``"user"`` (a variable was set: nothing changed), ``"env"`` (the
        variables were set before numpy loaded: BLAS reads them when it starts),
        ``"threadpoolctl"`` (numpy was already loaded; its running pools were limited), or
        ``"late"`` (numpy was already loaded and threadpoolctl is not installed: only child
        processes are affected).
    """
    if any(os.environ.get(v) for v in BLAS_VARS):
        return "user"
    for v in BLAS_VARS:
        os.environ[v] = str(int(n))
    if "numpy" not in sys.modules:
        return "env"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return "late"
    threadpool_limits(limits=int(n), user_api="blas")
    return "threadpoolctl"
