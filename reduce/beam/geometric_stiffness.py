"""Geometric stiffening of a beam body (the beam twin of reduce/geometric_stiffness.py):
the unit load cases (reduce/load_cases.py) as consistent nodal loads, their static solution
with the body's reference conditions (inertia relief for a free beam), the element axial
force N of each case, and K̂_G,c = Φᵀ (Σ_e N_e,c ∫ S'ᵀ S' dx) Φ (preprocess/beam_element.py).

The loads act on the centreline (ρA; the section's rotary inertia is left out, as in the
seed's element); the fields are linear in x̄, so 4 Gauss points integrate them exactly.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from preprocess.beam.element import GAUSS_W, GAUSS_XI, axial_force, body_rows, element_geometric_stiffness
from preprocess.beam.model import BeamBody, _scatter

from .reference_conditions import COMPONENTS, named_conditions, reference_matrix, rigid_modes
from ..load_cases import acceleration_matrices, relieve


def inertial_loads(body: BeamBody, origin) -> np.ndarray:
    """Consistent nodal loads −∫ρA Nᵀ a_c(x̄) dx of the 12 inertial cases, x̄ about `origin`; (N, 12)."""
    T = acceleration_matrices()
    rhoA = body.material["rho"] * body.section["A"]
    F = np.zeros((body.n_dofs, len(T)))
    for j, (a, b) in enumerate(body.elements):
        l, C = body.lengths[j], body.frames[j]
        xa, xb = body.nodes[a] - origin, body.nodes[b] - origin
        Ng, _ = body_rows(body.kind, GAUSS_XI, l, C)                          # (g, 3, nd)
        xg = xa[None] + GAUSS_XI[:, None] * (xb - xa)[None]
        acc = np.einsum("ckl,gl->gkc", T[:, :, :3], xg) + T[:, :, 3].T[None]  # (g, 3, 12)
        np.add.at(F, body.dofs[j], -rhoA * l * np.einsum("g,gka,gkc->ac", GAUSS_W, Ng, acc))
    return F


def interface_loads(rows: dict, n_dofs: int) -> np.ndarray:
    """Nodal loads of a unit force / moment (body axes) at each interface: Tᵀ e and Rᵀ e of its
    translation and rotation rows (virtual work); (N, 6 per interface)."""
    out = [np.hstack([T.T, R.T]) for T, R in rows.values()]
    return np.hstack(out) if out else np.zeros((n_dofs, 0))


def static_solution(body: BeamBody, F: np.ndarray, B2, free: bool, origin) -> np.ndarray:
    """u of K u = F with the reference conditions (u = B2 ũ); a free beam: the relieved loads
    (self-equilibrated) on a beam clamped at its start, whose reactions are then zero."""
    if free:
        F = relieve(body.M, rigid_modes(body.kind, body.nodes - origin), F)
        conds = named_conditions(body.kind, body.nodes, body.vertex_nodes, "clamped")[0]
        B2 = reference_matrix(body.n_dofs, body.dofs_per_node, conds)
    B2 = sp.csr_matrix(B2)
    Kc = (B2.T @ body.K @ B2).tocsc()
    return B2 @ np.asarray(spla.splu(Kc).solve(np.asarray(B2.T @ F)))


def reduced_geometric_stiffness(body: BeamBody, U: np.ndarray, Phi: np.ndarray) -> np.ndarray:
    """K̂_G (k, m, m) of the static displacements U (N, k)."""
    EA = body.material["E"] * body.section["A"]
    blocks = np.zeros((U.shape[1], len(body.elements), body.dofs.shape[1], body.dofs.shape[1]))
    for j in range(len(body.elements)):
        l, C = body.lengths[j], body.frames[j]
        N = axial_force(body.kind, l, EA, C, U[body.dofs[j]])
        unit = element_geometric_stiffness(body.kind, l, 1.0, C)
        blocks[:, j] = N[:, None, None] * unit[None]
    out = np.array([Phi.T @ (_scatter(body.dofs, blocks[c], body.n_dofs) @ Phi) for c in range(U.shape[1])])
    return 0.5 * (out + out.transpose(0, 2, 1))


def frame_points(comps: dict, kind: str) -> set:
    """Points whose every nodal coordinate is held (a clamped start): their loads go straight
    into the support, so they get no load cases."""
    return {p for p, c in comps.items() if len(c) == len(COMPONENTS[kind])}
