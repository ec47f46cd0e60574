"""Orthonormal modal bases: Rayleigh–Ritz on a reduction basis, rigid-body modes, damping."""
from __future__ import annotations

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp


def rayleigh_ritz(K: sp.spmatrix, M: sp.spmatrix, Phi: np.ndarray):
    """Φ V with (Φᵀ K Φ) V = (Φᵀ M Φ) V Λ: reduced M = I and K = Λ (frequencies reportable).
    An empty basis (no modes kept) stays empty."""
    if Phi.shape[1] == 0:
        return np.zeros(0), Phi
    Kr, Mr = Phi.T @ (K @ Phi), Phi.T @ (M @ Phi)
    lam, V = la.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    Phi = Phi @ V
    # One more M-orthonormalisation pass: eigh's V is M_r-orthonormal to round-off only.
    L = la.cholesky(Phi.T @ (M @ Phi), lower=True)
    Phi = la.solve_triangular(L, Phi.T, lower=True).T
    return lam, Phi


def m_orthonormalise(M: sp.spmatrix, R: np.ndarray) -> np.ndarray:
    L = la.cholesky(R.T @ (M @ R), lower=True)
    return la.solve_triangular(L, R.T, lower=True).T


def damping_matrix(omega: np.ndarray, rayleigh=None, ratio=None) -> np.ndarray:
    """Modal damping in orthonormal coordinates: D = α I + β Ω² (Rayleigh D = αM + βK) + 2ζΩ."""
    d = np.zeros_like(omega)
    if rayleigh is not None:
        d += rayleigh[0] + rayleigh[1] * omega**2
    if ratio is not None:
        d += 2 * ratio * omega
    return np.diag(d)
