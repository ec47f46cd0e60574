"""`reduction.modes = "auto"`: the fewest modes that carry the body's loads.

A reduced body deflects in its kept modes; what a load puts into the others is its residual
flexibility (MacNeal 1971), U_c − Φ_k Λ_k⁻¹ Φ_kᵀ K U_c for the static displacement U_c of unit
load case c (the 12 inertial cases and 6 per loaded interface, contracts/rom.py). "auto" keeps
the fewest leading modes k for which, in every case, the largest nodal residual is at most
`tolerance` × the largest nodal static displacement of all cases, each case weighed as a
standard acceleration g₀ loads the body (angular cases g₀/ℓ and (g₀/ℓ) rad²/s², interface
forces m g₀, moments m g₀ ℓ; ℓ the body's size, m its mass). The weights are the body's own, so
the ROM stays a function of the body alone (its cache key). Degenerate pairs (the bending pairs
of a symmetric section) are kept whole. Limited to `AUTO_MAX` modes, said when reached.
"""
from __future__ import annotations

import numpy as np

from contracts.rom import INERTIAL_CASES

AUTO_MAX = 32                  # the modes computed to choose from
AUTO_TOL = 0.01                # reduction.modes_tolerance unless given
G0 = 9.81                      # m/s², the reference acceleration of the weights
DEGENERATE = 1e-3              # relative gap of ω² under which two modes are a pair


def case_weights(cases: list, size: float, mass: float) -> np.ndarray:
    """The weight of each unit load case (module docstring)."""
    w = []
    for c in cases:
        if c.startswith("acc_"):
            w.append(G0)
        elif c in INERTIAL_CASES:                     # angacc_*, omega_*: per rad/s², rad²/s²
            w.append(G0 / size)
        else:
            w.append(mass * G0 * (1.0 if c.rpartition(".")[2][0] == "f" else size))
    return np.array(w)


def nodal_max(U: np.ndarray) -> np.ndarray:
    """max over nodes of |u| per column of U (3n x k)."""
    return np.linalg.norm(U.reshape(-1, 3, U.shape[1]), axis=1).max(axis=0)


def participations(K, lam: np.ndarray, Phi: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The modes' static participations Λ⁻¹ Φᵀ K U (m x cases) in the static displacements U
    (Φ K-orthogonal: Φᵀ K Φ = Λ)."""
    return (Phi.T @ (K @ U)) / lam[:, None]


def residual_flexibility(K, lam: np.ndarray, Phi: np.ndarray, U: np.ndarray) -> np.ndarray:
    """U − Φ Λ⁻¹ Φᵀ K U: what the modes miss of the static displacements U, their K-orthogonal
    complement (MacNeal 1971)."""
    return U - Phi @ participations(K, lam, Phi, U)


def excited_modes(K, lam: np.ndarray, Phi: np.ndarray, U: np.ndarray, weights: np.ndarray,
                  tolerance: float, rows=None) -> tuple[int, float]:
    """(k, the worst residual over the allowed) for the leading modes of (λ, Φ) (K-orthogonal,
    ascending) and the static displacements U of the weighted cases; `rows` (3n x N) takes the
    nodal translations from the coordinates where they are not U's own (beams: slopes too)."""
    U = U * weights
    P = participations(K, lam, Phi, U)
    if rows is not None:
        U, Phi = rows @ U, rows @ Phi
    allowed = tolerance * float(nodal_max(U).max())
    R = U.copy()
    k, worst = 0, float(nodal_max(R).max()) / allowed if allowed > 0 else 0.0
    while worst > 1.0 and k < len(lam):
        k += 1
        while k < len(lam) and lam[k] - lam[k - 1] <= DEGENERATE * lam[k - 1]:
            k += 1                                    # the pair's partner too
        R = U - Phi[:, :k] @ P[:k]
        worst = float(nodal_max(R).max()) / allowed
    return max(k, 1), worst


def keep_excited(K, lam: np.ndarray, Phi: np.ndarray, U: np.ndarray, cases: list, nodes: np.ndarray, mass: float,
                 reduction: dict, progress, where: str, rows=None) -> tuple[np.ndarray, np.ndarray]:
    """(λ, Φ) of the leading modes `reduction.modes = "auto"` keeps, with the body's own case
    weights (size: the diagonal of its nodes' bounding box), said on `progress`; warned when the
    modes computed do not reach the tolerance (all are kept then)."""
    tol = reduction.get("modes_tolerance", AUTO_TOL)
    size = float(np.linalg.norm(np.ptp(nodes, axis=0)))
    k, worst = excited_modes(K, lam, Phi, U, case_weights(cases, size, mass), tol, rows)
    if worst > 1.0:
        progress.warn(f"{where}.reduction.modes = \"auto\": the {len(lam)} modes computed carry the loads only to "
                      f"{worst * tol:.2g} of their static deflection (modes_tolerance = {tol:g}); all are kept")
    progress.say(f"  modes = auto: {k} of {len(lam)} modes carry every load case to {tol:g} of the largest "
                 f"static deflection")
    return lam[:k], Phi[:, :k]
