"""Craig–Bampton reduction on the condensed coordinates ũ (u = T ũ, reduce/coupling.py).

The frame interface's master is held at zero (the body frame is attached to it); the masters
of every other interface are the boundary coordinates b, the rest interior i:
  fixed-interface normal modes:  K_ii φ = λ M_ii φ
  static constraint modes:       Ψ = −K_ii⁻¹ K_ib   (unit motion of one boundary coordinate)
  basis  Φ̃ = [[Φ_n, Ψ], [0, I]],  Φ = T Φ̃, then Rayleigh–Ritz so that reduced M = I.
(Craig & Bampton, AIAA J. 6 (1968).) With no boundary coordinates this is the modal basis of
the constrained body, as for the seed's reference conditions (eq. 18).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ffrf.errors import InputError
from ffrf.parallel import share

from .eigensolver import ShiftInvertEigensolver, petsc_matrix, petsc_vectors
from .modal_basis import rayleigh_ritz


def craig_bampton(K, M, T, boundary: np.ndarray, n_modes: int, comm, progress=None, where: str = "reduction"):
    """On root: (ω², Φ (3n x m)) with m = n_modes + len(boundary); (None, None) elsewhere.
    `K`, `M`, `T`, `boundary` (columns of T that are boundary masters) are needed on root only."""
    root = comm.rank == 0
    if root:
        Kt, Mt = (T.T @ K @ T).tocsr(), (T.T @ M @ T).tocsr()
        interior = np.setdiff1d(np.arange(T.shape[1]), boundary)
        K_ii, M_ii = Kt[interior][:, interior], Mt[interior][:, interior]
        K_ib = Kt[interior][:, boundary].toarray()
    n_i = share(comm, len(interior) if root else None)
    n_b = share(comm, len(boundary) if root else None)
    if n_modes > n_i - 1:
        raise InputError(f"{where}.modes", n_modes, f"more modes than free DOFs; allowed: <= {n_i - 1}")
    Kp = petsc_matrix(comm, K_ii if root else None, n_i)
    Mp = petsc_matrix(comm, M_ii if root else None, n_i)
    solver = ShiftInvertEigensolver(Kp, Mp, 0.0, progress)    # K_ii is positive definite
    Phi_n = solver.solve(n_modes)[1] if n_modes else (np.zeros((n_i, 0)) if root else None)
    if n_b:
        if progress is not None:
            progress.say(f"  {n_b} static constraint modes")
        Psi = solver.solve_shifted(petsc_vectors(comm, -K_ib if root else None, n_i, n_b))
    solver.destroy()
    for A in (Kp, Mp):
        A.destroy()
    if not root:
        return None, None
    basis = np.zeros((T.shape[1], n_modes + n_b))
    basis[interior, :n_modes] = Phi_n
    if n_b:
        basis[interior, n_modes:] = Psi
        basis[boundary, n_modes:] = np.eye(n_b)
    return rayleigh_ritz(K, M, T @ basis)
