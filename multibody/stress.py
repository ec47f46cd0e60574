"""Stress recovery from nodal stress modes: σ(q) = Σ_j q_j σ_j, and the von Mises stress.
Voigt order [xx, yy, zz, yz, xz, xy] (stresses, Pa), as in the ROM file. numpy only."""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError


def modal_stress(stress_modes, q) -> np.ndarray:
    """Nodal Voigt stresses (n, 6) = Σ_j q_j stress_modes[j] for stress_modes (m, n, 6), q (m,)."""
    S = np.asarray(stress_modes, dtype=float)
    q = np.asarray(q, dtype=float)
    if S.ndim != 3 or S.shape[2] != 6 or q.shape != (S.shape[0],):
        raise InputError("stress_modes / q shapes", (S.shape, q.shape), "allowed: (m, n, 6) and (m,)")
    return np.tensordot(q, S, axes=(0, 0)) if S.shape[0] else np.zeros(S.shape[1:])


def von_mises(s) -> np.ndarray:
    """Von Mises equivalent stress of Voigt stresses s (..., 6) [xx, yy, zz, yz, xz, xy]:
    σ_v = sqrt(½((σxx−σyy)² + (σyy−σzz)² + (σzz−σxx)²) + 3(σyz² + σxz² + σxy²))."""
    s = np.asarray(s, dtype=float)
    if s.shape[-1:] != (6,):
        raise InputError("stress shape", s.shape, "allowed: (..., 6) Voigt [xx, yy, zz, yz, xz, xy]")
    xx, yy, zz, yz, xz, xy = np.moveaxis(s, -1, 0)
    return np.sqrt(0.5 * ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) + 3.0 * (yz ** 2 + xz ** 2 + xy ** 2))
