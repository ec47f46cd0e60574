"""Unit load cases of geometric stiffening (contracts.rom.INERTIAL_CASES, INTERFACE_LOADS), as
body-frame acceleration fields and nodal load vectors, and the inertia relief of free bodies.

Inertial cases: the d'Alembert body force −ρ a_c(x̄) of a unit acceleration field (Wallrapp,
"Standardization of flexible body modeling in multibody system codes", Mech. Struct. Mach. 22
(1994), the 12 inertia load cases of the SID file):
  acc_i:     a = e_i                          (translation of the frame origin, minus gravity)
  angacc_i:  a = e_i × x̄                      (angular acceleration)
  omega_ij:  a = (e_i e_jᵀ + e_j e_iᵀ) x̄ (i < j),  (e_i e_iᵀ − I) x̄ (i = j),
             so that Σ_{i≤j} ω_i ω_j a_ij = ω × (ω × x̄)   (centripetal acceleration)
These fields are linear in x̄, so an isoparametric solid interpolates them exactly and the
consistent load is f_c = −M a_c(X) (M the consistent mass, X the node coordinates).
"""
from __future__ import annotations

import numpy as np

from contracts.rom import INERTIAL_CASES
from contracts.tensors import skew



def acceleration_matrices() -> np.ndarray:
    """(12, 3, 4) affine maps a_c(x̄) = T_c[:, :3] x̄ + T_c[:, 3] of the inertial cases."""
    E = np.eye(3)
    T = np.zeros((len(INERTIAL_CASES), 3, 4))
    for i in range(3):
        T[i, :, 3] = E[i]                                        # acc_i
        T[3 + i, :, :3] = skew(E[i][None])[0]                    # angacc_i: e_i × x̄
    for c, name in enumerate(INERTIAL_CASES[6:], start=6):
        i, j = ("xyz".index(name[-2]), "xyz".index(name[-1]))
        T[c, :, :3] = np.outer(E[i], E[j]) + np.outer(E[j], E[i]) if i != j else np.outer(E[i], E[i]) - E
    return T


def acceleration_fields(X: np.ndarray) -> np.ndarray:
    """a_c at the points X (n, 3): (3n, 12), row 3*i + k is component k at point i."""
    T = acceleration_matrices()
    a = np.einsum("ckl,nl->nkc", T[:, :, :3], X) + T[:, :, 3].T[None]
    return a.reshape(-1, len(T))


def solid_inertial_loads(M, X: np.ndarray) -> np.ndarray:
    """Consistent nodal loads −M a_c(X) of the 12 inertial cases (3n, 12)."""
    return -(M @ acceleration_fields(X))


def relieve(M, R: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Inertia relief of loads F on a free body: F − M R (Rᵀ M R)⁻¹ Rᵀ F, the loads balanced by
    the rigid-body accelerations they cause (R: rigid motions, any basis)."""
    MR = M @ R
    return F - MR @ np.linalg.solve(R.T @ MR, R.T @ F)
