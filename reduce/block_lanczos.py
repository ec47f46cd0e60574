"""Lowest eigenpairs of K φ = λ M φ nearest σ by block shift-and-invert Lanczos, in one process.

The operator S = (K − σM)⁻¹ M is self-adjoint in the M inner product, with eigenvalues
θ = 1/(λ − σ); the wanted λ nearest σ are its largest θ. The Krylov basis grows a block of p
vectors at a time, V_{j+1} B_j = S V_j − Σ_i V_i H_ij (block Lanczos, Golub & Underwood 1977),
M-orthonormal (the three-term recurrence against the last two blocks, then Cholesky QR twice),
never restarted. Orthogonality to the older blocks is measured at every block (their inner
products with it) and restored by one classical Gram–Schmidt pass against all of them where it
is lost beyond LOST, far below the √ε that keeps the Ritz values exact (Simon, Math. Comp. 42
(1984) 115–142): at 1e5 DOFs the recurrence alone kept it to 3–7e-12 in every block, at 1e6 half
the blocks needed the pass (the Lanczos work 5.5 → 4.6 s there).

The first block is the span of `start` when the caller has one: static solutions (K − σM)⁻¹ F
it needs anyway (Craig–Bampton's load cases) are smooth, mostly the lowest modes, and converge
20 modes in 11 blocks of 12 against 14 blocks of 8 from a random block (bench/RESULTS.md, "the
static solutions as the Lanczos start block"). Each block is one multi-right-hand-side solve
with the Cholesky factor, 1.8–5x cheaper per vector than a single solve at 1e6 DOFs.

A Ritz pair (θ, x = V y) is converged when ‖S x − θ x‖_M / θ = ‖B_m y_m‖ / θ ≤ tol (y_m: the
last block of y), SLEPc's relative criterion on the same operator, so the pairs are those its
Krylov–Schur returns. The converged vectors are then purified, x ← S x, as SLEPc does: what x
keeps of a mode j far above σ shrinks by θ_j/θ. It matters for the Rayleigh quotient xᵀKx of
the callers' Rayleigh–Ritz, which weighs that part by λ_j: unpurified, a 1e-10 residual moves
the lowest frequencies by ~1e-9 (Ericsson & Ruhe 1980; bench/RESULTS.md, 2026-12-24). S x needs
no solve: S V = V_ext H_ext, the coefficients the orthonormalisation split each block's solve
into (H as computed, not symmetrised, with the block after the last), exact to round-off.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la

from contracts.errors import InputError

BLOCK = 8                   # vectors per block solve from a random start (bench/RESULTS.md, 2026-12-24)
MAX_START = 16              # a start block of more independent vectors keeps its 16 leading directions
MAX_BASIS = (160, 12)       # the basis at most 160 + 12·nev vectors (20 modes take 112–132 at 1e5–1e6 DOFs)
LOST = 1e-10                # orthogonality to the basis lost beyond this (relative) is restored


class BlockLanczos:
    """Eigenpairs of S = (K − σM)⁻¹ M for `nev` wanted values, with `solve(B) -> (K − σM)⁻¹ B`
    for a block B (n x p), M a scipy matrix. `locked` (n x r, M-orthonormal) are kept out of the
    basis: known eigenvectors (a free body's rigid modes)."""

    def __init__(self, solve, M, sigma: float, tol: float, block: int = BLOCK, seed: int = 0):
        self.solve, self.M, self.sigma, self.tol, self.block, self.seed = solve, M, sigma, tol, block, seed
        self.n_blocks = 0           # block solves, for the benchmarks

    def eigenpairs(self, nev: int, locked: np.ndarray | None = None, start: np.ndarray | None = None):
        """(λ ascending, X (n x nev) M-orthonormal, the largest relative Ritz residual, the next λ
        (inf unless its Ritz pair is near convergence, residual ≤ 1e-3 θ)). `start` (n x q): the
        first block spans its columns (dependent ones dropped; random ones added up to `block`)."""
        n = self.M.shape[0]
        self.locked = locked = np.zeros((n, 0)) if locked is None else locked
        self.M_locked = self.M @ locked
        first, M_first = self._start_block(start)
        p = self.block = first.shape[1]
        cap = min(MAX_BASIS[0] + MAX_BASIS[1] * nev, n - locked.shape[1] - p) // p * p
        V = [first]                 # the basis' blocks, each its own array: glibc reuses the heap freed
        H = np.zeros((cap + p, cap))  # by the factorisation for them, not for one large array (+1.2 GiB at 1e6)
        recurrence = [(0, M_first)]                          # (block, M V) of the last two blocks
        m = 0                                                # columns of H: blocks solved × p
        while True:
            if m + p > cap:
                raise InputError("reduction.modes", nev, f"block Lanczos did not converge {nev} eigenpairs in "
                                 f"{m} vectors; ask for fewer modes")
            W = self.solve(recurrence[-1][1])
            self.n_blocks += 1
            C, W, MW, B = self._orthonormalise(W, V, recurrence)
            H[:m + p, m:m + p], H[m + p:m + 2 * p, m:m + p] = C, B   # H_ij = V_iᵀ M S V_j, H_j+1,j = B_j
            V.append(W)
            recurrence = recurrence[-1:] + [(len(V) - 1, MW)]
            m += p
            theta, Y = la.eigh(0.5 * (H[:m, :m] + H[:m, :m].T))
            res = np.linalg.norm(B @ Y[-p:], axis=0)
            order = np.argsort(-theta)
            top = order[:nev]
            if len(top) == nev and np.all(res[top] <= self.tol * np.abs(theta[top])):
                nxt = order[nev] if len(order) > nev else None
                following = self.sigma + 1.0 / theta[nxt] if nxt is not None and res[nxt] <= 1e-3 * theta[nxt] \
                    else np.inf
                del recurrence, W, MW                        # the basis' memory goes as X is formed
                return (*self._vectors(theta[top], Y[:, top], V, H[:m + p, :m],
                                       res[top] / np.abs(theta[top])), following)

    def _start_block(self, start):
        """The first block and M times it: `start`'s span less the locked vectors, M-orthonormal,
        its directions of M-Gram eigenvalue below 1e-10 of the largest dropped, at most MAX_START;
        random directions up to `block`. A random block without `start`."""
        n = self.M.shape[0]
        rng = np.random.default_rng(self.seed)
        if start is None or not start.shape[1]:
            return self._orthonormalise(rng.standard_normal((n, self.block)), [], [])[1:3]
        S = np.array(start, dtype=float, order="F")
        S -= self.locked @ (self.M_locked.T @ S)
        S /= np.maximum(np.linalg.norm(S, axis=0), np.finfo(float).tiny)
        MS = self.M @ S
        g, U = la.eigh(S.T @ MS)
        keep = np.flatnonzero(g > 1e-10 * g.max())[::-1][:MAX_START]
        T = U[:, keep] / np.sqrt(g[keep])
        S, MS = S @ T, MS @ T                      # M S T: the product once, not again for the block
        if S.shape[1] < self.block:
            R = rng.standard_normal((n, self.block - S.shape[1])) / np.sqrt(n)
            S, MS = np.hstack([S, R]), np.hstack([MS, self.M @ R])
        return self._orthonormalise(S, [], [], MS)[1:3]

    def _orthonormalise(self, W, V, recurrence, MW=None):
        """W less its M-projection on the locked vectors and the basis' blocks V, then M-orthonormal
        by Cholesky QR: (C (Σ p_i x p), W_new, M W_new, R) with W = Σ V_i C_i + W_new R (+ locked
        part). The recurrence's terms first, with (i, M V_i) of the last blocks, then one pass
        against everything where round-off left more than LOST of it. `MW`: M W where known (the
        start block, without V or recurrence), updated along instead of formed again."""
        p = W.shape[1]
        W = np.asfortranarray(W)                   # updated in place by BLAS: no n x p temporaries
        C = np.zeros((sum(Vi.shape[1] for Vi in V), p))
        rows = np.cumsum([0] + [Vi.shape[1] for Vi in V])
        for i, MVi in recurrence:
            Ci = MVi.T @ W
            W = _subtract_product(W, V[i], Ci)
            C[rows[i]:rows[i + 1]] += Ci
        if self.locked.shape[1]:
            P = self.M_locked.T @ W
            W = _subtract_product(W, self.locked, P)
            if MW is not None:
                MW = _subtract_product(np.asfortranarray(MW), self.M_locked, P)
        if MW is None or recurrence:
            MW = self.M @ W
        if V:
            Cs = [Vi.T @ MW for Vi in V]
            size = np.sqrt(np.maximum(np.einsum("ij,ij->j", W, MW), 0.0))     # ‖w‖_M per column
            if max(np.abs(Ci).max() for Ci in Cs) > LOST * size.max():
                for i, (Vi, Ci) in enumerate(zip(V, Cs)):
                    W = _subtract_product(W, Vi, Ci)
                    C[rows[i]:rows[i + 1]] += Ci
                MW = self.M @ W
        R = np.eye(p)
        for _ in range(2):                         # a second pass restores orthonormality to round-off
            G = W.T @ MW
            L = la.cholesky(0.5 * (G + G.T), lower=True, check_finite=False)
            W, MW = _right_solve_lt(W, L), _right_solve_lt(MW, L)
            R = L.T @ R
        return C, W, MW, R

    def _vectors(self, theta, Y, V, H_ext, rel):
        """λ ascending and the purified Ritz vectors S V y = V_ext (H_ext y) (V_ext: the blocks V,
        the last one after the last solved), M-orthonormal and M-orthogonal to the locked vectors
        (S amplifies what round-off left of them by their θ). Empties V."""
        order = np.argsort(1.0 / theta)                     # λ − σ = 1/θ ascending
        theta, Y = theta[order], Y[:, order]
        Z = H_ext @ Y
        X = np.zeros((V[0].shape[0], Y.shape[1]), order="F")
        row = 0
        while V:                                            # each block let go once used: the basis
            Vi = V.pop(0)                                   # is not kept beside X and M X
            X = _subtract_product(X, Vi, -Z[row:row + Vi.shape[1]])
            row += Vi.shape[1]
            del Vi
        X -= self.locked @ (self.M_locked.T @ X)
        L = la.cholesky(X.T @ (self.M @ X), lower=True)
        return self.sigma + 1.0 / theta, _right_solve_lt(X, L), float(rel.max())


def _subtract_product(W, A, B):
    """W − A B, in place where W is Fortran-ordered (BLAS dgemm)."""
    return la.blas.dgemm(-1.0, A, B, 1.0, W, overwrite_c=True)


def _right_solve_lt(X, L):
    """X L⁻ᵀ, in place where X is contiguous in either order (BLAS dtrsm; L lower triangular)."""
    if X.flags.f_contiguous:
        return la.blas.dtrsm(1.0, L, X, side=1, lower=1, trans_a=1, overwrite_b=True)
    return la.blas.dtrsm(1.0, L, X.T, side=0, lower=1, overwrite_b=True).T    # Xᵀ ← L⁻¹ Xᵀ
