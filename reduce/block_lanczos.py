"""Lowest eigenpairs of K φ = λ M φ nearest σ by block shift-and-invert Lanczos, in one process.

The operator S = (K − σM)⁻¹ M is self-adjoint in the M inner product, with eigenvalues
θ = 1/(λ − σ); the wanted λ nearest σ are its largest θ. The Krylov basis grows a block of p
vectors at a time, V_{j+1} B_j = S V_j − Σ_i V_i H_ij (block Lanczos, Golub & Underwood 1977),
M-orthonormal by full reorthogonalisation (the three-term recurrence against the last two blocks,
one block classical Gram–Schmidt pass against all, then Cholesky QR twice), never restarted. It
takes about twice the vectors of SLEPc's one-vector Krylov–Schur (20 modes: 112 in blocks of 8,
against ~51), but each block is one multi-right-hand-side solve with the Cholesky factor, 1.8–5x
cheaper per vector than a single solve at 1e6 DOFs (blocks of 8–32; bench/RESULTS.md, 2026-12-24).

A Ritz pair (θ, x = V y) is converged when ‖S x − θ x‖_M / θ = ‖B_m y_m‖ / θ ≤ tol (y_m: the
last block of y), SLEPc's relative criterion on the same operator, so the pairs are those its
Krylov–Schur returns. The converged vectors are then purified, x ← S x (one block solve), as
SLEPc does: what x keeps of a mode j far above σ shrinks by θ_j/θ. It matters for the Rayleigh
quotient xᵀKx of the callers' Rayleigh–Ritz, which weighs that part by λ_j: unpurified, a 1e-10
residual moves the lowest frequencies by ~1e-9 (Ericsson & Ruhe 1980; bench/RESULTS.md, 2026-12-24).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la

from contracts.errors import InputError

BLOCK = 8                   # vectors per block solve (bench/RESULTS.md, 2026-12-24)
MAX_BASIS = (160, 12)       # the basis at most 160 + 12·nev vectors (20 modes take 112 at 1e5–1e6 DOFs)


class BlockLanczos:
    """Eigenpairs of S = (K − σM)⁻¹ M for `nev` wanted values, with `solve(B) -> (K − σM)⁻¹ B`
    for a block B (n x p), M a scipy matrix. `locked` (n x r, M-orthonormal) are kept out of the
    basis: known eigenvectors (a free body's rigid modes)."""

    def __init__(self, solve, M, sigma: float, tol: float = 1e-10, block: int = BLOCK, seed: int = 0):
        self.solve, self.M, self.sigma, self.tol, self.block, self.seed = solve, M, sigma, tol, block, seed
        self.n_blocks = 0           # block solves, for the benchmarks

    def eigenpairs(self, nev: int, locked: np.ndarray | None = None):
        """(λ ascending, X (n x nev) M-orthonormal, the largest relative Ritz residual, the next λ
        (inf unless its Ritz pair is near convergence, residual ≤ 1e-3 θ))."""
        n, p = self.M.shape[0], self.block
        locked = np.zeros((n, 0)) if locked is None else locked
        self.M_locked = self.M @ locked
        V = [locked]                                        # M V is kept for the last two blocks only
        Vj, MVj = self._orthonormalise(np.random.default_rng(self.seed).standard_normal((n, p)), V, [])[1:3]
        columns, MV = [], []                                # H's columns, block by block
        while True:
            V.append(Vj)
            MV = MV[-1:] + [MVj]
            size = (len(columns) + 1) * p
            if size > MAX_BASIS[0] + MAX_BASIS[1] * nev or size + p > n - locked.shape[1]:
                raise InputError("reduction.modes", nev, f"block Lanczos did not converge {nev} eigenpairs in "
                                 f"{len(columns) * p} vectors; ask for fewer modes")
            W = self.solve(MVj)
            self.n_blocks += 1
            C, Vj, MVj, B = self._orthonormalise(W, V, MV)
            columns.append(C + [B])                          # H_ij = V_iᵀ M S V_j, i ≤ j; H_j+1,j = B_j
            theta, Y, res = self._ritz(columns, p)
            order = np.argsort(-theta)
            top = order[:nev]
            if len(top) == nev and np.all(res[top] <= self.tol * np.abs(theta[top])):
                nxt = order[nev] if len(order) > nev else None
                following = self.sigma + 1.0 / theta[nxt] if nxt is not None and res[nxt] <= 1e-3 * theta[nxt] \
                    else np.inf
                return (*self._vectors(theta[top], Y[:, top], V, res[top] / np.abs(theta[top])), following)

    def _orthonormalise(self, W, V, MV):
        """W less its M-projection on the locked block V[0] and the basis V[1:], then M-orthonormal
        by Cholesky QR: (C, V_new, M V_new, R) with W = Σ_i V_i C_i + V_new R over the basis blocks.
        The recurrence's terms first, with MV = M V of the last len(MV) blocks, then one pass
        against everything for what round-off left (complete reorthogonalisation)."""
        C = [0.0] * (len(V) - 1)
        first = len(V) - 1 - len(MV)
        for i, MVi in enumerate(MV, start=first):
            Ci = MVi.T @ W
            W -= V[1 + i] @ Ci
            C[i] = C[i] + Ci
        W -= V[0] @ (self.M_locked.T @ W)
        MW = self.M @ W
        Cs = [Vi.T @ MW for Vi in V[1:]]
        for i, (Vi, Ci) in enumerate(zip(V[1:], Cs)):
            W -= Vi @ Ci
            C[i] = C[i] + Ci
        MW = self.M @ W
        R = np.eye(W.shape[1])
        for _ in range(2):                         # a second pass restores orthonormality to round-off
            G = W.T @ MW
            L = la.cholesky(0.5 * (G + G.T), lower=True)
            W = la.solve_triangular(L, W.T, lower=True).T
            MW = la.solve_triangular(L, MW.T, lower=True).T
            R = L.T @ R
        return C, W, MW, R

    @staticmethod
    def _ritz(columns, p):
        """Ritz values θ, vectors Y of the symmetrised H (m x m), and the residuals ‖B_m y_m‖."""
        m = len(columns) * p
        H = np.zeros((m, m))
        for j, col in enumerate(columns):
            for i, Hij in enumerate(col[:len(columns)]):
                H[i * p:(i + 1) * p, j * p:(j + 1) * p] = Hij
        H = 0.5 * (H + H.T)
        theta, Y = la.eigh(H)
        return theta, Y, np.linalg.norm(columns[-1][-1] @ Y[-p:], axis=0)

    def _vectors(self, theta, Y, V, rel):
        """λ ascending and the purified Ritz vectors S V y, M-orthonormal and M-orthogonal to the
        locked V[0] (S amplifies what round-off left of them by their θ)."""
        order = np.argsort(1.0 / theta)                     # λ − σ = 1/θ ascending
        theta, Y = theta[order], Y[:, order]
        p = self.block
        X = sum(Vi @ Y[i * p:(i + 1) * p] for i, Vi in enumerate(V[1:]))
        X = self.solve(self.M @ X)
        X -= V[0] @ (self.M_locked.T @ X)
        MX = self.M @ X
        L = la.cholesky(X.T @ MX, lower=True)
        X = la.solve_triangular(L, X.T, lower=True).T
        return self.sigma + 1.0 / theta, X, float(rel.max())
