"""Tensor-product Gauss–Legendre rules on the cube [-1, 1]³: n points per direction integrate
polynomials of degree 2n − 1 in each coordinate exactly (Abramowitz & Stegun 25.4.29)."""
from __future__ import annotations

import numpy as np


def cube_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (n³, 3), weights (n³,)) of the n x n x n Gauss–Legendre rule."""
    x, w = np.polynomial.legendre.leggauss(n)
    grid = np.stack(np.meshgrid(x, x, x, indexing="ij"), axis=-1).reshape(-1, 3)
    weights = np.einsum("i,j,k->ijk", w, w, w).ravel()
    return grid, weights
