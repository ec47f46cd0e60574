"""Nodal stresses of displacement fields on the isoparametric solid elements: P1/P2 tetrahedra
(ffrf's own meshes and imported ones) and imported 8- and 20-node hexahedra (preprocess/elements,
the element by the cells' width).

Per cell, at each of its own nodes p, with the Jacobian from the cell's node coordinates (so
curved P2 cells are handled):
  J = Σ_j x_j ⊗ ∂N_j/∂ξ,  ∇u = (Σ_j u_j ⊗ ∂N_j/∂ξ) J⁻¹,  ε = sym ∇u,
  σ = 2μ ε + λ tr(ε) I          (Hooke, the cell's Lamé parameters),
Voigt order VOIGT = [xx, yy, zz, yz, xz, xy]; stresses, not engineering strains. Summed at each
node over the cells that share it, for many fields at once (a ROM's modes): one numba pass over
the cells per share of the fields, the fields split over the threads (no two write one entry),
compiled on first use and cached beside this file. The tetrahedra are contracts.p2_tetrahedron,
dolfinx's own.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from contracts.process import quiet_numba

from .elements import element_of

quiet_numba()
from numba import get_num_threads, njit, prange  # noqa: E402

VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def _per_cell(value, c: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return np.full(c, float(v))
    if v.shape != (c,):
        raise InputError(f"{name} shape", v.shape, f"allowed: a scalar or one value per cell, ({c},)")
    return v


def inv3(J: np.ndarray):
    """Inverse and determinant of stacked 3x3 matrices (..., 3, 3) by the adjugate: with rows
    r0, r1, r2 of J, the columns of J⁻¹ are (r1 × r2, r2 × r0, r0 × r1) / det."""
    r0, r1, r2 = J[..., 0, :], J[..., 1, :], J[..., 2, :]
    adj = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], axis=-1)
    det = np.einsum("...i,...i->...", r0, adj[..., 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        return adj / det[..., None, None], det


def nodal_stress_sums(nodes, cells, lam_cell, mu_cell, U: np.ndarray, out: np.ndarray):
    """out[k, i] += Σ over the cells sharing node i of the Voigt stress there of field k, for the
    fields U (n, 3, m: U[i, a, k] component a of field k at node i) and out (m, n, 6), both
    C-ordered float64. `lam_cell`, `mu_cell`: the Lamé parameters, a scalar or one per cell
    (FEBody.cell_lame). A cell with a zero Jacobian at a node is refused."""
    X = np.ascontiguousarray(nodes, dtype=float)
    cells = np.asarray(cells)
    element = element_of(cells)
    n, c = X.shape[0], cells.shape[0]
    if c and (cells.min() < 0 or cells.max() >= n):
        raise InputError("cells", f"node index {cells.min()}..{cells.max()}", f"allowed: 0..{n - 1}")
    m = U.shape[2] if U.ndim == 3 else -1
    for a, name, shape in ((U, "U", (n, 3, m)), (out, "out", (m, n, 6))):   # the kernel indexes unchecked
        if a.shape != shape or a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ValueError(f"{name}: {a.shape} {a.dtype}; allowed: C-ordered float64 of shape {shape}")
    lam, mu = (np.ascontiguousarray(_per_cell(v, c, name)) for v, name in ((lam_cell, "lam_cell"), (mu_cell, "mu_cell")))
    G = np.ascontiguousarray(element.gradients(element.NODES), dtype=float)    # (nn_p, nn_j, 3): ∂N_j/∂ξ at node p
    first_bad = np.full(max(1, get_num_threads()), -1, dtype=np.int64)
    _stress_sums(X, np.ascontiguousarray(cells, dtype=np.int64), G, lam, mu, U, out, first_bad)
    bad = first_bad[first_bad >= 0]
    if len(bad):
        raise InputError("cells", f"cell {int(bad.min())}", "degenerate element: zero Jacobian at a node")


@njit(cache=True, nogil=True, parallel=True)
def _stress_sums(X, cells, G, lam, mu, U, out, first_bad):
    """The sums of nodal_stress_sums; first_bad[t]: the first degenerate cell thread t met (its
    node left out), −1 if none. A zero Jacobian is |det J| ≤ 1e-12 s³, s the cell's extent."""
    c, nn = cells.shape
    m = U.shape[2]
    shares = min(m, len(first_bad))
    for t in prange(shares):
        m0, m1 = t * m // shares, (t + 1) * m // shares
        w = m1 - m0
        xe, ue = np.empty((nn, 3)), np.empty((nn, 3, w))
        J, A = np.empty((3, 3)), np.empty((3, 3))
        H, D = np.empty((3, 3, w)), np.empty((3, 3, w))
        for e in range(c):
            size = 0.0
            for j in range(nn):
                nj = cells[e, j]
                for a in range(3):
                    xe[j, a] = X[nj, a]
                    size = max(size, abs(X[nj, a] - X[cells[e, 0], a]))
                    for k in range(w):
                        ue[j, a, k] = U[nj, a, m0 + k]
            for p in range(nn):
                J[:] = 0.0
                H[:] = 0.0
                for j in range(nn):                    # J = Σ_j x_j ⊗ ∂N_j/∂ξ, H = Σ_j u_j ⊗ ∂N_j/∂ξ
                    for r in range(3):
                        g = G[p, j, r]
                        if g != 0.0:
                            for a in range(3):
                                J[a, r] += xe[j, a] * g
                                for k in range(w):
                                    H[a, r, k] += ue[j, a, k] * g
                A[0, 0] = J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]          # the adjugate: J⁻¹ = A / det
                A[0, 1] = J[0, 2] * J[2, 1] - J[0, 1] * J[2, 2]
                A[0, 2] = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
                A[1, 0] = J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]
                A[1, 1] = J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]
                A[1, 2] = J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]
                A[2, 0] = J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]
                A[2, 1] = J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]
                A[2, 2] = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
                det = J[0, 0] * A[0, 0] + J[0, 1] * A[1, 0] + J[0, 2] * A[2, 0]
                if abs(det) <= 1e-12 * size ** 3:
                    if first_bad[t] < 0:
                        first_bad[t] = e
                    continue
                for r in range(3):                     # J⁻¹ = A / det, in place
                    for b in range(3):
                        A[r, b] /= det
                for a in range(3):                     # ∇u = H J⁻¹
                    for b in range(3):
                        for k in range(w):
                            D[a, b, k] = H[a, 0, k] * A[0, b] + H[a, 1, k] * A[1, b] + H[a, 2, k] * A[2, b]
                q, lm, mu2 = cells[e, p], lam[e], mu[e]
                for k in range(w):                     # σ = 2μ ε + λ tr(ε) I, Voigt order
                    tr = lm * (D[0, 0, k] + D[1, 1, k] + D[2, 2, k])
                    o = m0 + k
                    out[o, q, 0] += tr + 2.0 * mu2 * D[0, 0, k]
                    out[o, q, 1] += tr + 2.0 * mu2 * D[1, 1, k]
                    out[o, q, 2] += tr + 2.0 * mu2 * D[2, 2, k]
                    out[o, q, 3] += mu2 * (D[1, 2, k] + D[2, 1, k])
                    out[o, q, 4] += mu2 * (D[0, 2, k] + D[2, 0, k])
                    out[o, q, 5] += mu2 * (D[0, 1, k] + D[1, 0, k])
