"""The 20-node serendipity hexahedron (Abaqus C3D20, Nastran CHEXA 20) on [-1, 1]³, Abaqus's
node order: corners 1-8 as C3D8, then the mid-edge nodes of 1-2, 2-3, 3-4, 4-1 (9-12), of 5-6,
6-7, 7-8, 8-5 (13-16) and of 1-5, 2-6, 3-7, 4-8 (17-20).

  corner i:            N_i = (1 + ξ ξ_i)(1 + η η_i)(1 + ζ ζ_i)(ξ ξ_i + η η_i + ζ ζ_i − 2) / 8
  mid-edge, ξ_i = 0:   N_i = (1 − ξ²)(1 + η η_i)(1 + ζ ζ_i) / 4   (likewise for η_i, ζ_i = 0)
(Zienkiewicz & Taylor vol. 1, 6th ed., §6.4, serendipity family): complete to degree 2.

Rules: 3 x 3 x 3 Gauss points for K (Abaqus's C3D20 full integration; Bᵀ C B is of degree 4
per direction on a parallelepiped) and 4 x 4 x 4 for K_G (G σ Gᵀ: degree 6 per direction).
"""
from __future__ import annotations

import numpy as np

from .gauss import cube_rule
from .hex8 import NODES as CORNERS

NAME = "C3D20"
_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7))
NODES = np.vstack([CORNERS, [0.5 * (CORNERS[a] + CORNERS[b]) for a, b in _EDGES]])
_CORNER, _EDGE = slice(0, 8), slice(8, 20)
_ZERO = np.argmin(np.abs(NODES[_EDGE]), axis=1)              # the direction along each edge


def shape(xi) -> np.ndarray:
    x = np.atleast_2d(xi)[:, None, :]
    out = np.empty((x.shape[0], 20))
    c = NODES[None, _CORNER]
    out[:, _CORNER] = (1 + x * c).prod(-1) * ((x * c).sum(-1) - 2) / 8
    e = NODES[None, _EDGE]
    along = np.take_along_axis(np.broadcast_to(x, (x.shape[0], 12, 3)), _ZERO[None, :, None], -1)[..., 0]
    across = np.where(e == 0, 1.0, 1 + x * e).prod(-1)
    out[:, _EDGE] = (1 - along ** 2) * across / 4
    return out


def gradients(xi) -> np.ndarray:
    x = np.atleast_2d(xi)[:, None, :]
    p = x.shape[0]
    out = np.empty((p, 20, 3))
    c = NODES[None, _CORNER]
    f = 1 + x * c
    s = (x * c).sum(-1)
    for r in range(3):               # ∂/∂ξ_r: ξ_ir Π_{s≠r} f_s (s + 1 + ξ_r ξ_ir − 2) / 8
        others = np.delete(f, r, axis=-1).prod(-1)
        out[:, _CORNER, r] = c[..., r] * others * (s + x[..., r] * c[..., r] - 1) / 8
    e = NODES[None, _EDGE]
    xe = np.broadcast_to(x, (p, 12, 3))
    for r in range(3):
        factor = np.where(e == 0, 1 - xe ** 2, 1 + xe * e)           # (1 − ξ²) along, (1 + ξ ξ_i) across
        d = np.where(e == 0, -2 * xe, e)                             # their derivatives
        rest = np.delete(factor, r, axis=-1).prod(-1)
        out[:, _EDGE, r] = d[..., r] * rest / 4
    return out


def stiffness_rule() -> tuple[np.ndarray, np.ndarray]:
    return cube_rule(3)


def geometric_rule() -> tuple[np.ndarray, np.ndarray]:
    return cube_rule(4)
