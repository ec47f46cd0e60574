"""OpenBLAS's thread count for a stretch of code, restored after.

The block solves with a Cholesky factor and block Lanczos's products (tall and skinny: n x p,
p ≤ 16) are bound by memory traffic, not arithmetic: a second BLAS thread does not make them
faster on a quiet machine of 2 cores, and where another process holds a core, OpenBLAS's threads
wait for each other: with one other job running, at 1e5 DOFs, the block solves took 1.4–3.2x and
the Lanczos work 2.2–3.6x as long on two threads as on one (bench/RESULTS.md, "the static
solutions as the Lanczos start block"). The factorisation, bound by arithmetic, keeps them all.
With another BLAS than OpenBLAS this changes nothing.
"""
from __future__ import annotations

import ctypes
from contextlib import contextmanager


def _openblas():
    try:
        lib = ctypes.CDLL("libopenblas.so.0")        # the process's own copy when one is loaded
        lib.openblas_get_num_threads, lib.openblas_set_num_threads
        return lib
    except (OSError, AttributeError):
        return None


_LIB = _openblas()
ALL = _LIB.openblas_get_num_threads() if _LIB is not None else None   # OPENBLAS_NUM_THREADS or the cores


@contextmanager
def blas_threads(n: int | None):
    """OpenBLAS on n threads inside (None: ALL, as at import), the count before after."""
    if _LIB is None:
        yield
        return
    before = _LIB.openblas_get_num_threads()
    _LIB.openblas_set_num_threads(ALL if n is None else n)
    try:
        yield
    finally:
        _LIB.openblas_set_num_threads(before)
