"""Geometric stiffening of a beam model: the reduced K̂_G of each unit load case.

The beam twin of reduce/geometric_stiffness.py: the unit load cases (reduce/load_cases.py) as
consistent nodal loads, their static solution with the body's reference conditions (inertia
relief for a free beam), the element axial force N of each case, and
K̂_G,c = Φᵀ (Σ_e N_e,c ∫ S'ᵀ S' dx) Φ.

Everything per element comes with the model (preprocess/beam/model.py): the consistent loads of
affine acceleration fields on the centreline (ρA; the section's rotary inertia is left out, as
in the seed's element), the rows of N_e = EA (u_B − u_A)/l and each element's geometric
stiffness for N_e = 1 (Przemieniecki 1968; Cook et al. 2002 sec. 18.3).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from preprocess.beam import BeamModel

from ..load_cases import acceleration_matrices, relieve
from .reference_conditions import COMPONENTS, named_conditions, reference_matrix, rigid_modes


def inertial_loads(model: BeamModel, origin) -> np.ndarray:
    """Consistent nodal loads −∫ρA Nᵀ a_c(x̄ − origin) dx of the 12 inertial cases; (N, 12).
    a_c(x̄ − o) = A_c x̄ + (b_c − A_c o), on the model's loads of the affine fields."""
    T = acceleration_matrices().copy()                                    # (12, 3, 4): [A_c | b_c]
    T[:, :, 3] -= T[:, :, :3] @ np.asarray(origin, float)
    return -np.einsum("akm,ckm->ac", model.acceleration_loads, T)


def interface_loads(rows: dict, n_dofs: int) -> np.ndarray:
    """Nodal loads of a unit force / moment (body axes) at each interface: Tᵀ e and Rᵀ e of its
    translation and rotation rows (virtual work); (N, 6 per interface)."""
    out = [np.hstack([T.T, R.T]) for T, R in rows.values()]
    return np.hstack(out) if out else np.zeros((n_dofs, 0))


def static_solution(model: BeamModel, F: np.ndarray, B2, free: bool, origin) -> np.ndarray:
    """u of K u = F with the reference conditions (u = B2 ũ); a free beam: the relieved loads
    (self-equilibrated) on a beam clamped at its start, whose reactions are then zero."""
    if free:
        F = relieve(model.M, rigid_modes(model.kind, model.nodes - origin), F)
        conds = named_conditions(model.kind, model.nodes, model.vertex_nodes, "clamped")[0]
        B2 = reference_matrix(model.n_dofs, model.dofs_per_node, conds)
    B2 = sp.csr_matrix(B2)
    Kc = (B2.T @ model.K @ B2).tocsc()
    return B2 @ np.asarray(spla.splu(Kc).solve(np.asarray(B2.T @ F)))


def reduced_geometric_stiffness(model: BeamModel, U: np.ndarray, Phi: np.ndarray) -> np.ndarray:
    """K̂_G (k, m, m) of the static displacements U (N, k): Σ_e N_e,c Φ_eᵀ K_G,e(N = 1) Φ_e with
    Φ_e = Φ[dofs[e]] = B1^e Φ, the same as Φᵀ (Σ_e N_e,c B1ᵀ K_G,e B1) Φ."""
    N = np.einsum("ea,eac->ec", model.axial_force_rows, U[model.dofs])   # (ne, k) axial forces
    Phi_e = Phi[model.dofs]                                               # (ne, nd, m)
    G = np.einsum("eam,eab,ebn->emn", Phi_e, model.geometric_stiffness_blocks, Phi_e)
    out = np.einsum("ec,emn->cmn", N, G)
    return 0.5 * (out + out.transpose(0, 2, 1))


def frame_points(comps: dict, kind: str) -> set:
    """Points whose every nodal coordinate is held (a clamped start): their loads go straight
    into the support, so they get no load cases."""
    return {p for p, c in comps.items() if len(c) == len(COMPONENTS[kind])}
