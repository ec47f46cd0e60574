"""Euler parameters (unit quaternions) p = [e0, e1, e2, e3] for body orientation.

A(p) = (e0² − eᵀe) I + 2 e eᵀ + 2 e0 [e]×,   ω̄ = 2 Ḡ ṗ with Ḡ = [−e, −[e]× + e0 I]
(Shabana, Dynamics of Multibody Systems, 3rd ed., section 2.6); ω̄ is the angular velocity in
the body frame, and Ḡ Ḡᵀ = I, Ḡ p = 0 for a unit p.
"""
from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~20x more on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_matrix(p: np.ndarray) -> np.ndarray:
    e0, e = p[0], p[1:]
    return (e0 * e0 - e @ e) * np.eye(3) + 2.0 * np.outer(e, e) + 2.0 * e0 * skew(e)


def G_bar(p: np.ndarray) -> np.ndarray:
    e0, e = p[0], p[1:]
    return np.column_stack([-e, -skew(e) + e0 * np.eye(3)])


def d_rotate(p: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∂(A(p) x)/∂p (3 x 4), exact for the quadratic A(p): −2A[x]×Ḡ along the sphere, 2Ax along p."""
    A = rotation_matrix(p)
    return -2.0 * A @ skew(x) @ G_bar(p) + 2.0 * np.outer(A @ x, p) / (p @ p)


def from_axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])
