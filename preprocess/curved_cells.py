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


def inverted(x: np.ndarray, xi: np.ndarray | None = None) -> np.ndarray:
    """Mask (ncells,) of cells whose det J is not positive at some point of xi (default: the
    assembly's quadrature points)."""
    return (jacobian_determinants(x, quadrature_points() if xi is None else xi) <= 0).any(axis=1)
