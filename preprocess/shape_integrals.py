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
