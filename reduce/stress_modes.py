"""Nodal stress modes: the stress field of each mode at the nodes, for stress recovery σ(q) = Σ_j q_j σ_j at run time.

Linear elasticity about the undeformed state. Each cell's stress at its own nodes
(preprocess.nodal_stress_sums: ∇u from the cell's nodal displacements and its Jacobian there),
then the stresses at a node are the plain average over the cells sharing it (strains jump across
cells otherwise). Voigt order [xx, yy, zz, yz, xz, xy] (preprocess.VOIGT); stresses, not
engineering strains. An imported body's elements (several types possible, FEBody.elements) are
averaged at the nodes they share in the same way.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from preprocess import nodal_stress_sums


def nodal_stress_modes(nodes, cells, lam_cell, mu_cell, Phi) -> np.ndarray:
    """Stress of each mode (column of Phi, 3n x m, dof 3*i+k) at the nodes, averaged over the
    cells sharing each node: (m, n, 6) in Voigt order [xx, yy, zz, yz, xz, xy], Pa per unit
    modal coordinate. Nodes in no cell get zero."""
    return _averaged(nodes, [(cells, lam_cell, mu_cell)], Phi)


def element_stress_modes(nodes, elements: dict, lam: float, mu: float, Phi) -> np.ndarray:
    """nodal_stress_modes of a mesh of several element types {name: cells} of one material."""
    return _averaged(nodes, [(cells, lam, mu) for cells in elements.values()], Phi)


def _averaged(nodes, groups: list, Phi) -> np.ndarray:
    """The nodal average over all cells of the groups [(cells, λ, μ)] (m, n, 6)."""
    X = np.asarray(nodes, dtype=float)
    Phi = np.asarray(Phi, dtype=float)
    n = X.shape[0]
    if Phi.ndim != 2 or Phi.shape[0] != 3 * n:
        raise InputError("Phi shape", Phi.shape, f"allowed: (3n, m) with 3n = {3 * n}")
    m = Phi.shape[1]
    U = np.ascontiguousarray(Phi).reshape(n, 3, m)                 # U[i, a, k]: component a of mode k at node i
    out, count = np.zeros((m, n, 6)), np.zeros(n)
    for cells, lam, mu in groups:
        cells = np.asarray(cells)
        nodal_stress_sums(X, cells, lam, mu, U, out)
        count += np.bincount(cells.ravel(), minlength=n) if cells.size else 0.0
    out /= np.maximum(count, 1.0)[None, :, None]
    return out
