"""The linear tetrahedron (Abaqus C3D4, Nastran CTETRA 4, ANSYS Tet4; dolfinx P1): the basis of
contracts.p2_tetrahedron on the reference cell (0,0,0), (1,0,0), (0,1,0), (0,0,1)."""
from __future__ import annotations

import numpy as np

from contracts.p2_tetrahedron import barycentric, basis, reference_gradients, reference_nodes

NAME = "C3D4"
NODES = reference_nodes(1)
_CENTROID = (np.full((1, 3), 0.25), np.array([1.0 / 6.0]))     # constant strain: one point, volume 1/6


def shape(xi) -> np.ndarray:
    return basis(barycentric(np.atleast_2d(xi)), 1)


def gradients(xi) -> np.ndarray:
    return reference_gradients(1, xi)


def stiffness_rule() -> tuple[np.ndarray, np.ndarray]:
    return _CENTROID


def geometric_rule() -> tuple[np.ndarray, np.ndarray]:
    return _CENTROID
