"""Nodal stress modes: the stress field of each mode at the nodes, for stress recovery σ(q) = Σ_j q_j σ_j at run time.

Linear elasticity about the undeformed state. The element operator D of each cell (its nodal
displacements to its nodal stresses, preprocess.cell_stress_operators) is applied to the modes,
then the stresses at a node are the plain average over the cells sharing it (strains jump across
cells otherwise). Voigt order [xx, yy, zz, yz, xz, xy] (preprocess.VOIGT); stresses, not
engineering strains. An imported body's elements (several types possible, FEBody.elements) are
averaged at the nodes they share in the same way.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError
from preprocess import cell_stress_operators


def nodal_stress_modes(nodes, cells, lam_cell, mu_cell, Phi, block: int = 4_000_000) -> np.ndarray:
    """Stress of each mode (column of Phi, 3n x m, dof 3*i+k) at the nodes, averaged over the
    cells sharing each node: (m, n, 6) in Voigt order [xx, yy, zz, yz, xz, xy], Pa per unit
    modal coordinate. Nodes in no cell get zero. Vectorised over cells, in blocks of at most
    about `block` float64 values of workspace: per cell the operator D (6 nn x 3 nn) applied to
    all modes by one batched product."""
    return _averaged(nodes, [(cells, lam_cell, mu_cell)], Phi, block)


def element_stress_modes(nodes, elements: dict, lam: float, mu: float, Phi, block: int = 4_000_000) -> np.ndarray:
    """nodal_stress_modes of a mesh of several element types {name: cells} of one material."""
    return _averaged(nodes, [(cells, lam, mu) for cells in elements.values()], Phi, block)


def _averaged(nodes, groups: list, Phi, block: int) -> np.ndarray:
    """The nodal average over all cells of the groups [(cells, λ, μ)] (m, n, 6)."""
    X = np.asarray(nodes, dtype=float)
    Phi = np.asarray(Phi, dtype=float)
    n = X.shape[0]
    if Phi.ndim != 2 or Phi.shape[0] != 3 * n:
        raise InputError("Phi shape", Phi.shape, f"allowed: (3n, m) with 3n = {3 * n}")
    m = Phi.shape[1]
    out, count = np.zeros((n, 6 * m)), np.zeros(n)
    for cells, lam, mu in groups:
        cells = np.asarray(cells)
        out += _summed(X, cells, lam, mu, Phi, block)
        count += np.bincount(cells.ravel(), minlength=n) if cells.size else 0.0
    out /= np.maximum(count, 1.0)[:, None]
    return np.ascontiguousarray(out.reshape(n, 6, m).transpose(2, 0, 1))


def _summed(X, cells, lam_cell, mu_cell, Phi, block: int) -> np.ndarray:
    """Σ over the cells sharing each node of the cell's stress there (n, 6 m)."""
    n, m = X.shape[0], Phi.shape[1]
    nn = cells.shape[1] if cells.ndim == 2 else 0
    step = block // max(1, nn * nn * 18 + nn * 9 * m)                   # workspace of D, Ue and S per cell
    operators = cell_stress_operators(X, cells, lam_cell, mu_cell, step)
    U = Phi.reshape(n, 3 * m)                                            # row i: [u_x, u_y, u_z] of all modes
    out = np.zeros((n, 6 * m))
    for i0, D in operators:                                              # blocks of cells, not cells
        k = len(D)
        cb = cells[i0:i0 + k]
        Ue = U[cb].reshape(k, nn * 3, m)                                 # cell dofs (j, a) x modes
        S = (D @ Ue).reshape(k * nn, 6 * m)                              # rows (cell, node p), cols (v, mode)
        touched, local = np.unique(cb, return_inverse=True)              # only the block's own nodes
        scatter = sp.csr_matrix((np.ones(cb.size), (local.ravel(), np.arange(cb.size))), shape=(len(touched), cb.size))
        out[touched] += scatter @ S                                      # Σ over the cells of each node
    return out
