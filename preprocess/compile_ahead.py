"""preprocess's numba kernels (preprocess/csr.py, preprocess/stress_operator.py) compiled into
numba's cache on a small matrix and one cell, for the types the FE file's reader and the reduce
stage call them with (int32 CSR indices, float64 values, modes in C and Fortran order). `make`
runs it while apt installs the FE stack, as multibody.compile_ahead, so that a fresh machine's
first reduce finds them compiled (~6 s of compile on this project's 2-core machine).

    python -m preprocess.compile_ahead

Needs numpy, scipy and numba only; prints the seconds it took. Nothing depends on it: a kernel
still missing compiles on first use.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp


def compile_kernels() -> float:
    """Call each kernel once; the seconds it took."""
    from . import csr
    from .stress_operator import nodal_stress_sums
    t0 = time.perf_counter()
    n = 4
    A = sp.csr_matrix(np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1))
    A.indptr, A.indices = A.indptr.astype(np.int32), A.indices.astype(np.int32)
    csr.asymmetry(A)
    csr.upper_principal(A)
    csr.principal(A, np.arange(2))
    X = np.ones((3 * n, 2))
    csr.nodal_product(A, X)
    csr.nodal_product(A, np.asfortranarray(X))
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    U = np.zeros((4, 3, 2))
    nodal_stress_sums(nodes, np.array([[0, 1, 2, 3]]), 1.0, 1.0, U, np.zeros((2, 4, 6)))
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"{compile_kernels():.1f}")
