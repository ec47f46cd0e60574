"""Free–free modes: the body frame at the center of mass, geometry axes; elastic modes
M-orthogonal to the six rigid-body modes, which are the mean-axis conditions to first order
(∫ρ u dV = 0 and ∫ρ x̄ × u dV = 0)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ffrf.errors import InputError
from ffrf.parallel import share

from .coupling import rigid_map

from .eigensolver import ShiftInvertEigensolver, petsc_matrix, petsc_vectors
from .modal_basis import m_orthonormalise, rayleigh_ritz

ZERO_MODE = 1e-8        # |λ| below this fraction of the shift scale is a rigid (zero) mode


def free_free_modes(K: sp.csr_matrix | None, M: sp.csr_matrix | None, X: np.ndarray | None,
                    center, n_modes: int, comm, progress=None, where: str = "reduction"):
    """Lowest `n_modes` elastic modes on root: (eigenvalues ω², Φ (3n x m)); (None, None) elsewhere."""
    root = comm.rank == 0
    n = share(comm, K.shape[0] if root else None)
    if n_modes > n - 6:
        raise InputError(f"{where}.modes", n_modes, f"more modes than free DOFs; allowed: <= {n - 6}")
    R = m_orthonormalise(M, rigid_map(X, center)) if root else None
    # σ < 0 below the whole spectrum: K − σM is positive definite although K is singular.
    scale = float(K.diagonal().mean() / M.diagonal().mean()) if root else 0.0
    scale = share(comm, scale)
    sigma = -1e-7 * scale
    Kp, Mp = petsc_matrix(comm, K, n), petsc_matrix(comm, M, n)
    solver = ShiftInvertEigensolver(Kp, Mp, sigma, progress)
    # Deflate the exact rigid modes. A body in several pieces has more zero modes: they are
    # found, counted and dropped, and the solve repeated for as many more.
    deflation = petsc_vectors(comm, R, n, 6)
    lam, Phi, _ = solver.solve(n_modes, deflation=deflation)
    n_zero = share(comm, int(np.sum(np.abs(lam) <= ZERO_MODE * abs(sigma))) if root else None)
    if n_zero:
        if progress is not None:
            progress.say(f"  {n_zero} more zero-frequency modes (disjoint pieces): dropped")
        lam, Phi, _ = solver.solve(n_modes + n_zero, deflation=deflation)
    solver.destroy()
    for A in (Kp, Mp):
        A.destroy()
    if not root:
        return None, None
    Phi = Phi[:, np.abs(lam) > ZERO_MODE * abs(sigma)]
    Phi = Phi - R @ (R.T @ (M @ Phi))          # exact M-orthogonality to the rigid modes
    return rayleigh_ritz(K, M, Phi)
