"""The modes of a beam model on its constrained system (seed eq. 18–19), M-orthonormal.

The lowest `reduction.modes` eigenpairs of B2ᵀ K B2 v = λ B2ᵀ M B2 v, dense LAPACK up to
DENSE_BELOW coordinates, scipy's shift-invert Lanczos above; the nodal modes are Φ = B2 V
(reduced M = I, K = diag(ω²)). A free beam: B2 = I, the rigid motions are dropped and the rest
made M-orthogonal to them (mean axes at the centre of mass).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from contracts.errors import InputError

from ..modal_basis import rayleigh_ritz

DENSE_BELOW = 3000               # constrained coordinates: dense eigensolver below, sparse above


def available_modes(n: int, rigid: int = 0) -> int:
    """The most elastic modes of n constrained coordinates with `rigid` rigid motions dropped:
    all of them densely, one fewer for the sparse Lanczos (it cannot compute all)."""
    return n - rigid - (1 if n > DENSE_BELOW else 0)


def constrained_modes(K, M, B2, n_modes: int, rigid=None, field: str = "reduction.modes"):
    """(λ (m,), Φ (N, m), solver): the lowest modes of the constrained system, Φ = B2 V
    M-orthonormal, and which eigensolver found them ("dense", "sparse", "none").
    With `rigid` (N, r) and B2 = I: the r rigid modes are dropped (free–free)."""
    K, M, B2 = sp.csr_matrix(K), sp.csr_matrix(M), sp.csr_matrix(B2)
    N = K.shape[0]
    if n_modes == 0:
        return np.zeros(0), np.zeros((N, 0)), "none"
    Kc, Mc = (B2.T @ K @ B2).tocsc(), (B2.T @ M @ B2).tocsc()
    n = Kc.shape[0]
    nr = 0 if rigid is None else rigid.shape[1]
    k = n_modes + nr
    if n_modes > available_modes(n, nr):
        raise InputError(field, n_modes, f"allowed: at most {available_modes(n, nr)} "
                         f"for this many elements ({n} constrained coordinates); use more elements")
    if n <= DENSE_BELOW:
        lam, V = la.eigh(Kc.toarray(), Mc.toarray(), subset_by_index=[0, k - 1])
        solver = "dense"
    else:
        ratio = Kc.diagonal() / np.where(Mc.diagonal() > 0, Mc.diagonal(), np.inf)
        sigma = 0.0 if rigid is None else -1e-8 * float(ratio.max())
        lam, V = spla.eigsh(Kc, k=k, M=Mc, sigma=sigma, which="LM")
        solver = "sparse"
    order = np.argsort(lam)
    Phi = B2 @ V[:, order]
    if nr:
        Phi = Phi[:, nr:]
        R = np.asarray(rigid, float)
        MR = np.asarray(M @ R)
        Phi = Phi - R @ la.solve(R.T @ MR, MR.T @ Phi)                  # M-orthogonal to rigid motions
    lam, Phi = rayleigh_ritz(K, M, Phi)
    A = np.abs(Phi)                                                     # deterministic signs: the first
    big = np.argmax(A >= (1 - 1e-6) * A.max(axis=0), axis=0)            # of the largest entries > 0
    Phi = Phi * np.sign(Phi[big, np.arange(Phi.shape[1])])
    return np.clip(lam, 0.0, None), Phi, solver
