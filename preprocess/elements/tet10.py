"""The quadratic tetrahedron (Abaqus C3D10, Nastran CTETRA 10, ANSYS Tet10) in dolfinx's P2 node
order (contracts.p2_tetrahedron; the import reorders the decks' cells into it).

Rules on the reference cell (volume 1/6):
  stiffness: the 4-point rule of degree 2, points (a, b, b, b) and permutations in barycentric
             coordinates, a = (5 + 3√5)/20, weight 1/24 each (Zienkiewicz & Taylor vol. 1,
             6th ed., table 6.4) — Abaqus's C3D10 stiffness rule;
  geometric: the 5-point rule of degree 3, the centroid with weight −2/15 and (1/2, 1/6, 1/6,
             1/6) and permutations with weight 3/40 (Stroud T3:3-1; Zienkiewicz & Taylor
             table 6.4), as Bᵀσ B of a P2 field is cubic on an affine cell.
"""
from __future__ import annotations

import numpy as np

from contracts.p2_tetrahedron import barycentric, basis, reference_gradients, reference_nodes

NAME = "C3D10"
NODES = reference_nodes(2)


def _permuted(a: float, b: float) -> np.ndarray:
    """The four points with barycentric coordinates a at one vertex, b at the others (ξ = L_1..3)."""
    L = np.full((4, 4), b)
    np.fill_diagonal(L, a)
    return L[:, 1:]


def shape(xi) -> np.ndarray:
    return basis(barycentric(np.atleast_2d(xi)), 2)


def gradients(xi) -> np.ndarray:
    return reference_gradients(2, xi)


def stiffness_rule() -> tuple[np.ndarray, np.ndarray]:
    a = (5.0 + 3.0 * np.sqrt(5.0)) / 20.0
    return _permuted(a, (1.0 - a) / 3.0), np.full(4, 1.0 / 24.0)


def geometric_rule() -> tuple[np.ndarray, np.ndarray]:
    points = np.vstack([np.full((1, 3), 0.25), _permuted(0.5, 1.0 / 6.0)])
    return points, np.array([-2.0 / 15.0] + [3.0 / 40.0] * 4)
