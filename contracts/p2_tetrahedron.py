"""The Lagrange P1/P2 tetrahedron as dolfinx numbers it: node order, basis functions and their gradients.

Reference cell with vertices (0,0,0), (1,0,0), (0,1,0), (0,0,1) and barycentric coordinates
L = (1 − ξ − η − ζ, ξ, η, ζ). Nodes: the 4 vertices, then (P2) the midpoints of EDGES in
dolfinx's (basix's) edge order, the cell node order of docs/fe-format.md and docs/rom-format.md.
Basis (the quadratic Lagrange tetrahedron in barycentric coordinates):
  P1: N_i = L_i
  P2: N_i = L_i (2 L_i − 1) at vertex i,   N_{4+e} = 4 L_a L_b at the midpoint of edge e = (a, b)
"""
from __future__ import annotations

import numpy as np

# edge node 4 + e of the P2 tetrahedron is the midpoint of vertices EDGES[e] (dolfinx / basix order)
EDGES = ((2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1))
# VTK_QUADRATIC_TETRA's edge nodes 4..9 (VTK file formats, vtkQuadraticTetra)
VTK_EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
# cells[:, DOLFINX_TO_VTK_TET10] is a dolfinx P2 cell in VTK's node order
DOLFINX_TO_VTK_TET10 = np.array([0, 1, 2, 3] + [4 + EDGES.index(e) for e in VTK_EDGES])

VERTICES = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
_DL_DXI = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])   # ∂L_i/∂ξ_r
_A, _B = np.array(EDGES).T


def nodes_per_cell(order: int) -> int:
    if order not in (1, 2):
        raise ValueError(f"Lagrange order {order!r}: allowed 1 or 2")
    return 4 if order == 1 else 10


def reference_nodes(order: int) -> np.ndarray:
    """Reference coordinates (4 | 10, 3) of the nodes, in dolfinx order."""
    if nodes_per_cell(order) == 4:
        return VERTICES.copy()
    return np.vstack([VERTICES, 0.5 * (VERTICES[_A] + VERTICES[_B])])


def barycentric(xi) -> np.ndarray:
    """L (..., 4) of reference points ξ (..., 3)."""
    xi = np.asarray(xi, dtype=float)
    return np.concatenate([1.0 - xi.sum(axis=-1, keepdims=True), xi], axis=-1)


def basis(L, order: int) -> np.ndarray:
    """N_j (..., 4 | 10) at the points with barycentric coordinates L (..., 4)."""
    L = np.asarray(L, dtype=float)
    if nodes_per_cell(order) == 4:
        return L.copy()
    return np.concatenate([L * (2.0 * L - 1.0), 4.0 * L[..., _A] * L[..., _B]], axis=-1)


def reference_gradients(order: int, xi) -> np.ndarray:
    """∂N_j/∂ξ_r (p, 4 | 10, 3) at the reference points xi (p, 3): ∂N/∂L by the formulas above,
    then the chain rule through L(ξ)."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    if nodes_per_cell(order) == 4:
        return np.broadcast_to(_DL_DXI, (len(xi), 4, 3)).copy()
    L = barycentric(xi)
    dN_dL = np.zeros((len(xi), 10, 4))
    dN_dL[:, np.arange(4), np.arange(4)] = 4.0 * L - 1.0
    e = np.arange(6)
    dN_dL[:, 4 + e, _A] = 4.0 * L[:, _B]
    dN_dL[:, 4 + e, _B] = 4.0 * L[:, _A]
    return dN_dL @ _DL_DXI
