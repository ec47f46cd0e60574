"""Mode rows at an arbitrary point of a meshed body, interpolated in the tetrahedron that holds it,
or of a beam body, on its centreline.

The point's tetrahedron is the one where its smallest barycentric coordinate is largest; the
nodal mode rows are interpolated with the element's Lagrange basis (P1 or P2,
contracts.p2_tetrahedron). On a beam (nodes along a polyline, no cells) a point must lie on the
centreline; its rows are linear between the two nodes of its element: exact at nodes, and
within O(h²) of the cubic beam shape between them."""
from __future__ import annotations

import numpy as np

from contracts.p2_tetrahedron import basis


def barycentric(vertices: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(c, 4) barycentric coordinates of x in each tetrahedron (c, 4, 3)."""
    T = np.transpose(vertices[:, 1:] - vertices[:, :1], (0, 2, 1))        # (c, 3, 3)
    lam = np.linalg.solve(T, (x - vertices[:, 0])[..., None])[..., 0]
    return np.column_stack([1 - lam.sum(1), lam])


def _holding_cell(nodes: np.ndarray, cells: np.ndarray, x: np.ndarray):
    """The tetrahedron whose smallest barycentric coordinate of x is largest, and those
    coordinates. Only the cells whose bounding box holds x can hold it: they are searched first
    (in their order, so ties between cells sharing x on a face go the same way); all cells
    only when none of them holds x (a point outside the mesh)."""
    V = nodes[cells[:, :4]]                                                # (c, 4, 3)
    pad = 1e-9 * max(1.0, float(np.abs(x).max()))
    lo = np.minimum(np.minimum(V[:, 0], V[:, 1]), np.minimum(V[:, 2], V[:, 3]))
    hi = np.maximum(np.maximum(V[:, 0], V[:, 1]), np.maximum(V[:, 2], V[:, 3]))
    near = np.flatnonzero(((lo - pad <= x) & (x <= hi + pad)).all(axis=1))
    if near.size:
        lam = barycentric(V[near], x)
        k = int(np.argmax(lam.min(axis=1)))
        if lam[k].min() >= 0.0:
            return int(near[k]), lam[k]
    lam = barycentric(V, x)
    k = int(np.argmax(lam.min(axis=1)))
    return k, lam[k]


def point_rows(nodes: np.ndarray, cells: np.ndarray, order: int, modes: np.ndarray, x, tol=1e-6):
    """(3, m) rows of u(x) = rows @ q, or None when x lies outside the mesh (by more than tol
    in barycentric coordinates)."""
    x = np.asarray(x, float)
    best, lam = _holding_cell(nodes, cells, x)
    if lam.min() < -tol:
        return None
    N = basis(lam, order)
    m = modes.shape[1]
    rows = modes.reshape(-1, 3, m)[cells[best]]                            # (nn, 3, m)
    return np.einsum("i,ikm->km", N, rows)


def centerline_rows(nodes: np.ndarray, modes: np.ndarray, x, tol=1e-6):
    """(3, m) rows of u(x) on a beam's centreline (nodes in order along it), or None when x is
    farther than tol x the element length from every element."""
    x = np.asarray(x, float)
    a, b = nodes[:-1], nodes[1:]
    d = b - a
    length2 = np.einsum("ij,ij->i", d, d)
    s = np.clip(np.einsum("ij,ij->i", x - a, d) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    gap = np.linalg.norm(a + s[:, None] * d - x, axis=1)
    e = int(np.argmin(gap / np.sqrt(np.where(length2 > 0, length2, np.inf))))
    if gap[e] > tol * np.sqrt(length2[e]):
        return None
    rows = modes.reshape(-1, 3, modes.shape[1])
    return (1 - s[e]) * rows[e] + s[e] * rows[e + 1]
