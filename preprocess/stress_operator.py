"""The element operator from nodal displacements to nodal stresses of the isoparametric solid elements:
P1/P2 tetrahedra (ffrf's own meshes and imported ones) and imported 8- and 20-node hexahedra
(preprocess/elements, the element by the cells' width).

Per cell, at each of its own nodes p, with the Jacobian from the cell's node coordinates (so
curved P2 cells are handled):
  ∂N/∂x = ∂N/∂ξ J⁻¹,  J = Σ_j x_j ⊗ ∂N_j/∂ξ,  ε = sym(Σ_j u_j ⊗ ∂N_j/∂x),
  σ = 2μ ε + λ tr(ε) I          (Hooke, the cell's Lamé parameters),
as one matrix D per cell (6 nn x 3 nn) from its nodal displacements u_ja to its nodal stresses
σ_pv, Voigt order VOIGT = [xx, yy, zz, yz, xz, xy]; stresses, not engineering strains.
Pure numpy (no dolfinx): the tetrahedra are contracts.p2_tetrahedron, dolfinx's own.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from contracts.errors import InputError

from .elements import element_of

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


def _hooke(B: np.ndarray, lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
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


def cell_stress_operators(nodes, cells, lam_cell, mu_cell, cells_per_block: int) -> Iterator[tuple[int, np.ndarray]]:
    """The operators D of all cells, block by block of at most `cells_per_block` cells: yields
    (first cell, D (k, 6 nn, 3 nn)) with row 6 p + v the Voigt stress v at the cell's node p and
    column 3 j + a the displacement component a of its node j. `lam_cell`, `mu_cell`: the Lamé
    parameters, a scalar or one per cell (FEBody.cell_lame). The arguments are checked here,
    before the first block; a cell with a zero Jacobian at a node is refused when its block is
    reached."""
    X = np.asarray(nodes, dtype=float)
    cells = np.asarray(cells)
    element = element_of(cells)
    n, c = X.shape[0], cells.shape[0]
    if c and (cells.min() < 0 or cells.max() >= n):
        raise InputError("cells", f"node index {cells.min()}..{cells.max()}", f"allowed: 0..{n - 1}")
    lam, mu = _per_cell(lam_cell, c, "lam_cell"), _per_cell(mu_cell, c, "mu_cell")
    return _blocks(X, cells, lam, mu, element, max(1, int(cells_per_block)))


def _blocks(X, cells, lam, mu, element, step: int):
    nn = cells.shape[1]
    G = element.gradients(element.NODES)                                 # (nn_p, nn_j, 3): ∂N_j/∂ξ at node p
    for i0 in range(0, len(cells), step):
        cb = cells[i0:i0 + step]
        J = np.einsum("cja,pjr->cpar", X[cb], G)                         # J[a,r] = ∂x_a/∂ξ_r at node p
        Jinv, det = inv3(J)
        size = np.abs(X[cb] - X[cb][:, :1]).max(axis=(1, 2))
        bad = np.abs(det) <= 1e-12 * size[:, None] ** 3
        if bad.any():
            raise InputError("cells", f"cell {i0 + int(np.argwhere(bad)[0, 0])}",
                             "degenerate element: zero Jacobian at a node")
        B = G[None] @ Jinv                                               # B[c,p,j,b] = ∂N_j/∂x_b at node p
        yield i0, _hooke(B, lam[i0:i0 + step], mu[i0:i0 + step]).reshape(len(cb), nn * 6, nn * 3)
