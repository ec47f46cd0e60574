"""Rigid-body mass properties from M_s and the node coordinates X (n x 3).

Isoparametric Lagrange elements interpolate the geometry exactly (x = Σ φ_i X_i), so
  m = 1ᵀ M_s 1,  s0 = Xᵀ M_s 1 (first moment),  P0 = Xᵀ M_s X (second moments),
are exact whenever M_s is integrated exactly (docs/theory.md section 3).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .shape_integrals import nodal_masses
from contracts.tensors import inertia


def mass_properties(M_s: sp.spmatrix, X: np.ndarray) -> dict:
    """mass (kg), center_of_mass (m), inertia about the center of mass (kg m², geometry axes)."""
    w = nodal_masses(M_s)
    m = float(w.sum())
    s0 = X.T @ w
    c = s0 / m
    Xc = X - c                                        # shift first: no cancellation in P - m c cᵀ
    P = Xc.T @ (M_s @ Xc)
    P = 0.5 * (P + P.T)
    J = inertia(P)
    return {"mass": m, "center_of_mass": c, "inertia": J, "second_moments": P}
