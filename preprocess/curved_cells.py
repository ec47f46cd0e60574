"""Inverted curved tetrahedra: det J of the isoparametric map at the quadrature points the
assembly integrates at.

dolfinx integrates with |det J| (ufl's integral scaling), so a P2 cell whose curved map folds
over (det J < 0 somewhere) adds volume, mass and stiffness instead of failing. The sign of det J
is checked at the points of the rules UFL picks for the P2-geometry forms of fe_assembly:
degree 3 (volume, 1 dV), 5 (stiffness, grad u : grad v dV) and 7 (mass, rho u v dV) on P2
geometry; tests/test_curved_cells.py checks that UFL still estimates these degrees.
"""
from __future__ import annotations

import basix
import numpy as np

from contracts import p2_tetrahedron as p2

QUADRATURE_DEGREES = (3, 5, 7)
CHUNK = 20000                               # cells per einsum: (CHUNK, 51, 3, 3) doubles ~ 70 MB


def quadrature_points(degrees=QUADRATURE_DEGREES) -> np.ndarray:
    """Reference points (p, 3) of basix's default tetrahedron rules of the given degrees
    (the rules dolfinx assembles with), all together."""
    return np.vstack([basix.make_quadrature(basix.CellType.tetrahedron, d)[0] for d in degrees])


def to_dolfinx_order(reference_coords: np.ndarray) -> np.ndarray:
    """perm with nodes[:, perm] in dolfinx's order, from another numbering's reference node
    coordinates (k, 3) on the same reference tetrahedron (gmsh: getElementProperties)."""
    ref = p2.reference_nodes(2 if len(reference_coords) == 10 else 1)
    dist = np.linalg.norm(ref[:, None, :] - reference_coords[None, :, :], axis=2)
    perm = dist.argmin(axis=1)
    if not np.allclose(dist[np.arange(len(ref)), perm], 0) or len(set(perm)) != len(ref):
        raise ValueError("reference nodes are not those of the Lagrange tetrahedron")
    return perm


def jacobian_determinants(x: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """det J (ncells, p) of the Lagrange maps of cells with nodes x (ncells, 4 | 10, 3), dolfinx
    order, at reference points xi (p, 3): J = sum_j x_j ⊗ dN_j/dxi."""
    order = 1 if x.shape[1] == 4 else 2
    dN = p2.reference_gradients(order, xi)                       # (p, k, 3)
    out = np.empty((x.shape[0], len(xi)))
    for s in range(0, x.shape[0], CHUNK):
        J = np.einsum("cja,qjr->cqar", x[s:s + CHUNK], dN, optimize=True)
        out[s:s + CHUNK] = det3(J)
    return out


def det3(J: np.ndarray) -> np.ndarray:
    """Determinants of (..., 3, 3) matrices by cofactors (np.linalg.det factorises each one)."""
    return (J[..., 0, 0] * (J[..., 1, 1] * J[..., 2, 2] - J[..., 1, 2] * J[..., 2, 1])
            - J[..., 0, 1] * (J[..., 1, 0] * J[..., 2, 2] - J[..., 1, 2] * J[..., 2, 0])
            + J[..., 0, 2] * (J[..., 1, 0] * J[..., 2, 1] - J[..., 1, 1] * J[..., 2, 0]))


def affine_dets(x: np.ndarray) -> np.ndarray:
    """det J (ncells,) of the straight cells on the vertices: 6 x the signed volume."""
    return det3(np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=-1))


def curved(x: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Mask (ncells,) of P2 cells with an edge node off its edge's midpoint (the others are affine)."""
    if x.shape[1] == 4:
        return np.zeros(len(x), dtype=bool)
    a, b = np.array(p2.EDGES).T
    off = np.abs(x[:, 4:] - 0.5 * (x[:, a] + x[:, b])).max(axis=(1, 2))
    return off > rtol * np.abs(x[:, b] - x[:, a]).max(axis=(1, 2))


def inverted(x: np.ndarray, xi: np.ndarray | None = None) -> np.ndarray:
    """Mask (ncells,) of cells whose map folds: det J is zero or of the other sign than the
    straight cell's at some point of xi (default: the assembly's quadrature points). Either
    orientation is a valid cell (the assembly takes |det J|); only affine cells are exempt
    from the evaluation, their det J being the straight cell's everywhere."""
    sign = np.sign(affine_dets(x))
    bad = sign == 0
    c = np.flatnonzero(curved(x) & ~bad)
    dets = jacobian_determinants(x[c], quadrature_points() if xi is None else xi)
    bad[c] = (dets * sign[c, None] <= 0).any(axis=1)
    return bad
