"""Inertia shape integrals of a solid Lagrange body from its scalar consistent mass matrix.

With the vector basis N = φ ⊗ I3 (dof 3*i + k is component k of node i):
  S_kl = ∫ρ N_kᵀ N_l dV = M_s ⊗ e_k e_lᵀ                (seed: S_kl = ∫ρ S_kᵀ S_l dV)
  S̄_k  = ∫ρ N_k dV     = (1ᵀ M_s) ⊗ e_kᵀ                (Lagrange bases sum to one)
  S_ff = S_xx + S_yy + S_zz = M_s ⊗ I3 = M
(Zwölfer & Gerstmayr, Multibody Syst Dyn 49 (2020), docs/theory.md section 3.)
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .csr import canonical, nodal_product, principal


def nodal_masses(M_s: sp.spmatrix) -> np.ndarray:
    """1ᵀ M_s: the consistent-mass weight of each node (sums to the body's mass)."""
    return np.asarray(M_s.sum(axis=0)).ravel()


def S_bar(M_s: sp.spmatrix) -> sp.csr_matrix:
    """S̄ (3 x 3n): S̄ q is the first moment ∫ρ u dV of a nodal displacement field q."""
    w = nodal_masses(M_s)
    return sp.kron(w[None, :], sp.identity(3), format="csr")


def S_kl(M_s: sp.spmatrix, k: int, l: int) -> sp.csr_matrix:
    """S_kl (3n x 3n): pᵀ S_kl q = ∫ρ u_k(p) u_l(q) dV."""
    e = sp.csr_matrix(([1.0], ([k], [l])), shape=(3, 3))
    return sp.kron(M_s, e, format="csr")


def vector_mass(M_s: sp.spmatrix) -> sp.csr_matrix:
    """M = S_ff = M_s ⊗ I3."""
    return sp.kron(M_s, sp.identity(3), format="csr")


class VectorMass:
    """M = M_s ⊗ I3 as an operator on blocks of vectors, never formed: (M X)[3i + r] =
    Σ_j (M_s)_ij X[3j + r] (preprocess/csr.py nodal_product), a ninth of M's entries to read and
    none of its memory (0.31 GiB at 1e6 P2 DOFs), the same terms summed in the same order as with
    M. `explicit()` forms M where a sparse matrix is needed (a factorisation, PETSc)."""

    def __init__(self, M_s: sp.spmatrix):
        self.M_s = canonical(M_s)
        n = self.M_s.shape[0]
        self.shape, self.dtype = (3 * n, 3 * n), self.M_s.dtype

    def __matmul__(self, X):
        if sp.issparse(X):
            return self.explicit() @ X
        return nodal_product(self.M_s, np.asarray(X, dtype=float))

    def diagonal(self) -> np.ndarray:
        return np.repeat(self.M_s.diagonal(), 3)

    def explicit(self) -> sp.csr_matrix:
        return vector_mass(self.M_s)

    def restricted(self, dofs: np.ndarray):
        """Its principal submatrix on `dofs` (ascending): a VectorMass when they are whole nodes
        (3a, 3a + 1, 3a + 2), else None."""
        dofs = np.asarray(dofs)
        triples = dofs.reshape(-1, 3) if len(dofs) % 3 == 0 else None
        if triples is None or not np.array_equal(triples, 3 * (triples[:, :1] // 3) + np.arange(3)):
            return None
        nodes = triples[:, 0] // 3
        return VectorMass(principal(self.M_s, nodes))


def explicit(M):
    """M as a sparse matrix: a VectorMass formed, anything else as it is."""
    return M.explicit() if isinstance(M, VectorMass) else M
