"""Reduced inertia invariants of a beam model by direct projection of its shape integrals.

Beam elements are not isoparametric (slopes and rotations are nodal coordinates), so the
shortcut of reduce/invariants.py (everything from one scalar M_s) does not hold; instead, with
the undeformed nodal coordinates q0 (eq. 17), the nodal mode matrix Φ = B2 V (eq. 18 with the
modal basis V) and the assembled S̄, S_kl (lecture 6, "tehetetlenségi alak-integrálok"):
  m       = Σ ρ A l                                          I1
  s0      = S̄ q0                  (3,)                       I2
  I3      = S̄ Φ                   (3, m)                     I3
  P0[k,l] = q0ᵀ S_kl q0 + P0_sec   (3, 3)                     I7 = tr(P0) I − P0
  P1[k,l] = q0ᵀ S_kl Φ + P1_sec Φ  (3, 3, m)                  I4, I5, I8
  P2[k,l] = Φᵀ S_kl Φ              (3, 3, m, m)               I6 = Σ_k P2[k,k] = Φᵀ S_ff Φ, I9
the same schema as the solid route; P0_sec, P1_sec are the section's own second moments and
its spin–torsion coupling (preprocess/beam/element.element_section_moments).
"""
from __future__ import annotations

import numpy as np


def beam_invariants(S_bar, S_kl, q0, Phi, mass: float, P0_section, P1_section) -> dict:
    """The invariants above as a dict (mass, s0, I3, P0, P1, P2); S_kl a 3 x 3 nest of (N, N)
    matrices (sparse or dense). P0 and P2 are symmetrised (S_kl = S_lkᵀ)."""
    q0 = np.asarray(q0, float)
    Phi = np.asarray(Phi, float)
    SPhi = [[np.asarray(S_kl[k][l] @ Phi) for l in range(3)] for k in range(3)]     # O(nnz m)
    s0 = np.asarray(S_bar @ q0, float)
    I3 = np.asarray(S_bar @ Phi, float).reshape(3, -1)
    P0 = np.array([[q0 @ np.asarray(S_kl[k][l] @ q0) for l in range(3)] for k in range(3)]) + P0_section
    P1 = np.array([[q0 @ SPhi[k][l] for l in range(3)] for k in range(3)]) + np.asarray(P1_section) @ Phi
    P2 = np.array([[Phi.T @ SPhi[k][l] for l in range(3)] for k in range(3)])
    P2 = 0.5 * (P2 + P2.transpose(1, 0, 3, 2))
    return {"mass": float(mass), "s0": s0, "I3": I3, "P0": 0.5 * (P0 + P0.T), "P1": P1, "P2": P2}
