"""Single-pass kernels on CSR arrays (sorted column indices, no duplicates) for 1e6-DOF FE
matrices, where scipy's route (a transpose, a product with a selection matrix, masks over all
entries) costs 5-10x the one pass over the entries and as many again in first-touch page faults
of its temporaries (bench/RESULTS.md, "the 1e6 reduce beside its factorisation").
Compiled by numba on first use and cached beside this file.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.process import quiet_numba

quiet_numba()
from numba import njit, prange  # noqa: E402


def canonical(A: sp.spmatrix) -> sp.csr_matrix:
    """A as CSR with sorted column indices and no duplicate entries (what the kernels read); a
    CSR A itself when it is so, which then keeps scipy's verdict for the next call."""
    A = A if sp.isspmatrix_csr(A) else sp.csr_matrix(A)
    if not A.has_canonical_format:
        A = A.copy()
        A.sum_duplicates()
    return A


@njit(cache=True, nogil=True)
def _find(indices, start, end, j):
    """Position of column j in indices[start:end] (ascending), or -1."""
    lo, hi = start, end
    while lo < hi:
        mid = (lo + hi) // 2
        if indices[mid] < j:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < end and indices[lo] == j else -1


@njit(cache=True, nogil=True, parallel=True)
def _asymmetry(indptr, indices, data):
    """max |a_ij − a_ji| over the stored entries, a missing a_ji counting as 0: each strictly
    upper entry against its partner, then the strictly lower entries that are no one's partner."""
    n = len(indptr) - 1
    worst = np.zeros(n)
    unmatched = np.zeros(n, dtype=np.int64)      # per row: lower entries less the upper ones' partners found
    for i in prange(n):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j < i:
                unmatched[i] += 1
            elif j > i:
                q = _find(indices, indptr[j], indptr[j + 1], i)
                if q >= 0:
                    unmatched[i] -= 1
                worst[i] = max(worst[i], abs(data[p] - data[q]) if q >= 0 else abs(data[p]))
    if unmatched.sum() > 0:
        for i in prange(n):
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                if j < i and _find(indices, indptr[j], indptr[j + 1], i) < 0:
                    worst[i] = max(worst[i], abs(data[p]))
    return worst.max() if n else 0.0


def asymmetry(A: sp.spmatrix) -> float:
    """max |A − Aᵀ| (entrywise), without forming Aᵀ."""
    A = canonical(A)
    return float(_asymmetry(A.indptr, A.indices, A.data)) if A.nnz else 0.0


@njit(cache=True, nogil=True)
def _principal(indptr, indices, data, new, rows, upper):
    """A[rows][:, rows] (its upper triangle alone with `upper`): new[j] is column j's place in
    rows, −1 where it is not one of them."""
    counts = np.zeros(len(rows) + 1, dtype=indptr.dtype)
    for k in range(len(rows)):
        i = rows[k]
        lowest = k if upper else 0
        for p in range(indptr[i], indptr[i + 1]):
            if new[indices[p]] >= lowest:
                counts[k + 1] += 1
    out_ptr = np.cumsum(counts).astype(indptr.dtype)
    out_idx = np.empty(out_ptr[-1], dtype=indices.dtype)
    out_val = np.empty(out_ptr[-1], dtype=data.dtype)
    for k in range(len(rows)):
        i = rows[k]
        lowest = k if upper else 0
        w = out_ptr[k]
        for p in range(indptr[i], indptr[i + 1]):
            c = new[indices[p]]
            if c >= lowest:
                out_idx[w] = c
                out_val[w] = data[p]
                w += 1
    return out_ptr, out_idx, out_val


@njit(cache=True, nogil=True)
def _is_upper(indptr, indices):
    for i in range(len(indptr) - 1):
        if indptr[i] < indptr[i + 1] and indices[indptr[i]] < i:
            return False
    return True


def upper_principal(A: sp.spmatrix, rows: np.ndarray | None = None) -> sp.csr_matrix:
    """The upper triangle (diagonal included) of A[rows][:, rows], `rows` ascending (None: all
    of A, which is returned as it is when it holds no entry below the diagonal): the part of a
    symmetric matrix that a Cholesky factorisation reads."""
    A = canonical(A)
    if rows is None and _is_upper(A.indptr, A.indices):
        return A
    return _picked(A, np.arange(A.shape[0]) if rows is None else rows, True)


def principal(A: sp.spmatrix, rows: np.ndarray) -> sp.csr_matrix:
    """A[rows][:, rows], `rows` ascending, in one pass (scipy's two fancy indexings take 10x as long)."""
    return _picked(canonical(A), rows, False)


def _picked(A: sp.csr_matrix, rows, upper: bool) -> sp.csr_matrix:
    rows = np.asarray(rows, dtype=A.indices.dtype)
    new = np.full(A.shape[1], -1, dtype=A.indices.dtype)
    new[rows] = np.arange(len(rows), dtype=A.indices.dtype)
    ptr, idx, val = _principal(A.indptr, A.indices, A.data, new, rows, upper)
    return sp.csr_matrix((val, idx, ptr), shape=(len(rows), len(rows)))


@njit(cache=True, nogil=True, parallel=True)
def _nodal_product(indptr, indices, data, X, Y):
    """Y = (A ⊗ I3) X for X, Y (3n, k) in any memory order: Y[3i + r] = Σ_j a_ij X[3j + r],
    summed in the order of row i's entries."""
    n = len(indptr) - 1
    k = X.shape[1]
    for i in prange(n):
        acc = np.zeros((k, 3))
        for p in range(indptr[i], indptr[i + 1]):
            a, j = data[p], indices[p]
            for c in range(k):
                for r in range(3):
                    acc[c, r] += a * X[3 * j + r, c]
        for c in range(k):
            for r in range(3):
                Y[3 * i + r, c] = acc[c, r]


def nodal_product(A: sp.csr_matrix, X: np.ndarray) -> np.ndarray:
    """(A ⊗ I3) X for A (n x n) canonical CSR and X (3n, k) or (3n,), in X's memory order, without
    forming A ⊗ I3 or reordering X: a ninth of the entries of the product with A ⊗ I3."""
    if X.shape[0] != 3 * A.shape[0] or X.ndim > 2:                  # the kernel indexes unchecked
        raise ValueError(f"X: {X.shape}; allowed: (3n,) or (3n, k) with n = {A.shape[0]}")
    X2 = X.reshape(X.shape[0], -1) if X.ndim == 1 else X
    Y = np.empty_like(X2, dtype=np.result_type(A.dtype, X2.dtype))
    _nodal_product(A.indptr, A.indices, A.data, X2, Y)
    return Y.reshape(X.shape)
