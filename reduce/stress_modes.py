"""Nodal stress modes: the stress field of each mode at the nodes, for stress recovery
σ(q) = Σ_j q_j σ_j at run time (linear elasticity about the undeformed state).

Per cell, at each of its own nodes, with the isoparametric P1/P2 tetrahedron (the Jacobian
from the cell's node coordinates, so curved P2 cells are handled):
  ∂N/∂x = ∂N/∂ξ J⁻¹,  J = Σ_j x_j ⊗ ∂N_j/∂ξ,  ε = sym(Σ_j u_j ⊗ ∂N_j/∂x),
  σ = 2μ ε + λ tr(ε) I          (Hooke, the cell's Lamé parameters),
then the plain average over the cells sharing a node (strains jump across cells otherwise).
Voigt order [xx, yy, zz, yz, xz, xy]; stresses, not engineering strains.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError

VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))

# dolfinx's P2 tetrahedron: vertices 0..3, then the edge nodes of these vertex pairs.
TET10_EDGES = ((2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1))
_VERTICES = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_DL = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])   # ∂L_i/∂ξ


def reference_nodes(order: int) -> np.ndarray:
    """Reference coordinates (4 | 10, 3) of the nodes of the dolfinx P1/P2 tetrahedron."""
    if order == 1:
        return _VERTICES.copy()
    edges = [0.5 * (_VERTICES[a] + _VERTICES[b]) for a, b in TET10_EDGES]
    return np.vstack([_VERTICES, edges])


def reference_gradients(order: int, xi: np.ndarray) -> np.ndarray:
    """∂N_j/∂ξ_r at the points xi (p, 3) -> (p, nn, 3), with the barycentric coordinates
    L = (1-ξ-η-ζ, ξ, η, ζ): P1 N_i = L_i; P2 N_i = L_i (2 L_i − 1) at vertices, 4 L_a L_b at edges."""
    xi = np.atleast_2d(xi)
    L = np.column_stack([1.0 - xi.sum(axis=1), xi])                      # (p, 4)
    if order == 1:
        return np.broadcast_to(_DL, (len(xi), 4, 3)).copy()
    dNdL = np.zeros((len(xi), 10, 4))
    dNdL[:, np.arange(4), np.arange(4)] = 4.0 * L - 1.0
    for e, (a, b) in enumerate(TET10_EDGES):
        dNdL[:, 4 + e, a] = 4.0 * L[:, b]
        dNdL[:, 4 + e, b] = 4.0 * L[:, a]
    return dNdL @ _DL                                                    # chain rule through L(ξ)


def _order(cells: np.ndarray) -> int:
    if cells.ndim != 2 or cells.shape[1] not in (4, 10):
        raise InputError("cells shape", cells.shape, "allowed: (c, 4) P1 or (c, 10) P2 tetrahedra")
    return 1 if cells.shape[1] == 4 else 2


def _per_cell(value, c: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return np.full(c, float(v))
    if v.shape != (c,):
        raise InputError(f"{name} shape", v.shape, f"allowed: a scalar or one value per cell, ({c},)")
    return v


def _inv3(J: np.ndarray):
    """Inverse and determinant of stacked 3x3 matrices (..., 3, 3) by the adjugate: with rows
    r0, r1, r2 of J, the columns of J⁻¹ are (r1 × r2, r2 × r0, r0 × r1) / det."""
    r0, r1, r2 = J[..., 0, :], J[..., 1, :], J[..., 2, :]
    adj = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], axis=-1)
    det = np.einsum("...i,...i->...", r0, adj[..., 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        return adj / det[..., None, None], det


def _stress_operator(B: np.ndarray, lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Per cell the map D (c, nn, 6, nn, 3) from nodal displacements u_ja to nodal stresses σ_pv,
    σ = 2μ ε + λ tr(ε) I with ε = sym ∇u, ∇u_ab at node p = Σ_j u_ja B[p, j, b]."""
    c, nn = B.shape[0], B.shape[1]
    lam, mu = lam[:, None, None], mu[:, None, None]
    D = np.zeros((c, nn, 6, nn, 3))
    for v in range(3):                                   # normal stresses
        for a in range(3):
            D[:, :, v, :, a] = (lam + 2.0 * mu if a == v else lam) * B[..., a]
    for v in range(3, 6):                                # shear stresses μ (∂u_a/∂x_b + ∂u_b/∂x_a)
        a, b = VOIGT[v]
        D[:, :, v, :, a] = mu * B[..., b]
        D[:, :, v, :, b] = mu * B[..., a]
    return D


