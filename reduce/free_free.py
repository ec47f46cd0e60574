"""Free–free modes: the body frame at the center of mass, geometry axes; elastic modes
M-orthogonal to the six rigid-body modes, which are the mean-axis conditions to first order
(∫ρ u dV = 0 and ∫ρ x̄ × u dV = 0).

Static load cases (geometric stiffening) by inertia relief: each load is balanced by the
rigid-body accelerations it causes (load_cases.relieve), and K u = f_eq is solved with the
rigid motion removed by conjugate gradients preconditioned with the eigensolver's
factorisation of K − σM (_relieved_static).
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from contracts.parallel import share

from .coupling import rigid_map
from .load_cases import relieve

from .eigensolver import shift_invert_solver
from .modal_basis import m_orthonormalise, rayleigh_ritz

ZERO_MODE = 1e-8        # |λ| below this fraction of the shift scale is a rigid (zero) mode
STATIC_TOL, STATIC_PASSES = 1e-10, 100    # relative residual of the relieved static solves, CG passes


def free_free_modes(matrices, X: np.ndarray | None, center, counts: list, comm, progress=None,
                    where: str = "reduction", loads=None):
    """The lowest elastic modes on root: ([(eigenvalues ω², Φ (3n x m)) per count m in `counts`],
    U), all from one factorisation and eigensolve; (None, None) elsewhere. U (3n x k): the static
    displacements of `loads` (root, (3n, k) or None) under inertia relief, M-orthogonal to the
    rigid motions (None without loads). `matrices` (root): K and M by `matrices.K()`,
    `matrices.M()` (reduce.run.Matrices); K is let go while K − σM is factorised and asked for
    again after the eigensolve."""
    root = comm.rank == 0
    n_modes = max(counts)
    K, M = (matrices.K(), matrices.M()) if root else (None, None)
    n = share(comm, K.shape[0] if root else None)
    if n_modes > n - 6:
        raise InputError(f"{where}.modes", n_modes, f"more modes than free DOFs; allowed: <= {n - 6}")
    R = m_orthonormalise(M, rigid_map(X, center)) if root else None
    # σ < 0 below the whole spectrum: K − σM is positive definite although K is singular.
    scale = float(K.diagonal().mean() / M.diagonal().mean()) if root else 0.0
    scale = share(comm, scale)
    sigma = -1e-7 * scale
    solver = shift_invert_solver(comm, K, M, n, sigma, progress)
    del K                                      # the solver holds what it needs (its factor, or copies)
    # Deflate the exact rigid modes. A body in several pieces has more zero modes: they are
    # found, counted and dropped, and the solve repeated for as many more.
    lam, Phi, _ = solver.solve(n_modes, deflation=R)
    n_zero = share(comm, int(np.sum(np.abs(lam) <= ZERO_MODE * abs(sigma))) if root else None)
    if n_zero:
        if progress is not None:
            progress.say(f"  {n_zero} more zero-frequency modes (disjoint pieces): dropped")
        lam, Phi, _ = solver.solve(n_modes + n_zero, deflation=R)
    K = matrices.K() if root else None
    U = _relieved_static(K, M, R, loads, solver, comm, progress)
    solver.destroy()
    if not root:
        return None, None
    Phi = Phi[:, np.abs(lam) > ZERO_MODE * abs(sigma)]
    Phi = Phi - R @ (R.T @ (M @ Phi))          # exact M-orthogonality to the rigid modes
    return [rayleigh_ritz(K, M, Phi[:, :m]) for m in counts], U


def _relieved_static(K, M, R, loads, solver, comm, progress):
    """Preconditioned conjugate gradients on K u = f_eq (one column per case), preconditioner
    z = P (K − σM)⁻¹ r, P = I − R Rᵀ M: on the elastic subspace it is Σ φ_i φ_iᵀ / (λ_i − σ),
    symmetric positive definite, so CG applies; PK's spectrum λ/(λ − σ) clusters at 1 above |σ|."""
    root = comm.rank == 0
    k = share(comm, 0 if not root or loads is None else int(loads.shape[1]))
    if not k:
        return None
    if progress is not None:
        progress.say(f"  {k} static load cases (inertia relief)")

    def precondition(r):
        z = solver.solve_shifted(r)
        return z - R @ (R.T @ (M @ z)) if root else None

    r = relieve(M, R, loads) if root else None
    scale = np.linalg.norm(loads, axis=0) + 1e-300 if root else None      # a load fully relieved (a
    U = np.zeros_like(r) if root else None                                 # uniform acceleration) leaves
    z = precondition(r)                                                    # round-off: measure against
    p = z.copy() if root else None                                         # the load itself
    rz = np.einsum("ij,ij->j", r, z) if root else None
    for _ in range(STATIC_PASSES):
        err = share(comm, float((np.linalg.norm(r, axis=0) / scale).max()) if root else None)
        if err <= STATIC_TOL:
            return U
        if root:
            Kp = K @ p
            alpha = rz / np.where(rz != 0, np.einsum("ij,ij->j", p, Kp), 1.0)
            U += alpha * p
            r -= alpha * Kp
        z = precondition(r)
        if root:
            rz, rz_old = np.einsum("ij,ij->j", r, z), rz
            p = z + np.where(rz_old != 0, rz / np.where(rz_old != 0, rz_old, 1.0), 0.0) * p
    raise InputError("reduction.method", "free-free", f"the relieved static load cases did not converge "
                     f"(residual {err:.2g}); the body may have more rigid motions than six")
