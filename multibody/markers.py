"""Markers: a point (and its small rotation) of a body where joints, forces and sensors act.

On a flexible body r = R + A(x̄ + Φ_t q) and a direction d fixed at the marker turns with the
body and the marker's elastic rotation θ = Φ_r q: d_w = A(d + θ × d). Ground markers are fixed.
Positions, directions and their Jacobians are evaluated by multibody/kernels/.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels


@dataclass
class Marker:
    body: int | None                  # index into System.bodies; None for ground
    x: np.ndarray                     # (3,) body frame (world for ground)
    Phi_t: np.ndarray                 # (3, m) translation rows
    Phi_r: np.ndarray                 # (3, m) rotation rows (zeros where not known)
    label: str = ""
    group: int = -1                   # index of its interface among the body's stiffening load cases

    def __post_init__(self):
        self.x, self.Phi_t, self.Phi_r = (np.ascontiguousarray(a, dtype=float)
                                          for a in (self.x, self.Phi_t, self.Phi_r))

    def position(self, st):
        if self.body is None:
            return self.x
        b = st[self.body]
        return kernels.marker_position(self.x, self.Phi_t, b.R, b.A, b.q)

    def record(self) -> np.ndarray:
        return kernels.pack_marker(self.x, self.Phi_t, self.Phi_r)


def elastic_deflection(marker, Q: np.ndarray) -> np.ndarray:
    """The marker's elastic deflection Φ_t q (N, 3) in body axes, m, for the body's modal
    coordinates Q (N, m): its displacement relative to the floating frame (planar markers: z = 0)."""
    d = np.asarray(Q, float) @ marker.Phi_t.T
    return np.hstack([d, np.zeros((len(d), 3 - d.shape[1]))])
