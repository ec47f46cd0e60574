"""Solid elements as small modules, one element per file (scikit-fem style), pure numpy.

Each module gives, on its reference cell:
  NAME                 the element (the deck's type name: C3D4, C3D10, C3D8, C3D20)
  NODES                (nn, 3) reference coordinates of its nodes, in its cell node order
  shape(xi)            N_j (p, nn) at reference points xi (p, 3)
  gradients(xi)        ∂N_j/∂ξ_r (p, nn, 3)
  stiffness_rule()     (points, weights): the full integration of the exporting codes, exact for
                       Bᵀ C B on straight-sided (affine) cells
  geometric_rule()     (points, weights) exact for the initial-stress integrand G σ Gᵀ on affine
                       cells (σ from the element's own displacement field)
The width of a cell array names its element: 4, 10 (dolfinx order), 8, 20 (Abaqus order).
"""
from __future__ import annotations

from contracts.errors import InputError

from . import hex8, hex20, tet4, tet10

BY_WIDTH = {m.NODES.shape[0]: m for m in (tet4, tet10, hex8, hex20)}
BY_NAME = {m.NAME: m for m in (tet4, tet10, hex8, hex20)}


def element_of(cells) -> object:
    """The element module of a (c, nn) cell array, by its node count."""
    nn = cells.shape[1] if getattr(cells, "ndim", 0) == 2 else None
    if nn not in BY_WIDTH:
        raise InputError("cells shape", getattr(cells, "shape", None),
                         "allowed: (c, 4 | 10) tetrahedra or (c, 8 | 20) hexahedra")
    return BY_WIDTH[nn]
