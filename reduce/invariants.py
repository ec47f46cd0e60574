"""Reduced inertia invariants of a solid Lagrange body (docs/theory.md section 3).

With node coordinates X (n x 3, body frame), the mode matrix Φ (3n x m, dof 3*i+k is
component k of node i, Φ_k = Φ[k::3]) and the scalar consistent mass M_s (n x n):
  m       = 1ᵀ M_s 1            ()            I1 = ∫ρ dV
  s0      = Xᵀ M_s 1            (3,)          I2 = ∫ρ x̄ dV
  I3[k]   = 1ᵀ M_s Φ_k          (3, m)        I3 = ∫ρ Φ dV = S̄ Φ
  P0[k,l] = X_kᵀ M_s X_l        (3, 3)        I7 = tr(P0) I − P0;        P0 = x̄ᵀ S_kl x̄
  P1[k,l] = X_kᵀ M_s Φ_l        (3, 3, m)     I4 = ε_abc P1[b,c], I5, I8; P1 = x̄ᵀ S_kl Φ
  P2[k,l] = Φ_kᵀ M_s Φ_l        (3, 3, m, m)  I6 = Σ_k P2[k,k] = Φᵀ M Φ, I9; P2 = Φᵀ S_kl Φ
These are the nine classical invariants (Adams/Simpack I1…I9, Shabana ch. 5) in compact form,
because S_kl = M_s ⊗ e_k e_lᵀ and S̄_k = (1ᵀ M_s) ⊗ e_kᵀ for Lagrange bases.

At run time, with u = x̄ + Φ q (multibody/kernels/bodies.py _body3_moments):
  S(q) = s0 + I3 q,  P(q)[k,l] = P0 + P1[k,l] q + P1[l,k] q + qᵀ P2[k,l] q,  J = tr(P) I − P.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError
from contracts.tensors import inertia


def invariants(M_s: sp.spmatrix, X: np.ndarray, Phi: np.ndarray) -> dict:
    """The invariants above as a dict (mass, s0, I3, P0, P1, P2). Cost O(nnz·m + n·m²):
    one sparse product M_s Φ_l for all l at once, then dense products.

    P0 and P2 are symmetrised (P0 = P0ᵀ, P2[k,l] = P2[l,k]ᵀ exactly), as M_s is symmetric."""
    X = np.asarray(X, dtype=float)
    Phi = np.asarray(Phi, dtype=float)
    n = X.shape[0] if X.ndim == 2 else -1
    if X.ndim != 2 or X.shape[1] != 3:
        raise InputError("invariants X shape", X.shape, "allowed: (n, 3)")
    if M_s.shape != (n, n):
        raise InputError("invariants M_s shape", M_s.shape, f"allowed: (n, n) = ({n}, {n})")
    if Phi.ndim != 2 or Phi.shape[0] != 3 * n:
        raise InputError("invariants Phi shape", Phi.shape, f"allowed: (3n, m) with 3n = {3 * n}")
    m = Phi.shape[1]
    A = Phi.reshape(n, 3 * m)                    # row i = [Φ_x[i], Φ_y[i], Φ_z[i]]
    MA = np.asarray(M_s @ A)                     # [M_s Φ_x, M_s Φ_y, M_s Φ_z]   O(nnz·m)
    MX = np.asarray(M_s @ X)                     # M_s X_l
    ones = np.ones(n)
    mass = float(ones @ (M_s @ ones))            # m = 1ᵀ M_s 1
    s0 = X.T @ (M_s @ ones)                      # s0 = Xᵀ M_s 1
    I3 = (ones @ MA).reshape(3, m)               # I3[k] = 1ᵀ M_s Φ_k
    P0 = X.T @ MX                                # P0[k,l] = X_kᵀ M_s X_l
    P0 = 0.5 * (P0 + P0.T)
    P1 = (X.T @ MA).reshape(3, 3, m)             # P1[k,l] = X_kᵀ M_s Φ_l
    C = A.T @ MA                                 # C[(k,a),(l,b)] = (Φ_kᵀ M_s Φ_l)[a,b]   O(n·m²)
    C = 0.5 * (C + C.T)
    P2 = C.reshape(3, m, 3, m).transpose(0, 2, 1, 3).copy()   # P2[k,l] = Φ_kᵀ M_s Φ_l
    return {"mass": mass, "s0": s0, "I3": I3, "P0": P0, "P1": P1, "P2": P2}


def mass_properties(inv: dict) -> dict:
    """mass, center_of_mass c = s0/m and inertia about c, J_c = tr(P_c) I − P_c with
    P_c = P0 − m c cᵀ, of the undeformed body (body frame, body axes). The shift loses digits
    when |c|² m ≫ |J_c| (a frame far from the body)."""
    m = inv["mass"]
    c = inv["s0"] / m
    Pc = inv["P0"] - m * np.outer(c, c)
    return {"mass": m, "center_of_mass": c, "inertia": inertia(Pc)}
