"""LU without pivoting of a band matrix, in place, and its solve: the factorisation of the
constraints' Schur complement Φ_x H⁻¹ Φ_xᵀ in the step (kernels/step.py), banded in the rows'
order of pattern.band_order. Its symmetric part is positive definite when H's is (mass,
K/β', (γ'/β') D, and velocity terms of order h) and Φ_x has full rank, so no pivoting is
needed (Golub & Van Loan, Matrix Computations, 4th ed., section 4.2.1: an LU factorisation
without pivoting exists for such matrices).

Storage: B (n, 2 hw + 1) with B[i, hw + j − i] = A[i, j] for |i − j| ≤ hw; the factors replace
A (L unit lower, below the diagonal; U on and above it). Cost n hw² to factor, n hw to solve.
"""
from __future__ import annotations

import numpy as np

from .core import jit

LinAlgError = np.linalg.LinAlgError


@jit
def band_lu(B, hw):
    """A = L U in place (Doolittle, row by row below the pivot)."""
    n = B.shape[0]
    for k in range(n):
        p = B[k, hw]
        if not abs(p) > 0.0:
            raise LinAlgError("Singular matrix")
        for i in range(k + 1, min(k + hw + 1, n)):
            li = B[i, hw + k - i] / p
            B[i, hw + k - i] = li
            if li != 0.0:
                for j in range(k + 1, min(k + hw + 1, n)):
                    B[i, hw + j - i] -= li * B[k, hw + j - k]


@jit
def band_solve(B, hw, z):
    """z ← A⁻¹ z from band_lu's factors: L y = z forwards, then U x = y backwards."""
    n = B.shape[0]
    for i in range(n):
        s = z[i]
        for j in range(max(0, i - hw), i):
            s -= B[i, hw + j - i] * z[j]
        z[i] = s
    for i in range(n - 1, -1, -1):
        s = z[i]
        for j in range(i + 1, min(i + hw + 1, n)):
            s -= B[i, hw + j - i] * z[j]
        z[i] = s / B[i, hw]
