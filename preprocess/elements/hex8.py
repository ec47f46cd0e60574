"""The trilinear hexahedron (Abaqus C3D8, Nastran CHEXA 8, ANSYS Hex8 / SOLID185) on [-1, 1]³,
Abaqus's node order: face ζ = −1 counter-clockwise (1-2-3-4), then face ζ = +1 above it (5-8).

  N_i = (1 + ξ ξ_i)(1 + η η_i)(1 + ζ ζ_i) / 8      (Zienkiewicz & Taylor vol. 1, 6th ed., eq. 6.13)

Rules: 2 x 2 x 2 Gauss points for both K (Abaqus's C3D8 full integration, exact for Bᵀ C B of
degree 2 per direction on a parallelepiped) and K_G (G σ Gᵀ: degree 3 per direction).
"""
from __future__ import annotations

import numpy as np

from .gauss import cube_rule

NAME = "C3D8"
NODES = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                  [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)


def _factors(xi) -> np.ndarray:
    """(p, 8, 3): the three factors (1 + ξ_r ξ_ir) / 2 of each N_i."""
    return 0.5 * (1.0 + np.atleast_2d(xi)[:, None, :] * NODES[None])


def shape(xi) -> np.ndarray:
    return _factors(xi).prod(axis=-1)


def gradients(xi) -> np.ndarray:
    f = _factors(xi)
    out = np.empty(f.shape)
    for r in range(3):                       # ∂N_i/∂ξ_r = (ξ_ir / 2) Π_{s≠r} factor_s
        others = [s for s in range(3) if s != r]
        out[..., r] = 0.5 * NODES[None, :, r] * f[..., others[0]] * f[..., others[1]]
    return out


def stiffness_rule() -> tuple[np.ndarray, np.ndarray]:
    return cube_rule(2)


def geometric_rule() -> tuple[np.ndarray, np.ndarray]:
    return cube_rule(2)
