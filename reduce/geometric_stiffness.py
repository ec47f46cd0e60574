"""Reduced geometric stiffness of a solid body: K̂_G,c = Φᵀ K_G,c Φ (m x m, symmetric) for each static load case c.

K_G,c is the geometric stiffness of the stress of the load case's displacement u_c
(docs/theory.md (6.2)), assembled by preprocess (preprocess.GeometricStiffness, dolfinx,
MPI-parallel); here it is projected on the modes, rank by rank on the owned rows, and summed.
An imported body's elements (hexahedra too, which dolfinx's P1/P2 mesh does not hold) are
integrated on root by preprocess.element_integrals, K_G = k ⊗ I3, so that
Φᵀ K_G Φ = Σ_a Φ_aᵀ k Φ_a with Φ_a the rows of direction a.
"""
from __future__ import annotations

import numpy as np

from contracts.parallel import rows_for, share
from preprocess import GeometricStiffness, element_integrals


def reduced_geometric_stiffness(fe, U, Phi, comm, progress=None) -> np.ndarray | None:
    """K̂_G (k, m, m) on root (None elsewhere) for the static displacements U (root: 3n x k) and
    modes Phi (root: 3n x m) of the FE body `fe` (root)."""
    root = comm.rank == 0
    if share(comm, bool(fe.elements) if root else None):
        return _imported(fe, U, Phi, progress) if root else None
    k, m = share(comm, [int(U.shape[1]), int(Phi.shape[1])] if root else None)
    out = np.zeros((k, m, m))
    with GeometricStiffness(fe, comm) as K_G:
        local_U, local_Phi = rows_for(comm, U, K_G.dofs), rows_for(comm, Phi, K_G.dofs)
        owned_Phi = local_Phi[:K_G.n_owned]
        for c in range(k):
            K_G.assemble(local_U[:, c])
            out[c] = owned_Phi.T @ K_G.apply(owned_Phi)
            if progress is not None and root and (c + 1) % 6 == 0:
                progress.say(f"  geometric stiffness {c + 1}/{k}")
    total = np.zeros_like(out)
    comm.Allreduce(out, total)
    return 0.5 * (total + total.transpose(0, 2, 1)) if root else None


def _imported(fe, U, Phi, progress) -> np.ndarray:
    """K̂_G (k, m, m) of an imported body from its elements and confirmed material."""
    out = np.zeros((U.shape[1], Phi.shape[1], Phi.shape[1]))
    for c in range(U.shape[1]):
        k = element_integrals.geometric_stiffness(fe.nodes, fe.elements, fe.elastic["lambda"], fe.elastic["mu"],
                                                  U[:, c])
        out[c] = sum(Phi[a::3].T @ (k @ Phi[a::3]) for a in range(3))
        if progress is not None and (c + 1) % 6 == 0:
            progress.say(f"  geometric stiffness {c + 1}/{U.shape[1]}")
    return 0.5 * (out + out.transpose(0, 2, 1))