def nodal_stress_modes(nodes, cells, lam_cell, mu_cell, Phi, block: int = 4_000_000) -> np.ndarray:
    """Stress of each mode (column of Phi, 3n x m, dof 3*i+k) at the nodes, averaged over the
    cells sharing each node: (m, n, 6) in Voigt order [xx, yy, zz, yz, xz, xy], Pa per unit
    modal coordinate. Nodes in no cell get zero. Vectorised over cells, in blocks of at most
    about `block` float64 values of workspace: per cell the operator D (6 nn x 3 nn) from its
    nodal displacements to its nodal stresses, applied to all modes by one batched product."""
    X = np.asarray(nodes, dtype=float)
    cells = np.asarray(cells)
    Phi = np.asarray(Phi, dtype=float)
    n, c = X.shape[0], cells.shape[0] if cells.ndim == 2 else 0
    order = _order(cells)
    if Phi.ndim != 2 or Phi.shape[0] != 3 * n:
        raise InputError("Phi shape", Phi.shape, f"allowed: (3n, m) with 3n = {3 * n}")
    if c and (cells.min() < 0 or cells.max() >= n):
        raise InputError("cells", f"node index {cells.min()}..{cells.max()}", f"allowed: 0..{n - 1}")
    lam, mu = _per_cell(lam_cell, c, "lam_cell"), _per_cell(mu_cell, c, "mu_cell")
    m, nn = Phi.shape[1], cells.shape[1]
    G = reference_gradients(order, reference_nodes(order))               # (nn_p, nn_j, 3): ∂N_j/∂ξ at node p
    U = Phi.reshape(n, 3 * m)                                            # row i: [u_x, u_y, u_z] of all modes
    out = np.zeros((n, 6 * m))
    step = max(1, block // max(1, nn * nn * 18 + nn * 9 * m))
    for i0 in range(0, c, step):                                         # blocks of cells, not cells
        cb = cells[i0:i0 + step]
        k = len(cb)
        J = np.einsum("cja,pjr->cpar", X[cb], G)                         # J[a,r] = ∂x_a/∂ξ_r at node p
        Jinv, det = _inv3(J)
        size = np.abs(X[cb] - X[cb][:, :1]).max(axis=(1, 2))
        bad = np.abs(det) <= 1e-12 * size[:, None] ** 3
        if bad.any():
            raise InputError("cells", f"cell {i0 + int(np.argwhere(bad)[0, 0])}",
                             "degenerate tetrahedron: zero Jacobian at a node")
        B = G[None] @ Jinv                                               # B[c,p,j,b] = ∂N_j/∂x_b at node p
        D = _stress_operator(B, lam[i0:i0 + step], mu[i0:i0 + step]).reshape(k, nn * 6, nn * 3)
        Ue = U[cb].reshape(k, nn * 3, m)                                 # cell dofs (j, a) x modes
        S = (D @ Ue).reshape(k * nn, 6 * m)                              # rows (cell, node p), cols (v, mode)
        touched, local = np.unique(cb, return_inverse=True)              # only the block's own nodes
        scatter = sp.csr_matrix((np.ones(cb.size), (local.ravel(), np.arange(cb.size))), shape=(len(touched), cb.size))
        out[touched] += scatter @ S                                      # Σ over the cells of each node
    count = np.bincount(cells.ravel(), minlength=n).astype(float)
    out /= np.maximum(count, 1.0)[:, None]
    return np.ascontiguousarray(out.reshape(n, 6, m).transpose(2, 0, 1))
