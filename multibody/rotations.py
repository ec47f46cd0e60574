"""Euler parameters (unit quaternions) p = [e0, e1, e2, e3] for body orientation.

A(p) = (e0² − eᵀe) I + 2 e eᵀ + 2 e0 [e]×,   ω̄ = 2 Ḡ ṗ with Ḡ = [−e, −[e]× + e0 I]
(Shabana, Dynamics of Multibody Systems, 3rd ed., section 2.6); ω̄ is the angular velocity in
the body frame, and Ḡ Ḡᵀ = I, Ḡ p = 0 for a unit p. The formulas are the compiled ones of
multibody/kernels/; these wrappers take any array-like.
"""
from __future__ import annotations

import numpy as np

from . import kernels


def _v(a):
    return np.ascontiguousarray(a, dtype=float)


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~20x more on single vectors)."""
    return kernels.cross(_v(a), _v(b))


def rotation_matrix(p) -> np.ndarray:
    return kernels.rotation_matrix(_v(p))


def G_bar(p) -> np.ndarray:
    return kernels.G_bar(_v(p))


def from_axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])
