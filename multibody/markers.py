"""Markers: a point (and its small rotation) of a body where joints, forces and sensors act.

On a flexible body r = R + A(x̄ + Φ_t q) and a direction d fixed at the marker turns with the
body and the marker's elastic rotation θ = Φ_r q: d_w = A(d + θ × d). Ground markers are fixed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import cross, d_rotate, skew


@dataclass
class Marker:
    body: int | None                  # index into System.bodies; None for ground
    x: np.ndarray                     # (3,) body frame (world for ground)
    Phi_t: np.ndarray                 # (3, m) translation rows
    Phi_r: np.ndarray                 # (3, m) rotation rows (zeros where not known)
    label: str = ""

    def position(self, st):
        if self.body is None:
            return self.x
        b = st[self.body]
        return b.R + b.A @ (self.x + self.Phi_t @ b.q)

    def position_jacobian(self, st):
        """∂r/∂(R, p, q) of the marker's body (3 x (7+m)); None for ground."""
        if self.body is None:
            return None
        b = st[self.body]
        return np.hstack([np.eye(3), d_rotate(b.p, self.x + self.Phi_t @ b.q), b.A @ self.Phi_t])

    def direction(self, st, d):
        if self.body is None:
            return d
        b = st[self.body]
        return b.A @ (d + cross(self.Phi_r @ b.q, d))

    def direction_jacobian(self, st, d):
        if self.body is None:
            return None
        b = st[self.body]
        return np.hstack([np.zeros((3, 3)), d_rotate(b.p, d + cross(self.Phi_r @ b.q, d)),
                          -b.A @ skew(d) @ self.Phi_r])
