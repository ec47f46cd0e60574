"""Craig–Bampton reduction on the condensed coordinates ũ (u = T ũ, reduce/coupling.py).

The frame interface's master is held at zero (the body frame is attached to it); the masters
of every other interface are the boundary coordinates b, the rest interior i:
  fixed-interface normal modes:  K_ii φ = λ M_ii φ
  static constraint modes:       Ψ = −K_ii⁻¹ K_ib   (unit motion of one boundary coordinate)
  basis  Φ̃ = [[Φ_n, Ψ], [0, I]],  Φ = T Φ̃, then Rayleigh–Ritz so that reduced M = I.
(Craig & Bampton, AIAA J. 6 (1968).) With no boundary coordinates this is the modal basis of
the constrained body, as for the seed's reference conditions (eq. 18).

Static load cases (residual flexibility, geometric stiffening) reuse the factorisation of K_ii,
and with the constraint modes start the eigensolver's Krylov space (reduce/block_lanczos.py):
with the frame held,
  u_b = (K_bb + K_bi Ψ)⁻¹ (f_b − K_bi K_ii⁻¹ f_i),   u_i = K_ii⁻¹ f_i + Ψ u_b
(static condensation on the boundary coordinates, exact).
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from contracts.parallel import share

from preprocess.csr import upper_principal

from .coupling import injected_rows
from .eigensolver import shift_invert_solver
from .modal_basis import rayleigh_ritz


def craig_bampton(matrices, T, boundary: np.ndarray, counts: list, comm, progress=None, where: str = "reduction",
                  loads=None, held: tuple = ("reduction.frame", None)):
    """On root: ([(ω², Φ (3n x m)) per count of normal modes in `counts`, m = count + len(boundary)],
    U), all from one factorisation and eigensolve; (None, None) elsewhere.
    `matrices`, `T`, `boundary` (columns of T that are boundary masters) are needed on root only:
    `matrices.K()`, `matrices.M()` give K and M (a VectorMass), asked for the condensation and again after the
    eigensolve, so that root holds neither while K_ii is factorised (reduce.run.Matrices).
    `loads` (root: a function giving the condensed loads (T.shape[1], k), called once K_ii is
    factorised, so that root does not hold them through the factorisation; or None): U = T ũ
    (3n x k) are their static displacements with the frame held (None without loads). `held` = (field, value): the scene
    field that holds the body, named when it does not hold every piece (K_ii singular)."""
    root = comm.rank == 0
    n_modes = max(counts)
    if root:
        K, M = matrices.K(), matrices.M()
        interior = np.setdiff1d(np.arange(T.shape[1]), boundary)
        T = T.tocsc()
        T_i, T_b = T[:, interior], T[:, boundary]       # the condensed blocks directly: no slicing of Tᵀ K T
        KT_b = K @ T_b
        K_bb = (T_b.T @ KT_b).toarray()
        rows = injected_rows(T_i)
        if rows is not None:                           # interior DOFs picked, none condensed: submatrices
            K_ii, K_ib = upper_principal(K, rows), KT_b[rows]   # the solver reads K_ii's upper triangle
            M_ii = M.restricted(rows)
            M_ii = M_ii if M_ii is not None else M.explicit()[rows][:, rows]     # not whole nodes
        else:
            K_ii, K_ib = (T_i.T @ (K @ T_i)).tocsr(), (T_i.T @ KT_b).tocsr()     # K_ib sparse: the interface's rows
            M_ii = (T_i.T @ (M.explicit() @ T_i)).tocsr()
        del T_i, T_b, KT_b, K, M
    n_i = share(comm, len(interior) if root else None)
    n_b = share(comm, len(boundary) if root else None)
    if n_i < 2:                                   # the interfaces hold (nearly) every node
        raise InputError(f"{where}.modes", n_modes, f"the interfaces' nodes leave {n_i} interior DOF(s) to "
                         "have modes: an interface selects (nearly) the whole body; allowed: interfaces on part "
                         "of its surface (a smaller `within`, a plane through a face)")
    if n_modes > n_i - 1:
        raise InputError(f"{where}.modes", n_modes, f"more modes than free DOFs; allowed: <= {n_i - 1}")
    solver = shift_invert_solver(comm, K_ii if root else None, M_ii if root else None, n_i, 0.0, progress,
                                 singular=(*held, "K is singular with these DOFs held: a piece of the body is free "
                                           "(disjoint volumes?); allowed: reference conditions that hold every "
                                           "piece, or method = 'free-free'"))
    if root:
        del K_ii, M_ii                             # the solver holds what it needs (its factor, or copies)
    if n_modes or n_b or share(comm, root and loads is not None):
        solver.factorise()                         # before the loads and right-hand sides: not beside its peak
    loads = loads() if root and loads is not None else None
    n_loads = share(comm, 0 if not root or loads is None else int(loads.shape[1]))
    if progress is not None and n_b + n_loads:
        progress.say(f"  {n_b} static constraint modes, {n_loads} static load cases")
    rhs = None
    if root:
        rhs = np.empty((n_i, n_b + n_loads), order="F")
        rhs[:, :n_b] = -K_ib.toarray()
        for j in range(n_loads):                   # column by column: no n_i x n_loads temporary
            rhs[:, n_b + j] = loads[interior, j]
    if n_modes:                                   # the static solutions start the block Lanczos space
        _, Phi_n, _, static = solver.solve_with_static(n_modes, rhs)
    else:
        Phi_n, static = np.zeros((n_i, 0)) if root else None, solver.solve_shifted(rhs) if n_b + n_loads else None
    if root:
        static = static if static is not None else np.zeros((n_i, 0))
        Psi, Kf = static[:, :n_b], static[:, n_b:]
    solver.destroy()
    if not root:
        return None, None
    U = None
    if n_loads:
        ut = np.zeros((T.shape[1], n_loads))
        ut[interior] = Kf
        if n_b:
            u_b = np.linalg.solve(K_bb + K_ib.T @ Psi, loads[boundary] - K_ib.T @ Kf)
            ut[interior] += Psi @ u_b
            ut[boundary] = u_b
        U = T @ ut
    K, M = matrices.K(), matrices.M()
    bases = []
    for m in counts:
        basis = np.zeros((T.shape[1], m + n_b))
        basis[interior, :m] = Phi_n[:, :m]
        if n_b:
            basis[interior, m:] = Psi
            basis[boundary, m:] = np.eye(n_b)
        bases.append(rayleigh_ritz(K, M, T @ basis))
    return bases, U
