"""Identities of rigid-body mechanics that every layer uses, written once.

  [v]× w = v × w                                  the skew (cross-product) matrix
  J = tr(P) I − P,  P = ½ tr(J) I − J            inertia tensor J and second moments of mass
                                                  P = ∫ ρ x xᵀ dV about the same point
(e.g. Shabana, Dynamics of Multibody Systems, 4th ed., §2.7 and §3.5)."""
from __future__ import annotations

import numpy as np


def skew(v) -> np.ndarray:
    """[v]× of a vector (3,) -> (3, 3), or of each row of v (k, 3) -> (k, 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def inertia(P) -> np.ndarray:
    """The inertia tensor J = tr(P) I − P from the second moments of mass P (3 x 3)."""
    P = np.asarray(P, dtype=float)
    return np.trace(P) * np.eye(3) - P


def second_moments(J) -> np.ndarray:
    """The second moments of mass P = ½ tr(J) I − J from the inertia tensor J (3 x 3)."""
    J = np.asarray(J, dtype=float)
    return 0.5 * np.trace(J) * np.eye(3) - J
